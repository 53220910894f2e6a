"""The whole friction sweep of ``twin sweep``, as one library call with a typed outcome.

spec = spec_from_sources("examples/sweep.toml", {"controller": ["pole-placement"]}, {"coulomb_n": [0, 10]})
outcome = friction_sweep(spec, params, "logs/friction.parquet", workers=2)
outcome.to_dict(); print(outcome.text())

:func:`friction_sweep` makes every check that needs no work first (the
executor's address, the files at ``out``, someone else's plot or recording,
``RERUN=off``), then the designs (once, in this process), the context, the
run with its plots and recording (:func:`~twin.engine.run.run_sweep`).
Inside, SIGINT and SIGTERM stop it cleanly (:func:`~twin.engine.run.interrupts`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from twin.engine.checks import check_paths
from twin.engine.executors import check_executor
from twin.engine.run import Progress, SweepResult, interrupts
from twin.engine.table import table_format
from twin.errors import (
    CALLABLE,
    FLAG,
    PATH,
    TEXT,
    TwinError,
    accepts,
    instance,
    optional,
    whole,
)
from twin.gcode.program import sweep_path_name
from twin.io import check_output_dir
from twin.loop.budget import check_sim_time, how_many
from twin.loop.results import EdgeResult
from twin.machine.machine import MACHINE_OR_PARAMS, MODEL, LinearModel
from twin.recording.core import check_recording_enabled
from twin.sweep.report import summary_text
from twin.sweep.run import check_files, run_sweep, sweep_outputs
from twin.sweep.spec import (
    FRICTION_KEYS,
    GRID_KEYS,
    SweepSpec,
    load_experiment,
    spec_from_mapping,
)
from twin.sweep.worker import (
    COLUMN_NAMES,
    build_named_path,
    prepare_context,
    prepare_designs,
)

DEFAULT_OUT = Path("logs") / "sweep.parquet"
"""Where a sweep writes when no ``out`` is given (the folder is made after every input check)."""


def spec_from_sources(config: str | Path | None = None, grid: Mapping[str, Any] | None = None,
                      friction: Mapping[str, Sequence[float]] | None = None, *,
                      gcode: tuple[str | Path, str] | None = None) -> SweepSpec:
    """The grid from an experiment file, overridden by values given directly (the command line's flags).

    spec = spec_from_sources("examples/sweep.toml", {"controller": ["lqr-energy"]}, {"x.coulomb_n": [0, 5]})

    Parameters
    ----------
    config : path-like, optional
        The experiment file (:func:`~twin.sweep.spec.load_experiment`).
    grid : mapping, optional
        Values of :data:`~twin.sweep.spec.GRID_KEYS` (None entries are ignored).
    friction : mapping, optional
        Friction dimensions: ``coulomb_n`` (both axes) or ``x.coulomb_n`` (one
        axis) to their values; each replaces the file's entry of that key.
    gcode : (file, planner), optional
        A part program added as a path of the grid, beside the others.
    """
    data = load_experiment(config) if config else {}
    for key, value in (grid or {}).items():
        if key not in GRID_KEYS:
            raise TwinError(f"unknown grid key {key!r}; expected one of {', '.join(GRID_KEYS)}")
        if value is not None:
            data[key] = value
    fr = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.get("friction", {}).items()}
    for dim, values in (friction or {}).items():
        if values is None:
            continue
        axis, _, key = dim.rpartition(".")
        if key not in FRICTION_KEYS or axis not in ("", "x", "y"):
            raise TwinError(f"unknown friction dimension {dim!r}; expected a key of {', '.join(FRICTION_KEYS)}, "
                            f"alone or after x. or y.")
        (fr.setdefault(axis, {}) if axis else fr)[key] = values
    if fr:
        data["friction"] = fr
    if gcode is not None:
        data["path"] = list(data.get("path", [])) + [sweep_path_name(*gcode)]
    return spec_from_mapping(data, where=f"experiment file {str(config)!r}" if config else "the sweep")


@dataclass(frozen=True)
class SweepOutcome(EdgeResult):
    """What :func:`friction_sweep` did: the run, the grid and where the designs came from.

    Attributes
    ----------
    result : SweepResult
        Rows, counts, files (:class:`~twin.engine.run.SweepResult`).
    spec : SweepSpec
    model_source : str
        The design model ("paper (...)" or the identified model's file).
    rrd : Path or None
        The recording written, if any.
    """

    result: SweepResult
    spec: SweepSpec
    model_source: str
    rrd: Path | None

    @property
    def plots(self) -> list[Path]:
        return [p for p in self.result.written if p.suffix == ".png"]

    @property
    def failed(self) -> int:
        return sum(1 for r in self.result.rows if r.get("error"))

    def table_rows(self) -> list[dict[str, Any]]:
        """Every row of the sweep (the table file's content)."""
        return self.result.table_rows()

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``twin sweep --json``."""
        res = self.result
        return {
            "sweep_id": res.sweep_id, "out": str(res.out), "database": str(res.database), "points": len(res.rows),
            "ran": res.ran, "skipped": res.skipped, "failed": self.failed, "executor": res.executor,
            "wall_s": res.wall_s, "model_source": self.model_source, "spec": self.spec.to_dict(),
            "columns": list(COLUMN_NAMES), "rows": res.rows, "plots": [str(p) for p in self.plots],
            "rrd": None if self.rrd is None else str(self.rrd), "notes": res.notes,
        }

    def text(self) -> str:
        """The sweep for the terminal: what ran, the summary table, the files."""
        res, plots = self.result, [str(p) for p in self.plots]
        head = (f"Friction sweep {res.sweep_id}: {len(res.rows)} points "
                + (f"({res.ran} run now on {res.executor}, {res.skipped} already in the file) in {res.wall_s:.1f} s"
                   if res.ran else "(all already in the file)") + f"; design from the {self.model_source} model")
        return "\n".join([head, "", summary_text(res.rows, self.spec), "", f"table: {res.out} (database {res.database})"]
                         + ([f"plots: {', '.join(plots)}"] if plots else [])
                         + ([f"recording: {self.rrd}"] if self.rrd else [])
                         + ([f"{self.failed} points failed (see the error column)"] if self.failed else []))


def check_sweep_time(spec: SweepSpec, params, *, max_sim_hours: float | None = None) -> float:
    """The whole grid's simulated time, s (every point's path, resumed points too), checked against the cap
    (:func:`twin.loop.budget.check_sim_time`) before any design or run."""
    each = [build_named_path(params, kind, size, spec.feed_mm_s, spec.accel_mm_s2).duration_s
            for kind in spec.path for size in spec.size_mm]
    total = sum(each) * (spec.n_points // len(each))
    return check_sim_time(total, how_many(spec.n_points, "point", total / spec.n_points)
                          + (" on average" if len(set(each)) > 1 else ""), max_sim_hours=max_sim_hours)


@accepts(spec=instance(SweepSpec, what="a twin.sweep.SweepSpec (twin.sweep.spec_from_sources(path) makes one)"),
         params=MACHINE_OR_PARAMS, out=optional(PATH), model=MODEL, plots=FLAG, rrd=optional(PATH | FLAG), workers=optional(whole()),
         scheduler=optional(TEXT), force=FLAG, notify=optional(CALLABLE))
def friction_sweep(spec: SweepSpec, params, out: str | Path | None = None, *, model=None, plots: bool = True,
                   rrd: str | Path | bool | None = True, workers: int | None = None, scheduler: str | None = None,
                   force: bool = False, progress: Progress | None = None,
                   notify: Callable[[str], None] | None = None, max_sim_hours: float | None = None) -> SweepOutcome:
    """Run a friction sweep on a machine, with its plots and recording: what ``twin sweep`` does.

    outcome = friction_sweep(spec, params, "logs/friction.parquet", workers=2)

    Parameters
    ----------
    spec : SweepSpec
        The grid (:func:`spec_from_sources`, :func:`~twin.sweep.spec.spec_from_mapping`).
    params : twin.Machine or GantryParams
        The base machine; each point replaces its friction.
    out : path-like, optional
        The table (``.parquet`` or ``.csv``; default :data:`DEFAULT_OUT`, its
        folder made after every check).
    model : twin.machine.machine.LinearModel, optional
        The design model (default the paper's eq. 17).
    plots : bool
        Write ``<out stem>_fit.png`` and ``_spike.png``.
    rrd : path-like, bool or None
        The recording: True for ``<out stem>.rrd``, a path, or False/None for none.
    workers, scheduler, force, progress, notify
        As for :func:`~twin.engine.run.run_points`.
    max_sim_hours : float, optional
        The cap on the whole grid's simulated time, h (:func:`check_sweep_time`).

    Returns
    -------
    SweepOutcome

    Raises
    ------
    SweepInterrupted
        On SIGINT or SIGTERM (every finished row saved).
    TwinError
        Any refusal, before the designs are made where it needs no work.
    """
    params = getattr(params, "params", params)  # a twin.Machine or its parameters
    with interrupts():
        check_executor(workers, scheduler)
        target = Path(out) if out is not None else DEFAULT_OUT
        table_format(target)
        rrd_path = (target.with_suffix(".rrd") if rrd is True else Path(rrd)) if rrd not in (None, False) else None
        if rrd_path is not None:
            check_recording_enabled()
        outputs = sweep_outputs(spec, target, plots=plots, rrd=rrd_path)
        if out is not None or target.parent.is_dir():  # the files there, before the designs are made
            check_files(target, outputs, force=force)
        else:  # the default folder is made last: any two outputs on one file, refused now all the same
            check_paths(target, outputs, folders=False)
        check_sweep_time(spec, params, max_sim_hours=max_sim_hours)
        if model is None:
            model = LinearModel.paper()
        designs = prepare_designs(params, spec.controller, model.A, model.B, model.C, model_source=model.source,
                                  seed=spec.seed)
        ctx = prepare_context(spec, params, designs)
        if out is None:  # the default folder last: a refused input must not leave it behind

            check_output_dir(DEFAULT_OUT.parent, what="log folder")
        res = run_sweep(spec, ctx, target, plots=plots, rrd=rrd_path, workers=workers, scheduler=scheduler,
                        force=force, progress=progress, notify=notify)
    return SweepOutcome(result=res, spec=spec, model_source=model.source,
                        rrd=rrd_path if rrd_path is not None and rrd_path in res.written else None)
