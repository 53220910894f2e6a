"""The search of a tuning: a seeded global sample, then a local polish, every evaluation kept in a store.

best = search(ctx, table, n_global=16, max_polish=40, workers=2, progress=say)

1. **Global**: the start and ``n_global`` points of a scrambled Sobol'
   sequence (``scipy.stats.qmc.Sobol``, seeded) over the keys' ranges (log
   ranges in their logarithm), run in parallel on the sweep engine.
2. **Polish**: Nelder–Mead (``scipy.optimize.minimize``, bounded to the
   ranges) from the best global point, one candidate at a time (its machines
   in parallel), at most ``max_polish`` evaluations.

Why SciPy: the objective is a closed-loop run of a few seconds, non-smooth
(a circularity is a max minus a min; saturation and margins are thresholds)
and deterministic; a space-filling sample and a derivative-free simplex need
no gradient and no more than a few dozen runs, which is the budget of a
tuning on two cores. A Bayesian optimiser would add a dependency to save a
few of those runs.

A candidate's score is its objective if every constraint is met on every
machine of the objective set, else ``PENALTY`` plus its normalised
violations (so the simplex is led back to the feasible region). Every
evaluation is a row of the engine's store (``<table>`` and its
``.sqlite``), keyed by the candidate's values: a tuning run again after an
interrupt replays the finished ones from the store and goes on where it stopped.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twin.engine.executors import keep_pools
from twin.engine.run import run_points
from twin.tune.evaluate import (
    COLUMNS,
    TuneContext,
    evaluate_point,
    failed_row,
    point_for,
)

__all__ = ["PENALTY", "SearchResult", "score", "search"]

PENALTY = 1e6
"""The score of a candidate that violates a constraint, before its violations are added."""


@dataclass(frozen=True)
class SearchResult:
    """What the search found: the best values, their score, and every row of the store."""

    best: tuple
    best_score: float
    start_score: float
    rows: list
    evaluations: int
    global_points: int
    polish_points: int


def score(ctx: TuneContext, rows: Sequence[dict[str, Any]]) -> float:
    """One candidate's score from its rows (one per machine of the objective set): the worst objective, or a penalty."""
    worst, violation = -math.inf, 0.0
    for row in rows:
        if row.get("error") or not row.get("stable"):
            violation += 10.0
            continue
        for c in ctx.constraints:
            v = row.get(c.name)
            if v is None and c.name == "saturation_fraction" and not row.get("ran"):
                continue  # not run: a linear constraint failed, counted below
            s = c.slack(v)
            if s < 0:
                violation += min(-s / max(abs(c.limit), 1e-3 if c.name != "saturation_fraction" else 1e-2), 10.0)
        if row.get("ran") and row.get("objective") is not None:
            worst = max(worst, float(row["objective"]))
    if violation > 0 or worst == -math.inf:
        return PENALTY * (1.0 + violation)
    return worst


class _Evaluator:
    """Runs candidates through the engine's store, counting them; ``__call__`` scores one in the unit cube."""

    def __init__(self, ctx: TuneContext, table: Path, variants: Sequence[int], workers: int, force: bool,
                 progress: Callable[[str], None] | None):
        self.ctx, self.table, self.variants, self.workers = ctx, table, list(variants), workers
        self.force, self.progress, self.index, self.stage = force, progress, 0, "global"
        self.rows: dict[str, dict] = {}
        self.count = self.candidates = 0

    def values(self, u: np.ndarray) -> tuple:
        return tuple(k.from_unit(float(min(max(x, 0.0), 1.0))) for k, x in zip(self.ctx.keys, u))

    def run(self, candidates: Sequence[tuple], label: str) -> list[float]:
        """Score several candidates at once (their points run in parallel); return their scores in order.

        In the global stage the first candidate is the start, run even where a margin fails (the "before").
        """
        points = []
        for j, vals in enumerate(candidates):
            stage = "start" if self.stage == "global" and j == 0 else self.stage
            for v in self.variants:
                points.append(point_for(self.ctx, vals, v, self.index, stage))
                self.index += 1
        done = {"n": 0}

        def report(finished, total, row):
            if self.progress and row is not None:
                done["n"] += 1
                self.progress(f"{label}: {done['n']}/{len(points)} done ({self.count + done['n']} evaluations)")

        workers = min(self.workers, len(points))
        res = run_points(points, self.ctx, self.table, spec={"study": "tune", "tune_id": self.ctx.sweep_id},
                         task=evaluate_point, failed=failed_row, columns=COLUMNS,
                         workers=workers if workers > 1 else 0,  # one at a time: in this process, its twin kept
                         force=self.force and self.count == 0,
                         progress=report, min_write_interval_s=5.0)
        self.count += len(points)
        self.rows.update({r["point_id"]: r for r in res.rows})
        n = len(self.variants)
        return [score(self.ctx, res.rows[i * n:(i + 1) * n]) for i in range(len(candidates))]

    def __call__(self, u: np.ndarray) -> float:
        self.candidates += 1
        return self.run([self.values(u)], f"polish, candidate {self.candidates}")[0]


def _sobol(n_keys: int, n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc  # SciPy, loaded when a tuning runs

    if n <= 0:
        return np.zeros((0, n_keys))
    m = max(0, math.ceil(math.log2(n)))  # a whole power of two keeps the sequence balanced; the first n of it
    return qmc.Sobol(d=n_keys, scramble=True, seed=seed).random_base2(m)[:n]


def search(ctx: TuneContext, table: str | Path, *, n_global: int = 16, max_polish: int = 40, workers: int = 1,
           objective_variants: Sequence[int] = (0,), force: bool = False,
           progress: Callable[[str], None] | None = None) -> SearchResult:
    """The global sample then the polish (module notes); every evaluation lands in ``table``'s store."""
    from scipy.optimize import minimize  # SciPy, loaded when a tuning runs

    with keep_pools():  # one local pool for the global sample and every polish candidate
        ev = _Evaluator(ctx, Path(table), objective_variants, workers, force, progress)
        start_u = np.array([k.to_unit(v) for k, v in zip(ctx.keys, _start_values(ctx))])
        cube = _sobol(len(ctx.keys), n_global, ctx.seed)
        candidates = [tuple(_start_values(ctx))] + [ev.values(u) for u in cube]
        scores = ev.run(candidates, f"global search ({len(candidates)} candidates)")
        i_best = int(np.argmin(scores))
        u0 = start_u if i_best == 0 else cube[i_best - 1]
        best_u, best_s = u0, scores[i_best]
        ev.stage = "polish"
        if max_polish > 0:
            step = 0.1
            simplex = np.vstack([u0] + [np.clip(u0 + step * e, 0, 1) if u0 @ e + step <= 1 else u0 - step * e
                                        for e in np.eye(len(u0))])
            res = minimize(ev, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(u0),
                           options={"maxfev": max_polish, "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-3})
            if res.fun < best_s:
                best_u, best_s = np.asarray(res.x), float(res.fun)
    return SearchResult(best=ev.values(best_u), best_score=best_s, start_score=scores[0],
                        rows=list(ev.rows.values()), evaluations=ev.count, global_points=len(candidates),
                        polish_points=ev.count // max(len(ev.variants), 1) - len(candidates))


def _start_values(ctx: TuneContext) -> list[float]:
    from twin.tune.spec import values_of

    vals = values_of(ctx.start, ctx.keys)
    return [min(max(v, k.lo), k.hi) for v, k in zip(vals, ctx.keys)]


def rows_of(rows: Sequence[dict[str, Any]], values: Sequence[float]) -> list[dict[str, Any]]:
    """The rows of one candidate (every machine), by its values."""
    want = [float(f"{v:.12g}") for v in values]
    return [r for r in rows if [float(f"{v:.12g}") for v in json.loads(r["values"])] == want]
