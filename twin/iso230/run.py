"""Ballbar tests on the twin and on measured traces: the typed results the CLI prints.

result = ballbar_test(params, controller="pole-placement", radius_m=0.05, feeds_m_s=(0.01,))
result = ballbar_from_trace(read_trace_csv("trace.csv", radius_m=0.05))

Each feed is one test: the motion of :mod:`twin.paths.ballbar` run in
closed loop on the twin (every motion is built and checked against the
travel before the first run), its trace (:mod:`twin.iso230.trace`), the
ISO 230-4 results (:mod:`twin.iso230.iso`) and the diagnosis
(:mod:`twin.iso230.diagnosis`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from twin.errors import TwinError
from twin.iso230.diagnosis import Diagnosis, diagnose
from twin.iso230.iso import IsoResult, iso_results
from twin.iso230.trace import BallbarTrace, trace_from_positions, trace_to_dict
from twin.loop import registry
from twin.loop.budget import check_sim_time, how_many
from twin.loop.results import EdgeResult
from twin.metrics.progress import follow_check
from twin.paths.ballbar import (
    DEFAULT_FEED_IN_MM,
    DEFAULT_OVERSHOOT_DEG,
    BallbarMotion,
    ballbar_motion,
    motion_duration_s,
)
from twin.paths.spec import MAX_PATH_S

DEFAULT_RADIUS_MM = 50.0
DEFAULT_FEED_MM_S = 10.0
"""Default feed of a ballbar test, mm/s (600 mm/min)."""


@dataclass(frozen=True, eq=False)
class BallbarTest:
    """One feed's test: the trace, the ISO 230-4 results and the diagnosis.

    Attributes
    ----------
    feed_m_s : float
    trace : BallbarTrace
    iso : IsoResult
    diagnosis : Diagnosis
    motion : BallbarMotion or None
        The motion run (None for a measured trace).
    trajectory : Trajectory or None
        The closed-loop run on the twin (None for a measured trace).
    follows : bool or None
        Whether the run followed its motion (:func:`twin.metrics.progress.follow_check`; None for a measured trace).
    """

    feed_m_s: float | None
    trace: BallbarTrace = field(repr=False)
    iso: IsoResult
    diagnosis: Diagnosis
    motion: BallbarMotion | None = field(default=None, repr=False)
    trajectory: object | None = field(default=None, repr=False)
    follows: bool | None = None

    def to_dict(self) -> dict:
        iso = self.iso.to_dict()
        out = {"feed_mm_s": None if self.feed_m_s is None else self.feed_m_s * 1e3}
        if self.follows is not None:
            out["follows"] = self.follows
        out.update(iso)
        out["diagnosis"] = self.diagnosis.to_dict()
        out["trace"] = trace_to_dict(self.trace)
        if self.trajectory is not None:
            out["saturated_fraction"] = self.trajectory.saturated_fraction
            out["duration_s"] = float(self.motion.reference.duration_s)
        return out


@dataclass(frozen=True, eq=False)
class BallbarResult(EdgeResult):
    """Every feed's test, and what the feeds show together.

    Attributes
    ----------
    tests : tuple of BallbarTest
    source : str
        "twin" or the trace file.
    controller : str or None
    friction_compensation : bool
    radius_m : float
    center_xy_m : (2,) ndarray
    scale_zero_feed : (float, float) or None
        ``(s_x, s_y)`` extrapolated to zero feed from two or more feeds (the
        servo's radius reduction grows as the feed squared; the axes' scale
        does not), dimensionless; None with a single feed.
    """

    tests: tuple[BallbarTest, ...]
    source: str
    controller: str | None
    friction_compensation: bool
    radius_m: float
    center_xy_m: np.ndarray
    scale_zero_feed: tuple[float, float] | None = None

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "controller": self.controller,
            "friction_compensation": self.friction_compensation,
            "radius_mm": self.radius_m * 1e3,
            "center_mm": {"x": float(self.center_xy_m[0] * 1e3), "y": float(self.center_xy_m[1] * 1e3)},
            "tests": [t.to_dict() for t in self.tests],
            "scale_ppm_zero_feed": None if self.scale_zero_feed is None else
            {"x": self.scale_zero_feed[0] * 1e6, "y": self.scale_zero_feed[1] * 1e6},
        }

    def text(self) -> str:
        """What ``twin ballbar`` prints: one block per feed."""
        return summary_text(self)

    def table_rows(self) -> list[dict]:
        """One row per test (feed): its ISO 230-4 values and diagnosis, flattened (``G_um_ccw``, ...)."""
        return [_flat({k: v for k, v in t.to_dict().items() if k != "trace"}) for t in self.tests]


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}_"))
        elif not isinstance(v, list):
            out[f"{prefix}{k}"] = v
    return out


def _scale_zero_feed(tests: Sequence[BallbarTest]) -> tuple[float, float] | None:
    """Per-axis scale at zero feed: mean radius and scale mismatch fitted as ``a + b v^2`` over the feeds."""
    feeds = [t.feed_m_s for t in tests]
    if len(tests) < 2 or any(f is None for f in feeds) or len(set(feeds)) < 2:
        return None
    v2 = np.array(feeds) ** 2
    A = np.column_stack([np.ones_like(v2), v2])
    R = tests[0].trace.radius_m
    mean = np.linalg.lstsq(A, [t.diagnosis.radius_deviation_m / R for t in tests], rcond=None)[0][0]
    mism = np.linalg.lstsq(A, [t.diagnosis.scale_mismatch for t in tests], rcond=None)[0][0]
    return float(mean + mism / 2.0), float(mean - mism / 2.0)


def leads_of(params) -> tuple[float, float]:
    """The screw leads (x, y) of a machine, m: the cyclic error's period."""
    return params.x.lead_m, params.y.lead_m


def tool_positions(traj) -> np.ndarray:
    """Where the ballbar's tool end is: the Y carriage carries the tool, so X and Y carriage positions, m."""
    return traj.xy_m


def build_motions(params, radius_m: float, feeds_m_s: Sequence[float], *, center_xy_m=(0.0, 0.0),
                  accel_m_s2: float = 0.5, overshoot_deg: float = DEFAULT_OVERSHOOT_DEG,
                  feed_in_m: float = DEFAULT_FEED_IN_MM * 1e-3,
                  max_sim_hours: float | None = None) -> list[BallbarMotion]:
    """Every feed's motion, each checked against the machine's travel (before any run), and their total
    time against the cap on simulated time (:func:`twin.loop.budget.check_sim_time`)."""

    if not feeds_m_s:
        raise TwinError("a ballbar test needs at least one feed")
    for f in feeds_m_s:
        # Checked before sampling: a tiny feed would otherwise fill the memory.
        if isinstance(f, (int, float)) and f > 0 and isinstance(radius_m, (int, float)) and radius_m > 0:
            dur = motion_duration_s(radius_m, f, overshoot_deg if overshoot_deg > 0 else 0.0)
            if dur > MAX_PATH_S:
                raise TwinError(f"a ballbar test of {radius_m * 1e3:g} mm radius at {f * 1e3:g} mm/s takes "
                                f"{dur:.4g} s; expected at most {MAX_PATH_S:g} s of motion (raise the feed)")
    arcs = [motion_duration_s(radius_m, f, max(overshoot_deg, 0.0)) for f in feeds_m_s
            if isinstance(f, (int, float)) and f > 0 and isinstance(radius_m, (int, float)) and radius_m > 0]
    if arcs:
        total = sum(arcs)
        check_sim_time(total, how_many(len(arcs), "feed") + " × 2 directions × "
                       + (f"{arcs[0] / 2:.3g} s" if len(set(arcs)) == 1 else f"{total / len(arcs) / 2:.3g} s on average"),
                       max_sim_hours=max_sim_hours)
    travel = ((params.x.travel_min_m, params.x.travel_max_m), (params.y.travel_min_m, params.y.travel_max_m))
    return [ballbar_motion(radius_m, f, accel_m_s2, center_xy_m, params.sim.servo_period_s,
                           overshoot_deg=overshoot_deg, feed_in_m=feed_in_m, travel_m=travel)
            for f in feeds_m_s]


def ballbar_test(params, *, controller: Any = "pole-placement", radius_m: float = DEFAULT_RADIUS_MM * 1e-3,
                 feeds_m_s: Sequence[float] = (DEFAULT_FEED_MM_S * 1e-3,), center_xy_m=(0.0, 0.0),
                 accel_m_s2: float = 0.5, overshoot_deg: float = DEFAULT_OVERSHOOT_DEG,
                 feed_in_m: float = DEFAULT_FEED_IN_MM * 1e-3, friction_comp: bool = False, seed: int = 0,
                 designs=None, n_bins: int | None = None, motions: Sequence[BallbarMotion] | None = None,
                 max_sim_hours: float | None = None) -> BallbarResult:
    """ISO 230-4 ballbar tests on the twin, one per feed, with the diagnosis.

    result = ballbar_test(params, controller="pole-placement", radius_m=0.05, feeds_m_s=(0.01,),
                          center_xy_m=(0, 0), accel_m_s2=0.5, friction_comp=False, seed=0)

    Parameters
    ----------
    params : GantryParams
        The machine.
    controller : str or a controller, optional
        One of the twin's controllers by name (default "pole-placement"), or a
        controller object (a :class:`twin.loop.registry.Controller`, a controller file).
    radius_m : float, optional
        Test radius (ballbar length), m (default 50 mm).
    feeds_m_s : sequence of float, optional
        Feeds, m/s (default 10 mm/s); one test each.
    center_xy_m : (2,) array_like, optional
        Centre of the circle, m (default the table's home).
    accel_m_s2 : float, optional
        Tangential acceleration limit, m/s^2 (default 0.5).
    overshoot_deg, feed_in_m : float, optional
        The motion's overshoot arcs and feed-in depth (:func:`~twin.paths.ballbar.ballbar_motion`).
    friction_comp : bool, optional
        Add the model-based Coulomb feed-forward (as ``twin run --friction-comp``).
    seed : int, optional
        Encoder-noise seed.
    designs : twin.loop.registry.Design, optional
        Designs a name is taken from (default: from the machine's own model).
    n_bins : int, optional
        Angle bins of the diagnosis (default :data:`~twin.iso230.diagnosis.N_BINS`).
    motions : sequence of BallbarMotion, optional
        The motions, already built by :func:`build_motions` (then the radius,
        feeds, centre, acceleration, overshoot and feed-in are theirs).
    max_sim_hours : float, optional
        The cap on the tests' total simulated time, h (default
        :data:`twin.loop.budget.DEFAULT_MAX_SIM_HOURS`), checked before any run.

    Returns
    -------
    BallbarResult

    Raises
    ------
    TwinError
        For an unknown controller, a circle leaving the travel (before any
        run), a design unstable on the twin, or a run that diverges.
    """
    from twin.loop.closedloop import run_closed_loop
    from twin.machine.sim import Twin

    if isinstance(controller, str):
        registry.check_controller(controller)
    if motions is None:
        motions = build_motions(params, radius_m, feeds_m_s, center_xy_m=center_xy_m, accel_m_s2=accel_m_s2,
                                overshoot_deg=overshoot_deg, feed_in_m=feed_in_m, max_sim_hours=max_sim_hours)
    radius_m, center_xy_m = motions[0].radius_m, motions[0].center_xy_m
    if isinstance(controller, str):
        chosen = (designs if designs is not None else registry.Design.of(None, params, seed=seed)).controller(controller)
    else:
        chosen = controller
    name = chosen.name
    stability = registry.loop_stability(params, chosen)
    if not stability.stable:
        raise TwinError(stability.text() + "; a ballbar test needs a stable loop")
    ff = registry.friction_ff_v(params) if friction_comp else (0.0, 0.0)
    tw = Twin(params, seed=seed)
    kw = {} if n_bins is None else {"n_bins": n_bins}
    tests = []
    for motion in motions:
        ctrl = chosen.runtime(params, friction_ff_v=ff)
        traj = run_closed_loop(params, ctrl, motion.reference, name=name, seed=seed, twin=tw)
        xy = tool_positions(traj)
        trace = trace_from_positions(motion, xy)
        tests.append(BallbarTest(motion.feed_m_s, trace, iso_results(trace),
                                 diagnose(trace, lead_m=leads_of(params), **kw), motion, traj,
                                 follow_check(motion.reference, xy)["follows"]))
    return BallbarResult(tuple(tests), "twin", name, bool(friction_comp), float(radius_m),
                         np.asarray(center_xy_m, dtype=float), _scale_zero_feed(tests))


def ballbar_from_trace(trace: BallbarTrace, *, lead_m=(0.005, 0.005), n_bins: int | None = None) -> BallbarResult:
    """The ISO 230-4 results and the diagnosis of a measured trace.

    result = ballbar_from_trace(trace, lead_m=(0.005, 0.005))
    """
    kw = {} if n_bins is None else {"n_bins": n_bins}
    test = BallbarTest(trace.feed_m_s, trace, iso_results(trace), diagnose(trace, lead_m=lead_m, **kw))
    return BallbarResult((test,), trace.source, None, False, trace.radius_m, trace.center_xy_m, None)


def summary_text(result: BallbarResult) -> str:
    """The results for the terminal: one block per feed."""
    out = []
    what = f"{result.controller} on the twin" if result.source == "twin" else f"trace {result.source}"
    c = result.center_xy_m * 1e3
    out.append(f"Ballbar test, R = {result.radius_m * 1e3:g} mm about ({c[0]:g}, {c[1]:g}) mm, {what}"
               + (", friction compensation on" if result.friction_compensation else ""))
    for t in result.tests:
        d = t.to_dict()
        g = d["diagnosis"]
        feed = "unknown feed" if d["feed_mm_s"] is None else f"feed {d['feed_mm_s']:g} mm/s"
        if d.get("follows") is False:
            feed += " (does not follow the circle)"
        out.append("")
        out.append(f"{feed}: G ccw {d['G_um']['ccw']:.2f} um, cw {d['G_um']['cw']:.2f} um; G(b) {d['G_b_um']:.2f} um; "
                   f"H {d['H_um']:.2f} um; F max {d['F_um']['max']:.2f} um, min {d['F_um']['min']:.2f} um")
        fl = g["noise_floor"]

        def val(v, fmt, floor):
            if v is None:
                return "n/a"
            mark = "" if floor is None or abs(v) > floor else " (below floor)"
            return format(v, fmt) + mark

        sm = g["servo_mismatch_ms"]
        out += [
            f"  backlash X {val(g['backlash_um']['x'], '.2f', fl['backlash_x_um'])} um, "
            f"Y {val(g['backlash_um']['y'], '.2f', fl['backlash_y_um'])} um",
            "  reversal spikes " + ", ".join(f"{e} {val(g['reversal_spike_um'][e], '.2f', fl[f'reversal_spike_{e}_um'])}"
                                              for e in ("x+", "x-", "y+", "y-")) + " um",
            f"  servo mismatch {val(sm, '.3f', fl['servo_mismatch_ms'])} ms (X lag minus Y lag)",
            f"  squareness {val(g['squareness_um_per_m'], '.1f', fl['squareness_um_per_m'])} um/m, "
            f"scale mismatch {val(g['scale_mismatch_ppm'], '.1f', fl['scale_mismatch_ppm'])} ppm, "
            f"cyclic error {val(g['cyclic_error_um'], '.2f', None)} um",
            f"  centre offset X {val(g['center_offset_um']['x'], '.2f', fl['center_offset_x_um'])} um, "
            f"Y {val(g['center_offset_um']['y'], '.2f', fl['center_offset_y_um'])} um; residual {g['residual_um']:.2f} um RMS",
        ]
        top = sorted(((k, v) for k, v in g["explained_fraction"].items()), key=lambda kv: -kv[1])[:3]
        out.append("  explains most: " + (", ".join(f"{k.replace('_', ' ')} {v:.0%}" for k, v in top) if top[0][1] > 0
                                          else "nothing (a perfect circle)"))
    if result.scale_zero_feed is not None:
        sx, sy = result.scale_zero_feed
        out += ["", f"scale at zero feed (from {len(result.tests)} feeds): X {sx * 1e6:.1f} ppm, Y {sy * 1e6:.1f} ppm"]
    return "\n".join(out)
