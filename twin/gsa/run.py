"""Running a study: the design, its points on the sweep engine, the analysis and the files.

result = sensitivity(machine, study, "logs/study.parquet", workers=2)          # on the twin
result = run_study(study, ctx, "logs/ishigami.parquet", task=evaluate_ishigami) # any point evaluator

:func:`run_study` is the plumbing every study shares — the design sampled
once in the parent (:func:`twin.gsa.sampling.make_design`), its points run
by :func:`twin.sweep.run_points` (the sweep's store, executors and signal
handling: resumable, loss-free, failed rows kept), the analysis
(:func:`twin.gsa.analysis.analyse`) and the files written from the rows:

- ``<out>`` — one row per run (Parquet, or CSV for ``.csv``) and its
  database ``<out>.sqlite``;
- ``<out stem>_indices.parquet`` (``.csv``) — one row per KPI, case and
  parameter (``order`` 1) or pair of parameters (``order`` 2);
- ``<out stem>_<kpi>.png`` — a bar chart per KPI (``plots``);
- the recording at ``rrd`` (twin studies).

Every file is checked before any point runs, and on a re-run of the same
study a file it wrote is rewritten from all its rows (one it did not write
is refused unless ``force``). :func:`sensitivity` prepares a study of the
twin: every name and range checked against the machine before any run, the
controllers designed once, the path planned once per process.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Callable

from twin.engine.table import write_table
from twin.errors import arg
from twin.gsa.analysis import analyse
from twin.gsa.plots import plot_kpi, plot_path
from twin.gsa.points import failed_point_row, study_points
from twin.gsa.result import SensitivityResult
from twin.gsa.sampling import make_design
from twin.machine.sim import quiet_mujoco_warnings

INDEX_COLUMNS: tuple[tuple[str, str], ...] = (
    ("sweep_id", "string"), ("kpi", "string"), ("controller", "string"), ("friction_comp", "bool"),
    ("method", "string"), ("order", "int64"), ("parameter", "string"),
    ("S1", "float64"), ("S1_conf", "float64"), ("ST", "float64"), ("ST_conf", "float64"),
    ("S2", "float64"), ("S2_conf", "float64"),
    ("mu", "float64"), ("mu_star", "float64"), ("mu_star_conf", "float64"), ("sigma", "float64"),
    ("blocks_used", "int64"), ("blocks_total", "int64"), ("influential", "bool"),
)
"""The indices table's columns (a parameter pair is written ``a*b`` with ``order`` 2)."""


def study_digest(obj: Any) -> str:
    """16 hex digits of SHA-256 over a JSON form: a study's identity in its store."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str).encode()).hexdigest()[:16]


def index_rows(sweep_id: str, analyses) -> list[dict[str, Any]]:
    """The indices table's rows (:data:`INDEX_COLUMNS`)."""
    rows = []
    for a in analyses:
        common = dict(sweep_id=sweep_id, kpi=a.kpi, controller=a.controller, friction_comp=a.friction_comp,
                      method=a.method, blocks_used=a.blocks_used, blocks_total=a.blocks_total)
        infl = set(a.influential()) if a.defined else set()
        for ix in (*a.sobol, *a.morris):
            rows.append({**dict.fromkeys(c for c, _ in INDEX_COLUMNS), **common, "order": 1,
                         "parameter": ix.parameter, "influential": ix.parameter in infl,
                         **{k: v for k, v in vars(ix).items() if k != "parameter"}})
        for s2 in a.second_order:
            rows.append({**dict.fromkeys(c for c, _ in INDEX_COLUMNS), **common, "order": 2,
                         "parameter": f"{s2.a}*{s2.b}", "S2": s2.S2, "S2_conf": s2.S2_conf, "influential": None})
    return rows


def indices_path(out: Path) -> Path:
    return out.with_name(f"{out.stem}_indices{out.suffix}")


def planned_outputs(study, out: str | Path, *, plots: bool, rrd: str | Path | None) -> list:
    """The files :func:`run_study` writes beside the table (the indices, a plot per KPI, the recording), as
    :func:`twin.io.check_distinct` plans them: checked before the study is prepared."""
    from twin.io import Planned

    out = Path(out)
    planned = [Planned(indices_path(out), "indices table", arg("out"))]
    if plots:
        planned += [Planned(plot_path(out.with_name(out.stem), kpi), "plot", arg("out")) for kpi in study.kpi]
    if rrd is not None:
        given = Path(rrd) != out.with_suffix(".rrd")
        planned.append(Planned(rrd, "recording", arg("rrd") if given else arg("out"), given=given))
    return planned


def run_study(study, ctx, out: str | Path, *, task: Callable, failed: Callable = failed_point_row, design=None,
              points=None, plots: bool = True, record: Callable | None = None, rrd: str | Path | None = None,
              model_source: str = "", **kw) -> SensitivityResult:
    """Run a study's points on the sweep engine, analyse them, write the files; return the typed result.

    Parameters
    ----------
    study : twin.gsa.Study
    ctx : object
        The workers' context (picklable, with ``sweep_id`` and ``columns``).
    out : path-like
        The runs' table (``.parquet`` or ``.csv``); the database is ``<out>.sqlite``.
    task : callable
        ``task(ctx, point) -> row``, module-level: a row per point with the
        study's KPIs (:func:`twin.gsa.points.evaluate_twin`, or an analytic
        function such as :func:`twin.gsa.testfunctions.evaluate_ishigami`).
    failed : callable
        ``failed(ctx, point, message) -> row`` for points that did not run.
    design, points : optional
        The study's design and points, when the caller made them already (else made here).
    plots : bool
        Write a bar chart per KPI.
    record : callable, optional
        ``record(analyses, path) -> bool`` writes the recording at ``rrd``.
    rrd : path-like, optional
    model_source : str
        What the designs came from (reported).
    **kw
        ``workers``, ``scheduler``, ``force``, ``progress``, ``notify``: as :func:`twin.sweep.run_points`.

    Returns
    -------
    SensitivityResult
    """
    from twin import sweep as sw

    out = Path(out)
    design = design if design is not None else make_design(study)
    points = points if points is not None else study_points(study, design)
    memo: dict[str, Any] = {}

    def analysed(rows):
        if "a" not in memo:
            memo["a"] = analyse(study, design, points, rows)
        return memo["a"]

    def write_indices(rows, path):
        write_table(path, index_rows(ctx.sweep_id, analysed(rows)[0]), INDEX_COLUMNS,
                    metadata={"twin_study": json.dumps(study.to_dict())})
        return True

    idx_path = indices_path(out)
    outputs = [sw.Output(idx_path, "indices table", write_indices, by=arg("out"))]
    prefix = out.with_name(out.stem)
    if plots:
        for kpi in study.kpi:
            outputs.append(sw.Output(plot_path(prefix, kpi), "plot",
                                     lambda rows, p, kpi=kpi: plot_kpi(analysed(rows)[0], kpi, p,
                                                                      conf_level=study.conf_level), by=arg("out")))
    if record is not None and rrd is not None:
        given = Path(rrd) != out.with_suffix(".rrd")  # else the default <out stem>.rrd
        outputs.append(sw.Output(Path(rrd), "recording", lambda rows, p: record(analysed(rows)[0], p),
                                 by=arg("rrd") if given else arg("out"), given=given))
    res = sw.run_points(points, ctx, out, spec={"study": study.to_dict(), "kind": "sensitivity"}, task=task,
                        failed=failed, columns=ctx.columns, outputs=outputs,
                        worker_setup=quiet_mujoco_warnings, **kw)
    analyses, failed_pts, warnings = analysed(res.rows)
    written = set(res.written)
    return SensitivityResult(
        study=study, sweep_id=res.sweep_id, analyses=analyses, failed=failed_pts, warnings=warnings, out=res.out,
        database=res.database, indices=idx_path if idx_path in written else None,
        plots=tuple(o.path for o in outputs[1:] if o.what == "plot" and o.path in written),
        rrd=Path(rrd) if rrd is not None and Path(rrd) in written else None, points=len(res.rows), ran=res.ran,
        skipped=res.skipped, wall_s=res.wall_s, executor=res.executor, model_source=model_source,
        notes=tuple(res.notes))
