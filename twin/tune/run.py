"""``twin tune``: a controller family's gains tuned on a task under the constraints an engineer insists on.

result = tune("machine.toml", family="ccc", keys="contour_gain,x.kp,y.kp", task="ballbar:50,50", out="ccc.toml")

The start is the family's design for the machine (from its own linear
model, :mod:`twin.loop.contouring`), or a controller file of the family
(``start``). The search is :mod:`twin.tune.search`; the evaluations are kept
beside the controller file (``<out>.evaluations.csv`` and its ``.sqlite``),
so an interrupted tuning run again picks up where it stopped. With
``robust="check"`` the tuned gains are run on every machine of
:func:`twin.tune.robust.variants` as well; with ``robust="worst"`` the
search scores the worst of them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import tomli_w

from controllers.contouring.files import law_to_table
from twin.engine.checks import store_files
from twin.engine.executors import default_workers
from twin.engine.ids import study_id
from twin.errors import arg
from twin.io import Planned, check_distinct, check_output_path, write_text_atomic
from twin.loop.budget import check_sim_time, how_many
from twin.loop.registry import Design, friction_ff_v
from twin.machine.machine import LinearModel
from twin.machine.params import params_to_dict
from twin.tune.evaluate import TuneContext, constraint_values
from twin.tune.margins import loop_margins
from twin.tune.result import CandidateReport, TuneResult
from twin.tune.robust import variants
from twin.tune.search import rows_of, search
from twin.tune.spec import (
    FAMILIES,
    TuneError,
    constraints_with_defaults,
    law_with,
    parse_keys,
    parse_task,
    values_of,
)
from twin.tune.task import task_run

__all__ = ["FORMAT_VERSION", "tune"]

FORMAT_VERSION = 1
"""Version of a tuning's evaluations, part of its id."""
DEFAULT_PAYLOAD_SPAN_KG = 1.0
"""A robust check's payload range without ``payload_kg``: the file's payload to 1 kg more (a workpiece)."""


def _start_law(family: str, params, start):
    """The law the tuning starts from: a controller file's, or the family's design on the machine's own model."""
    if start is not None:
        from twin.measured import load_controller_file

        c = load_controller_file(start)
        law = getattr(c, "law", None)
        if law is None or getattr(law, "kind", None) != family:
            raise TuneError(f"--start {start!r} is not a {family} controller file; expected kind = {family!r}")
        return law
    A, B, C, D = params.linear_model()
    model = LinearModel(A, B, C, D, source="the machine's linear model")
    return Design.of(model, params).controller(family).law


def _tune_id(family, law, keys, task, constraints, machines, friction_comp, seed, n_global, robust, start) -> str:
    """The tuning's id (:func:`twin.engine.ids.study_id`): its settings, every machine, the task's file (a part
    program or a log) and the start's controller file, by content."""
    spec = {"version": FORMAT_VERSION, "family": family, "start": law.to_dict(),
            "keys": [(k.key, k.lo, k.hi, k.log) for k in keys], "task": task.__dict__,
            "constraints": [c.text() for c in constraints],
            "machines": [(v.name, params_to_dict(v.params)) for v in machines],
            "friction_comp": friction_comp, "seed": seed, "n_global": n_global, "robust": robust}
    files = ([(task.kind, task.file)] if task.file else []) + ([("controller file", start)] if start else [])
    return study_id(spec, params=machines[0].params, files=files)


def _report(ctx: TuneContext, rows, values, variant: int, machine: str) -> CandidateReport:
    """A candidate's rows on one machine, and its margins recomputed in detail."""
    params = ctx.variants[variant].params
    law = law_with(ctx.start, ctx.keys, values)
    ff = friction_ff_v(params) if ctx.friction_comp else (0.0, 0.0)
    rt = law.runtime(m_per_rad=(params.x.m_per_rad, params.y.m_per_rad), u_limit_v=params.drive.command_limit_v,
                     friction_ff_v=ff)
    m = loop_margins(params, rt)
    vals = constraint_values(m, law.kind)
    row = next((r for r in rows_of(rows, values) if r["variant"] == variant), {})
    vals["saturation_fraction"] = row.get("saturation_fraction")
    return CandidateReport(machine, row.get("objective"), vals, m.to_dict())


def _write(out: Path, law, name: str, header: Sequence[str]) -> None:
    text = "".join(f"# {ln}\n" for ln in header) + tomli_w.dumps(law_to_table(law, name=name))
    write_text_atomic(out, text)


def tune(machine_path, *, family: str, keys: str | Sequence[str], task: str, out: str | Path,
         constraints: Sequence[str] = (), ranges: dict | None = None, start: str | None = None, seed: int = 0,
         n_global: int = 16, max_polish: int = 40, workers: int | None = None, friction_comp: bool = False,
         robust: str | None = None, payload_kg: Sequence[float] | None = None, force: bool = False,
         progress: Callable[[str], None] | None = None, max_sim_hours: float | None = None) -> TuneResult:
    """Tune ``keys`` of ``family`` on ``task`` (module notes); returns a :class:`TuneResult`, the file written.

    ``max_sim_hours`` caps the evaluations' total simulated time, h (every
    candidate the search may score, :func:`twin.loop.budget.check_sim_time`).

    Raises
    ------
    TuneError
        For a family, key, range, task or constraint that cannot be used, before any run.
    """
    t0 = time.perf_counter()
    if family not in FAMILIES:
        raise TuneError(f"twin tune tunes {', '.join(FAMILIES)}; got --controller {family!r}")
    if robust not in (None, "check", "worst"):
        raise TuneError(f"--robust must be check or worst; got {robust!r}")
    machines = variants(machine_path, payload_kg=None)
    if robust is not None:
        p0 = machines[0].params.load.payload_kg
        machines = variants(machine_path, payload_kg=payload_kg or (p0, p0 + DEFAULT_PAYLOAD_SPAN_KG))
    params = machines[0].params
    law = _start_law(family, params, start)
    tk, tsk, cons = parse_keys(keys, law, ranges), parse_task(task), constraints_with_defaults(constraints)
    runs_s = [task_run(tsk, v.params).reference.duration_s for v in machines]  # its travel, its file, before any run
    scored = runs_s if robust == "worst" else runs_s[:1]
    n_candidates = 1 + n_global + max_polish  # the start, the global sample, the polish
    check_sim_time(n_candidates * sum(scored) + (sum(runs_s) if robust else 0.0),
                   how_many(n_candidates, "candidate") + " × " + how_many(len(scored), "machine", max(scored))
                   + (f" + a check on {len(runs_s)} machines" if robust else ""), max_sim_hours=max_sim_hours)
    out = check_output_path(out, force=force, what="controller file")
    if out.suffix.lower() != ".toml":
        raise TuneError(f"--out must be a .toml controller file; got {str(out)!r}")
    table = out.with_name(out.stem + ".evaluations.csv")
    check_distinct([Planned(out, "controller file", arg("out"), given=True),
                    Planned(table, "evaluations table", arg("out")), *store_files(table, by=arg("out"))])
    tid = _tune_id(family, law, tk, tsk, cons, machines, friction_comp, seed, n_global, robust, start)
    ctx = TuneContext(sweep_id=tid, start=law, keys=tk, task=tsk, constraints=cons, variants=tuple(machines),
                      friction_comp=friction_comp, seed=seed)
    objective_set = range(len(machines)) if robust == "worst" else (0,)
    found = search(ctx, table, n_global=n_global, max_polish=max_polish, workers=workers or default_workers(),
                   objective_variants=tuple(objective_set), force=force, progress=progress)
    start_vals = tuple(values_of(law, tk))
    before = _report(ctx, found.rows, [min(max(v, k.lo), k.hi) for v, k in zip(start_vals, tk)], 0, machines[0].name)
    after = _report(ctx, found.rows, found.best, 0, machines[0].name)
    checked = ()
    if robust is not None:
        from twin.tune.search import _Evaluator

        ev = _Evaluator(ctx, table, range(len(machines)), workers or default_workers(), False, progress)
        ev.index, ev.stage = 10**6, "robust"
        ev.run([found.best], "robust check")
        checked = tuple(_report(ctx, list(ev.rows.values()), found.best, i, v.name) for i, v in enumerate(machines))
    tuned = law_with(law, tk, found.best)
    params_after = {k.key: float(v) for k, v in zip(tk, found.best)}
    header = [f"tuned by twin tune: {family} on {tsk.text()}, machine {machine_path or 'the paper machine'}",
              f"{tsk.objective_name}: {before.objective} -> {after.objective} um; tuned "
              + ", ".join(f"{k} = {v:.6g}" for k, v in params_after.items())]
    _write(out, tuned, out.stem, header)
    return TuneResult(family=family, objective_name=tsk.objective_name, task=tsk.text(), before=before, after=after,
                      constraints=cons, parameters=params_after,
                      parameters_before={k.key: float(v) for k, v in zip(tk, start_vals)},
                      controller_file=str(out), evaluations_table=str(table), evaluations=len(found.rows),
                      wall_s=time.perf_counter() - t0, robust=checked, robust_mode=robust,
                      at_range_edge=tuple(k.key for k, v in zip(tk, found.best) if min(abs(k.to_unit(v)),
                                                                                      abs(1 - k.to_unit(v))) < 1e-3))
