"""A study of the twin: checked against the machine before any run, then run on the sweep engine.

result = sensitivity(twin.Machine.from_toml(None), study, "logs/study.parquet", workers=2)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twin.engine.checks import check_paths
from twin.engine.executors import check_executor as check
from twin.engine.ids import study_id
from twin.errors import CALLABLE, FLAG, PATH, TEXT, accepts, instance, optional, whole
from twin.gcode.program import sweep_program_files
from twin.gsa.parameters import DUMMY, check_name, check_ranges, machine_for
from twin.gsa.points import (
    FORMAT_VERSION,
    TwinStudyContext,
    columns_for,
    evaluate_twin,
    study_path,
    study_points,
)
from twin.gsa.run import planned_outputs, run_study
from twin.gsa.sampling import make_design
from twin.gsa.study import KPIS, Study, StudyError
from twin.io import check_output_dir
from twin.loop.budget import check_sim_time, how_many
from twin.loop.errors import USER_ERRORS
from twin.loop.registry import friction_ff_v
from twin.machine.machine import MACHINE_OR_PARAMS, MODEL
from twin.sweep.worker import build_named_path

DEFAULT_OUT = Path("logs") / "sensitivity.parquet"
"""Where a study writes its runs' table when no ``out`` is given."""


@dataclass(frozen=True, eq=False)
class PreparedStudy:
    """A twin study ready to run: the workers' context, the design and the points."""

    study: Any
    ctx: TwinStudyContext
    design: Any
    points: list
    model_source: str


def _identity(study) -> dict[str, Any]:
    # What changes the runs (not the analysis' resamples, level or warning threshold: those re-analyse the same rows).
    d = study.to_dict()
    return {k: d[k] for k in ("method", "n", "second_order", "num_levels", "controller", "friction_comp", "path",
                              "size_mm", "feed_mm_s", "accel_mm_s2", "kpi", "seed", "ff_smooth_rad_s", "param")}


def prepare_twin_study(study, params, model=None, *, max_sim_hours: float | None = None) -> PreparedStudy:
    """Check a study against the machine and make what its workers need (before any run).

    Parameters
    ----------
    study : twin.gsa.Study
    params : GantryParams
        The base machine.
    model : twin.LinearModel, optional
        The design model (default the paper's eq. 17).
    max_sim_hours : float, optional
        The cap on the study's total simulated time, h (:func:`twin.loop.budget.check_sim_time`).

    Raises
    ------
    StudyError
        An unknown parameter name (listing the valid ones), a KPI the path
        lacks, a range end or a sample that makes an invalid machine.
    TwinError
        The path leaves the travel, the designs fail.
    """

    from twin import sweep as sw

    for p in study.inputs:
        check_name(p.name)
    kind = study.path if study.path in ("circle", "square") else "program"
    for k in study.kpi:
        if k not in KPIS or KPIS[k][2] not in (None, kind):
            raise StudyError(f"the KPI {k!r} is not defined on a {kind} path; expected some of "
                             f"{', '.join(n for n, (_, _, need) in KPIS.items() if need in (None, kind))}")
    check_ranges(params, study.inputs)
    path = build_named_path(params, study.path, study.size_mm, study.feed_mm_s, study.accel_mm_s2)  # travel, program
    design = make_design(study)
    n_runs = len(design.values) * len(study.cases)
    check_sim_time(n_runs * path.duration_s, how_many(len(design.values), "sample") + " × "
                   + how_many(len(study.cases), "case", path.duration_s), max_sim_hours=max_sim_hours)
    seen = set()
    for i, row in enumerate(design.values):
        key = tuple(row)
        if key in seen:
            continue
        seen.add(key)
        try:
            machine_for(params, dict(zip(study.names, row)))
        except USER_ERRORS as exc:
            vals = ", ".join(f"{n} = {v:g}" for n, v in zip(study.names, row))
            raise StudyError(f"sample {i} of the design ({vals}) makes an invalid machine: {exc}; narrow the ranges")
    A = B = C = None
    source = "paper"
    if model is not None:
        A, B, C, source = model.A, model.B, model.C, getattr(model, "source", "given model")
    designs = sw.prepare_designs(params, study.controller, A, B, C, model_source=source, seed=study.seed)
    columns = columns_for(study.names, study.kpi)
    ds = designs.designs
    sweep_id = study_id({
        "version": FORMAT_VERSION, "kind": "twin-sensitivity", "study": _identity(study),
        "columns": [list(c) for c in columns],
        "model": {"source": designs.model_source, **{k: np.asarray(getattr(ds, k), float).tolist()
                                                     for k in ("A", "B", "C")}},
    }, params=params, files=sweep_program_files([study.path]))
    ctx = TwinStudyContext(sweep_id=sweep_id, params=params, designs=designs, names=study.names, kpis=study.kpi,
                           path=study.path, size_mm=study.size_mm, feed_mm_s=study.feed_mm_s,
                           accel_mm_s2=study.accel_mm_s2, ff_smooth_rad_s=study.ff_smooth_rad_s, seed=study.seed,
                           columns=columns)
    return PreparedStudy(study=study, ctx=ctx, design=design, points=study_points(study, design),
                         model_source=designs.model_source)


def representative_runs(prep: PreparedStudy, analyses) -> tuple[list, str]:
    """The runs the recording shows, and a note saying what they are.

    Per case: the machine at the centre of every range, and the parameter
    with the largest total index (mu*) of the study's first KPI at the low and
    high ends of its range, the others at their centres. Run here, in the
    calling process, like any point.
    """
    from twin.loop.closedloop import run_closed_loop

    study, ctx = prep.study, prep.ctx
    centre = {p.name: p.centre for p in study.inputs}
    by_name = {p.name: p for p in study.inputs}
    runs, lines = [], []
    for ctrl, comp in study.cases:
        first = next((a for a in analyses if (a.controller, a.friction_comp, a.kpi) == (ctrl, comp, study.kpi[0])
                      and a.defined), None)
        top = None
        if first is not None:
            ranked = sorted((ix for ix in (*first.sobol, *first.morris) if ix.parameter != DUMMY),
                            key=lambda ix: -(ix.ST if first.sobol else ix.mu_star))
            top = ranked[0].parameter if ranked else None
        machines = [("centre", centre)]
        if top is not None:
            machines += [(f"{top} low", {**centre, top: by_name[top].low}),
                         (f"{top} high", {**centre, top: by_name[top].high})]
        case = ctrl + (" +ff" if comp else "")
        for label, values in machines:
            params = machine_for(ctx.params, values)
            ff = friction_ff_v(params) if comp else (0.0, 0.0)
            runtime = ctx.designs.controller(ctrl).runtime(params, friction_ff_v=ff,
                                                            ff_smooth_rad_s=ctx.ff_smooth_rad_s)
            traj = run_closed_loop(params, runtime, study_path(ctx), name=ctrl, seed=ctx.seed)
            runs.append(dataclasses.replace(traj, controller=f"{case} | {label}"))
        if top is not None:
            lines.append(f"- **{case}**: the centre of every range; {top} (largest index of {study.kpi[0]}) at "
                         f"{by_name[top].low:g} and {by_name[top].high:g} {by_name[top].unit}")
    return runs, "Runs shown (the others at the centres of their ranges):\n\n" + "\n".join(lines)


def check_executor(workers: int | None, scheduler: str | None) -> None:
    """:func:`twin.engine.executors.check_executor`, refusing with a :class:`StudyError`."""

    check(workers, scheduler, error=StudyError)


@accepts(machine=MACHINE_OR_PARAMS, study=instance(Study, what="a twin.Study (twin.gsa.study_from_sources(path) makes "
         "one)"), out=optional(PATH), model=MODEL, plots=FLAG, rrd=optional(PATH | FLAG), workers=optional(whole()),
         scheduler=optional(TEXT), force=FLAG, notify=optional(CALLABLE))
def sensitivity(machine, study, out: str | Path | None = None, *, model=None, plots: bool = True,
                rrd: str | Path | bool | None = None, prepared: PreparedStudy | None = None,
                max_sim_hours: float | None = None, **kw):
    """Run a sensitivity study of the twin; return its :class:`~twin.gsa.result.SensitivityResult`.

    result = sensitivity(twin.Machine.from_toml(None), study, "logs/study.parquet", workers=2)

    Parameters
    ----------
    machine : twin.Machine or GantryParams
        The base machine (the parameter file).
    study : twin.gsa.Study
        From :func:`twin.gsa.study_from_mapping` / :func:`~twin.gsa.study_from_sources`, or made directly.
    out : path-like, optional
        The runs' table; see :mod:`twin.gsa.run` for the files beside it.
        A table of the same study is resumed. Default :data:`DEFAULT_OUT`,
        its folder made after every check.
    model : twin.LinearModel, optional
        The design model (default the paper's).
    prepared : PreparedStudy, optional
        ``prepare_twin_study(study, params, model)`` when the caller checked the study already
        (the CLI does, before it creates the default output folder).
    plots : bool
        A bar chart per KPI.
    rrd : path-like or bool, optional
        The recording: the indices beside the traces of a few runs (:func:`representative_runs`);
        True for ``<out stem>.rrd``, None or False for none.
    max_sim_hours : float, optional
        The cap on the study's total simulated time, h (:func:`prepare_twin_study`).
    **kw
        ``workers``, ``scheduler``, ``force``, ``progress``, ``notify`` (:func:`twin.sweep.run_points`).

    Raises
    ------
    StudyError, TwinError
        Before any run: see :func:`prepare_twin_study`; the store's refusals (:func:`twin.sweep.run_points`).
    SweepInterrupted
        On SIGINT/SIGTERM, every finished run saved (a re-run finishes the study).
    """
    from twin.sweep import table_format

    params = getattr(machine, "params", machine)
    check_executor(kw.get("workers"), kw.get("scheduler"))
    if out is not None:
        table_format(out)
    if rrd not in (None, False):
        from twin.recording.core import check_recording_enabled

        check_recording_enabled()
    target = Path(out) if out is not None else DEFAULT_OUT
    # Every path, and any two that are one file, before the designs (the default folder may not be made yet).
    check_paths(target, planned_outputs(study, target, plots=plots, rrd=target.with_suffix(".rrd") if rrd is True
                                        else (None if rrd in (None, False) else rrd)),
                folders=out is not None or target.parent.is_dir())
    prep = prepared if prepared is not None else prepare_twin_study(study, params, model, max_sim_hours=max_sim_hours)
    if out is None:  # the default folder after every check: a refused input must not leave it behind

        out = check_output_dir(DEFAULT_OUT.parent, what="log folder") / DEFAULT_OUT.name
    out = Path(out)
    rrd = out.with_suffix(".rrd") if rrd is True else (None if rrd is False else rrd)

    def record(analyses, path) -> bool:
        from twin.gsa.recording import write_study_recording

        runs, notes = representative_runs(prep, analyses)
        method = "Sobol'" if study.method == "sobol" else "Morris"
        write_study_recording(path, runs, analyses, title=f"{method} study {prep.ctx.sweep_id}", params=params,
                              notes=notes)
        return True

    return run_study(study, prep.ctx, out, task=evaluate_twin, design=prep.design, points=prep.points, plots=plots,
                     record=record if rrd is not None else None, rrd=rrd, model_source=prep.model_source, **kw)
