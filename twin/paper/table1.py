"""The main job, ``twin reproduce``, and the paper's Table I: identify on the twin, design, run every controller.

rep = reproduce(machine, seed=0, record_dir="logs")
print(rep.text())

Table I of the paper holds fit % per axis on four paths (circles R = 1 and
2 cm, squares L = 3 and 5 cm) for the designed and the undesigned controller
on the real machine. The main job runs every controller on each path under
one reading of how the experiment was run and measured
(:func:`twin.paper.reading.main_reading`: the one the held-out check of
Table I chose), on the physics and on the linear twin, and checks the
paper's two claims on its own numbers (reported as found). A run that does
not follow its path (:func:`twin.metrics.progress.follow_check`) is marked,
its contour figures withheld.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from controllers.mc206x import MC206XScaling, physical_equivalent
from twin.errors import (
    CALLABLE,
    FLAG,
    PATH,
    SEED,
    TwinError,
    accepts,
    arg,
    number,
    optional,
)
from twin.identification import identify_machine
from twin.io import write_json_atomic, write_text_atomic
from twin.loop.closedloop import run_closed_loop
from twin.loop.lineartwin import servo_as_state_feedback, simulate_linear
from twin.loop.recording import write_recording
from twin.loop.registry import CONTROLLERS, STATE_FEEDBACK, Design
from twin.loop.results import XY, EdgeResult, RunMetrics, run_summary
from twin.machine.machine import MACHINE, LinearModel, Machine
from twin.machine.sim import Twin
from twin.paper.alignment import reference_fits
from twin.paper.interpretations import Interpretation, check_claims
from twin.paper.loops import (
    designed_gains,
    machine_for,
    make_controller,
    reading_path,
    tune_baseline,
)
from twin.paper.paper_table import PAPER_TABLE1, TABLE1_PATHS
from twin.paper.reading import (
    HELD_OUT,
    HeldOutCitation,
    main_reading,
    not_following_reason,
)
from twin.paper.table1_text import table_text

__all__ = ["PAPER_TABLE1", "TABLE1_PATHS", "Reproduction", "Table1Row", "check_paths", "output_names",
           "recording_name", "reproduce"]


@dataclass(frozen=True)
class Table1Row:
    """One path of Table I on the twin, under the main job's reading.

    Attributes
    ----------
    kind : str
    size_mm : float
    feed_mm_s : float
    twin, linear_twin : mapping of controller name to XY
        Fit % per axis on the physics twin and on the linear twin, against the reading's reference.
    follows : mapping of controller name to bool
        Whether the carriage followed the path (:func:`twin.metrics.progress.follow_check`).
    max_contour_error_m : mapping of controller name to float or None
        None where the run does not follow (a carriage that stays at its start is "on" the path).
    delay_s : mapping of controller name to float
        The time shift of the ``aligned`` reference, s (0 for the other references).
    paper_designed, paper_not_designed : XY
        The paper's fit % per axis.
    """

    kind: str
    size_mm: float
    feed_mm_s: float
    twin: Mapping[str, XY]
    linear_twin: Mapping[str, XY]
    follows: Mapping[str, bool]
    max_contour_error_m: Mapping[str, float | None]
    delay_s: Mapping[str, float]
    paper_designed: XY
    paper_not_designed: XY

    @property
    def cells(self) -> tuple[float, float, float, float]:
        """The row in Table I's columns: servo-designed X, Y, servo-baseline X, Y (fit %)."""
        d, b = self.twin["servo-designed"], self.twin["servo-baseline"]
        return (d.x, d.y, b.x, b.y)

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": self.kind, "size_mm": self.size_mm, "feed_mm_s": self.feed_mm_s,
            "twin": {c: {**v.as_dict(), "follows": self.follows[c]} for c, v in self.twin.items()},
            "linear_twin": {c: v.as_dict() for c, v in self.linear_twin.items()},
            "max_contour_error_mm": {c: None if v is None else v * 1e3 for c, v in self.max_contour_error_m.items()},
            "delay_s": dict(self.delay_s),
            "paper": {"designed": self.paper_designed.as_dict(), "not_designed": self.paper_not_designed.as_dict()},
        }


def claims(rows) -> dict[str, Any]:
    """The paper's two claims on the twin's servo-designed and servo-baseline rows (reported as found)."""
    out = check_claims({(r.kind, r.size_mm): r.cells for r in rows})
    out["designed_follows_better"]["compared"] = ("servo-designed vs servo-baseline, fit % per axis and path "
                                                  "(as the paper's Table I)")
    return out


def linear_xy(design: Design, K: np.ndarray, N: np.ndarray, reference, params) -> np.ndarray:
    """The linear twin's (python-control) positions for a loop ``u = N r - K x`` along ``reference``, m."""
    ds = design.designs
    return simulate_linear(ds.A, ds.B, ds.C, K, N, reference, (params.x.m_per_rad, params.y.m_per_rad))


@dataclass(frozen=True, eq=False)
class Reproduction(EdgeResult):
    """The result of :func:`reproduce`.

    Attributes
    ----------
    rows : tuple of Table1Row
    identified : dict or None
        The identification (``twin identify --json`` keys), or None when designed from the paper's model.
    design : Design
    reading : Interpretation
        How the experiment is read (gains, moves, reference, machine, feed).
    servo_gains : dict
        ``{"designed": {...}, "not_designed": {...}}`` in the reading's units, and ``"search"``: the baseline's.
    not_following : dict
        Controller -> why its runs do not follow (where it is known), for the controllers with such runs.
    held_out : HeldOutCitation
    feed_mm_s, accel_mm_s2 : float
    seed : int
    timing_s : dict
        Wall time per stage, s.
    recordings : tuple of str
    """

    rows: tuple
    identified: dict | None
    design: Design
    reading: Interpretation
    servo_gains: Mapping[str, Any]
    not_following: Mapping[str, str | None]
    feed_mm_s: float
    accel_mm_s2: float
    seed: int
    held_out: HeldOutCitation = HELD_OUT
    timing_s: dict = field(default_factory=dict)
    recordings: tuple = ()

    @property
    def claims(self) -> dict[str, Any]:
        return claims(self.rows)

    @property
    def model_source(self) -> str:
        return self.design.model_source

    def table_rows(self) -> list[dict[str, Any]]:
        """Table I as rows: one per path, controller and axis (fit %, the paper's beside)."""
        out = []
        for r in self.rows:
            for c, fits in r.twin.items():
                paper = {"servo-designed": r.paper_designed, "servo-baseline": r.paper_not_designed}.get(c)
                for i, ax in enumerate("xy"):
                    out.append({"path": r.kind, "size_mm": r.size_mm, "feed_mm_s": r.feed_mm_s, "controller": c,
                                "axis": ax, "fit_percent": fits[i], "linear_twin_fit_percent": r.linear_twin[c][i],
                                "paper_fit_percent": None if paper is None else paper[i],
                                "follows": r.follows[c],
                                "max_contour_error_mm": (None if r.max_contour_error_m[c] is None
                                                         else r.max_contour_error_m[c] * 1e3)})
        return out

    def to_dict(self) -> dict[str, Any]:
        """What ``twin reproduce --json`` prints (before the file names are added)."""
        cited = self.held_out.to_dict()
        cited["applies"] = self.reading == main_reading()  # the citation is of the main reading at its feed
        return {
            "reading": self.reading.name,
            "reading_description": self.reading.description,
            "held_out": cited,
            "table": [r.to_dict() for r in self.rows],
            "claims": self.claims,
            "not_following": dict(self.not_following),
            "identified": self.identified,
            "model_source": self.model_source,
            "design": self.design.designs.to_dict(),
            "baseline": {"x": self.servo_gains["not_designed"]["x"], "y": self.servo_gains["not_designed"]["y"],
                         "search": self.servo_gains.get("search", {})},
            "servo_gains": {k: v for k, v in self.servo_gains.items() if k != "search"},
            "feed_mm_s": self.feed_mm_s,
            "accel_mm_s2": self.accel_mm_s2,
            "seed": self.seed,
            "timing_s": dict(self.timing_s),
            "recordings": list(self.recordings),
        }

    def table_dict(self) -> dict[str, Any]:
        """``table1.json``: the table, the claims and what they were made with."""
        d = self.to_dict()
        return {k: d[k] for k in ("reading", "table", "claims", "not_following", "held_out", "feed_mm_s",
                                  "model_source", "seed")}

    def table_csv(self) -> str:
        """Table I as CSV: one line per path x controller (twin and linear-twin fits, the paper's two columns)."""
        lines = ["path,size_mm,controller,follows,twin_fit_x_percent,twin_fit_y_percent,linear_fit_x_percent,"
                 "linear_fit_y_percent,max_contour_error_mm,paper_designed_x_percent,paper_designed_y_percent,"
                 "paper_not_designed_x_percent,paper_not_designed_y_percent"]

        def f(v):
            return "" if v is None else f"{v:.4f}"

        for row in self.rows:
            pd, pn = row.paper_designed, row.paper_not_designed
            for c in CONTROLLERS:
                t, lin, ce = row.twin[c], row.linear_twin[c], row.max_contour_error_m[c]
                lines.append(",".join([row.kind, f"{row.size_mm:g}", c, str(row.follows[c]).lower(), f(t.x), f(t.y),
                                       f(lin.x), f(lin.y), f(None if ce is None else ce * 1e3), f(pd.x), f(pd.y),
                                       f(pn.x), f(pn.y)]))
        return "\n".join(lines) + "\n"

    def text(self) -> str:
        """Table I for the terminal: the reading, the twin's fits per controller beside the paper's, the claims."""
        return table_text(self.to_dict())

    def write(self, out_dir: str | Path) -> dict[str, str]:
        """Write ``table1.json``, ``table1.csv`` and the identified model into ``out_dir`` (atomically).

        Returns the paths written, by JSON key (``model_file``, ``table_json``, ``table_csv``).
        """

        out = Path(out_dir)
        files: dict[str, str] = {}
        if self.identified is not None:
            files["model_file"] = str(write_json_atomic(out / "model_identified.json", self.identified))
        files["table_json"] = str(write_json_atomic(out / "table1.json", self.table_dict()))
        files["table_csv"] = str(write_text_atomic(out / "table1.csv", self.table_csv()))
        return files


def output_names(identify: bool = True, record: bool = True) -> list[str]:
    """The files ``twin reproduce`` writes into its folder."""
    names = (["model_identified.json"] if identify else []) + ["table1.json", "table1.csv"]
    if record:
        names += [recording_name(kind, size) for kind, size in TABLE1_PATHS]
    return names


def recording_name(kind: str, size_mm: float) -> str:
    """The recording of one Table I path: every controller's run on it."""
    return f"reproduce_{kind}_{size_mm:g}mm.rrd"


def check_paths(machine: Machine, feed_mm_s: float | None, accel_mm_s2: float | None) -> Interpretation:
    """The main job's reading; refused, before any work, for a feed or acceleration that is not positive or a path
    that leaves the travel."""

    for label, v in ((arg("feed_mm_s"), feed_mm_s), (arg("accel_mm_s2"), accel_mm_s2)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise TwinError(f"{label} must be a positive number; got {v!r}")
    reading = main_reading(feed_mm_s, accel_mm_s2)
    params = machine_for(machine.params, reading)
    for kind, size in TABLE1_PATHS:
        reading_path(params, kind, size, reading.moves, reading.feed_mm_s, reading.accel_mm_s2)
    return reading


def _design(machine: Machine, seed: int, identify: bool, say, timing: dict) -> tuple[Design, dict | None]:
    t0 = time.perf_counter()
    identified = None
    if identify:
        ident = identify_machine(machine.params, seed=seed)
        identified = ident.to_dict()
        C = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
        model = LinearModel(ident.A, ident.B, C, np.zeros((2, 2)), source="identified on the twin")
        say(f"identified: K_M x {ident.K_M.x:.3f}, y {ident.K_M.y:.3f} rad/s/V")
    else:
        model = LinearModel.paper(source="paper")
    timing["identification"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    design = Design.of(model, machine.params, seed=seed)
    timing["design"] = time.perf_counter() - t0
    say("designed: pole placement, energy LQR, modified LQR")
    return design, identified


def _servo_gains(params, reading: Interpretation, seed: int, tw: Twin) -> dict[str, Any]:
    """The paper's servo gains and the undesigned search in the reading's units, and as V/rad for the linear twin."""
    base = tune_baseline(params, reading.native, seed=seed, twin=tw)
    gains = {"designed": designed_gains(reading.gains), "not_designed": {ax: base[ax] for ax in ("x", "y")}}
    if reading.native:
        sc = MC206XScaling(reading.counts_per_rev, params.sim.servo_period_s)
        phys = {who: {ax: physical_equivalent(g[ax], sc) for ax in ("x", "y")} for who, g in gains.items()}
    else:
        phys = {who: {ax: dict(g[ax]) for ax in ("x", "y")} for who, g in gains.items()}
    return {**gains, "physical": phys, "search": base["search"]}


def _loops(design: Design, params, reading: Interpretation, servo: Mapping[str, Any]) -> dict[str, tuple]:
    """Per controller: a factory of its runtime loop and its (K, N) for the linear twin."""
    out: dict[str, tuple] = {}
    for c in CONTROLLERS:
        if c in STATE_FEEDBACK:
            ctrl = design.controller(c)
            out[c] = (lambda ctrl=ctrl: ctrl.runtime(params), ctrl.linear_gains())
        else:
            who = "designed" if c == "servo-designed" else "not_designed"
            out[c] = (lambda g=servo[who]: make_controller(params, reading.native, g),
                      servo_as_state_feedback(servo["physical"][who]))
    return out


def _row(kind: str, size: float, reading: Interpretation, path, trajs: Mapping, metrics: Mapping,
         linear: Mapping) -> Table1Row:
    fits = {c: reference_fits(path, t.xy_m, reading.reference) for c, t in trajs.items()}
    follows = {c: bool(m.follows) for c, m in metrics.items()}
    pd = PAPER_TABLE1[(kind, size)]
    return Table1Row(kind=kind, size_mm=size, feed_mm_s=reading.feed_mm_s,
                     twin={c: XY(*f[1]) for c, f in fits.items()},
                     linear_twin={c: XY(*reference_fits(path, xy, reading.reference)[1]) for c, xy in linear.items()},
                     follows=follows,
                     max_contour_error_m={c: m.max_contour_error_m if follows[c] else None for c, m in metrics.items()},
                     delay_s={c: f[0] for c, f in fits.items()},
                     paper_designed=XY(pd[0], pd[1]), paper_not_designed=XY(pd[2], pd[3]))


def _record(record_dir, kind: str, size: float, reading: Interpretation, trajs: Mapping, metrics: Mapping,
            design: Design, params) -> str:
    out = Path(record_dir) / recording_name(kind, size)
    pd = PAPER_TABLE1[(kind, size)]
    notes = (f"Paper, Table I ({kind} {size:g} mm, real machine): designed X {pd[0]:g} %, Y {pd[1]:g} %; "
             f"not designed X {pd[2]:g} %, Y {pd[3]:g} %. The reading {reading.name} at {reading.feed_mm_s:g} mm/s; "
             f"design from the model {design.model_source}.")
    summaries = {c: run_summary(t.path, t, metrics[c]) for c, t in trajs.items()}
    write_recording(out, list(trajs.values()), title=f"{kind} {size:g} mm at {reading.feed_mm_s:g} mm/s "
                    f"({reading.name})", params=params, metrics=summaries, notes=notes)
    return str(out)


@accepts(machine=MACHINE, seed=SEED, feed_mm_s=optional(number(positive=True, unit="mm/s")),
         accel_mm_s2=optional(number(positive=True, unit="mm/s^2")), identify=FLAG, record_dir=optional(PATH),
         progress=optional(CALLABLE))
def reproduce(machine: Machine, *, seed: int = 0, feed_mm_s: float | None = None, accel_mm_s2: float | None = None,
              identify: bool = True, record_dir=None, progress: Callable[[str], None] | None = None,
              reading: Interpretation | None = None) -> Reproduction:
    """The main job: identify -> design -> Table I on the twin (and on the linear twin) under the main reading.

    rep = reproduce(machine, seed=0, record_dir="logs")

    Parameters
    ----------
    machine : Machine
    seed : int
        Seed of every noisy experiment (identification and runs).
    feed_mm_s, accel_mm_s2 : float, optional
        SPEED and ACCEL of the moves, mm/s and mm/s^2 (default: the reading's,
        :data:`twin.paper.reading.MAIN_FEED_MM_S` and 500 mm/s^2).
    identify : bool
        Identify the model on the twin first and design from it (True), or
        design from the paper's model (False).
    record_dir : path-like or None
        Folder for one Rerun recording per path holding every controller's run; None writes none.
    progress : callable, optional
        Called with a short text after each stage (for stderr).
    reading : Interpretation, optional
        Another reading to run (default :func:`twin.paper.reading.main_reading`; then ``feed_mm_s`` and
        ``accel_mm_s2`` are ignored).
    """

    say = progress or (lambda text: None)
    reading = reading or main_reading(feed_mm_s, accel_mm_s2)
    timing: dict[str, float] = {}
    design, identified = _design(machine, seed, identify, say, timing)
    params = machine_for(machine.params, reading)
    tw = Twin(params, seed=seed)
    t0 = time.perf_counter()
    servo = _servo_gains(params, reading, seed, tw)
    loops = _loops(design, params, reading, servo)
    timing["design"] += time.perf_counter() - t0
    rows, recordings, late = [], [], set()
    timing["runs"] = timing["recording"] = 0.0
    for kind, size in TABLE1_PATHS:
        t0 = time.perf_counter()
        path = reading_path(params, kind, size, reading.moves, reading.feed_mm_s, reading.accel_mm_s2)
        trajs = {c: run_closed_loop(params, make(), path, name=c, seed=seed, twin=tw) for c, (make, _) in loops.items()}
        metrics = {c: RunMetrics.of(path, t) for c, t in trajs.items()}
        linear = {c: linear_xy(design, K, N, path, params) for c, (_, (K, N)) in loops.items()}
        rows.append(_row(kind, size, reading, path, trajs, metrics, linear))
        late |= {c for c, ok in rows[-1].follows.items() if not ok}
        timing["runs"] += time.perf_counter() - t0
        if record_dir is not None:
            t0 = time.perf_counter()
            recordings.append(_record(record_dir, kind, size, reading, trajs, metrics, design, params))
            timing["recording"] += time.perf_counter() - t0
        say(f"{kind} {size:g} mm: " + ", ".join(f"{c} {rows[-1].twin[c].x:.1f}/{rows[-1].twin[c].y:.1f}"
                                               for c in CONTROLLERS))
    reasons = {c: not_following_reason(params, loops[c][1][0]) for c in CONTROLLERS if c in late}
    return Reproduction(rows=tuple(rows), identified=identified, design=design, reading=reading, servo_gains=servo,
                        not_following=reasons, feed_mm_s=reading.feed_mm_s, accel_mm_s2=reading.accel_mm_s2,
                        seed=seed, timing_s=timing, recordings=tuple(recordings))
