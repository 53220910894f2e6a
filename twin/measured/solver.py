"""The calibration's solver: its residual (picklable, run in worker processes), the global and local
stages, and what the Jacobian at the solution says of each parameter (:mod:`twin.measured.calibrate`
orchestrates them; its docstring gives the method)."""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Sequence

import numpy as np

from twin.errors import DataError
from twin.loop.errors import USER_ERRORS
from twin.machine.sim import quiet_mujoco_warnings
from twin.measured.calibration import CalibratedParameter
from twin.measured.cases import LogCase, logged_speed, replay_speed, tracking_error
from twin.measured.parameters import FreeParameter, with_values

CORRELATION_FLAG = 0.95
"""|correlation| of two estimates above which they trade against each other (not separately identifiable)."""
MAX_RELATIVE_STDERR = 0.5
"""A standard error above this fraction of the value (of the scale, for a value near 0) leaves it undetermined."""
DIFF_STEP = 1e-3
"""Step of the finite-difference Jacobian in the solvers' coordinates."""
FINE_COUNTS_PER_REV = 2**26
"""Encoder counts per revolution of the fit's ideal feedback (the most the parameter file allows)."""
_FAILED = 10.0  # residual of an evaluation whose parameters the twin refuses or whose run diverges (per row)
GLOBAL_POPSIZE = 5
GLOBAL_GENERATIONS = 6


def ideal_feedback(params):
    """``params`` with noise-free feedback at the finest resolution: the fit's residual is then smooth."""
    fine = dict(encoder_noise_counts=0.0, encoder_counts_per_rev=FINE_COUNTS_PER_REV, scale_resolution_m=1e-9)
    return dataclasses.replace(params, x=dataclasses.replace(params.x, **fine), y=dataclasses.replace(params.y, **fine))


class Objective:
    """The calibration's residual as a function of the solvers' coordinates (picklable: run in worker processes).

    Per case one block per target: the closed loop's tracking error against
    the log's (``"tracking"``), the open-loop replay's speed against the
    log's (``"replay"``), each scaled by the spread of its measured signal.
    """

    def __init__(self, params, free: Sequence[FreeParameter], cases: Sequence[LogCase], seed: int,
                 target: str = "tracking"):
        self.params = ideal_feedback(params)
        self.free = tuple(free)
        self.seed = seed
        self.cases = tuple(cases)
        kinds = ("tracking", "replay") if target == "both" else (target,)
        self.blocks = []  # (case, kind, scored axes, measured signal, spread)
        for c in self.cases:
            for kind in kinds:
                e = c.measured_error(c.fit_rows) if kind == "tracking" else logged_speed(self.params, c, c.fit_rows)
                spread = np.linalg.norm(e - e.mean(axis=0), axis=0)
                axes = [i for i, ax in enumerate("xy") if ax in c.axes and spread[i] > 0.0]
                self.blocks.append((c, kind, axes, e, spread))
        if not any(axes for _, _, axes, _, _ in self.blocks):
            raise DataError("the measured tracking error is constant over every fit window; nothing to fit")
        self.size = sum(len(axes) * e.shape[0] for _, _, axes, e, _ in self.blocks)

    def values(self, z: np.ndarray) -> list[float]:
        return [fp.from_z(float(v)) for fp, v in zip(self.free, z)]

    def residual(self, z: np.ndarray) -> np.ndarray:
        try:
            p = with_values(self.params, self.free, self.values(z))
            out = []
            for case, kind, axes, e, spread in self.blocks:
                if kind == "tracking":
                    et = tracking_error(p, case, case.fit_rows, seed=self.seed)
                else:
                    et = replay_speed(p, case, case.fit_rows, seed=self.seed)
                out += [(et[:, i] - e[:, i]) / spread[i] for i in axes]
            r = np.concatenate(out)
        except USER_ERRORS:
            return np.full(self.size, _FAILED)
        return np.where(np.isfinite(r), r, _FAILED)

    def cost(self, z: np.ndarray) -> float:
        r = self.residual(z)
        return 0.5 * float(r @ r)


_WORKER: Objective | None = None


def _init(objective: Objective) -> None:
    global _WORKER
    quiet_mujoco_warnings()
    _WORKER = objective


def _residual(z: np.ndarray) -> np.ndarray:
    return _WORKER.residual(z)


def _cost(z: np.ndarray) -> float:
    return _WORKER.cost(z)


class Runner:
    """Evaluations on a process pool (or in this process for one worker), counted."""

    def __init__(self, objective: Objective, workers: int):
        self.objective, self.count = objective, 0
        self.pool = ProcessPoolExecutor(workers, initializer=_init, initargs=(objective,)) if workers > 1 else None
        if self.pool is None:
            _init(objective)

    def map(self, func: Callable, zs) -> list:
        zs = list(zs)
        self.count += len(zs)
        if self.pool is None:
            return [func(z) for z in zs]
        return list(self.pool.map(func, zs))

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


def global_stage(runner: Runner, free, z0: np.ndarray, seed: int, progress) -> tuple[np.ndarray, float]:
    """Differential evolution over the search ranges (seeded); the start is one of its first population."""
    from scipy.optimize import (
        differential_evolution,  # SciPy, loaded when a calibration runs
    )

    box = [(fp.to_z(fp.search_lower) if fp.search_lower > 0 or not fp.log else z - 2.0,
            fp.to_z(fp.search_upper)) for fp, z in zip(free, z0)]
    box = [(min(lo, z), max(hi, z)) if hi > lo else (z - 1.0, z + 1.0) for (lo, hi), z in zip(box, z0)]
    n = len(free)
    rng = np.random.default_rng(seed)
    init = rng.uniform([b[0] for b in box], [b[1] for b in box], size=(max(GLOBAL_POPSIZE * n, 5), n))
    init[0] = z0  # the datasheet machine is in the race
    state = {"gen": 0}

    def report(xk, convergence=None):
        state["gen"] += 1
        if progress:
            progress(f"global search: generation {state['gen']}/{GLOBAL_GENERATIONS}, {runner.count} runs")

    res = differential_evolution(_cost, box, init=init, maxiter=GLOBAL_GENERATIONS, seed=seed, polish=False,
                                 updating="deferred", workers=runner.map, callback=report, tol=1e-3)
    return res.x, float(res.fun)


def local_stage(runner: Runner, free, z0: np.ndarray, max_nfev: int, progress):
    """Least squares from ``z0`` within the physical bounds, the Jacobian's columns run in parallel."""
    from scipy.optimize import least_squares  # SciPy, loaded when a calibration runs

    lo, hi = np.array([fp.z_bounds(fp.lower, fp.upper) for fp in free]).T
    z0 = np.clip(z0, lo + 1e-12, hi - 1e-12)
    cache: dict[bytes, np.ndarray] = {}

    def fun(z):
        key = np.asarray(z, float).tobytes()
        if key not in cache:
            cache[key] = runner.map(_residual, [np.asarray(z, float)])[0]
        return cache[key]

    def jac(z, *args):
        f0 = fun(z)
        steps = []
        for j in range(len(z)):
            zj = np.array(z, float)
            h = DIFF_STEP * max(1.0, abs(zj[j]))
            zj[j] = zj[j] + h if zj[j] + h <= hi[j] else zj[j] - h
            steps.append((zj, zj[j] - z[j]))
        cols = runner.map(_residual, [s for s, _ in steps])
        if progress:
            progress(f"least squares: cost {0.5 * float(f0 @ f0):.5g}, {runner.count} runs")
        return np.column_stack([(c - f0) / h for c, (_, h) in zip(cols, steps)])

    sol = least_squares(fun, z0, jac=jac, bounds=(lo, hi), method="trf", x_scale=1.0, max_nfev=max_nfev,
                        xtol=1e-6, ftol=1e-8)
    return sol, jac(sol.x)


def statistics(free, sol, J: np.ndarray, blocks_sizes: list[int]) -> tuple:
    """Standard errors (SI), correlation, condition number, AR(1) inflation (module notes)."""
    m, n = J.shape
    r = sol.fun
    s2 = float(r @ r) / max(m - n, 1)
    rhos = []
    start = 0
    for size in blocks_sizes:
        seg = r[start:start + size]
        start += size
        if seg.size > 2 and np.std(seg) > 0:
            rhos.append(float(np.corrcoef(seg[:-1], seg[1:])[0, 1]))
    rho = float(np.clip(np.mean(rhos) if rhos else 0.0, 0.0, 0.99))
    inflation = math.sqrt((1.0 + rho) / (1.0 - rho))
    norms = np.linalg.norm(J, axis=0)
    cond = float(np.linalg.cond(J / np.where(norms > 0, norms, 1.0))) if np.all(norms > 0) else math.inf
    try:
        cov = np.linalg.pinv(J.T @ J) * s2
        d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        corr = np.clip(cov / np.outer(d, d), -1.0, 1.0)
        std_z = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * inflation
    except np.linalg.LinAlgError:  # pragma: no cover - pinv does not raise on finite input
        std_z, corr = np.full(n, math.inf), np.full((n, n), math.nan)
    std_z = np.where(norms > 0, std_z, math.inf)
    values = [fp.from_z(z) for fp, z in zip(free, sol.x)]
    stderr = [v * s if fp.log else fp.scale * s for fp, v, s in zip(free, values, std_z)]
    return values, stderr, corr, cond, inflation


def estimated_parameters(free, values, stderr, corr) -> tuple[CalibratedParameter, ...]:
    out = []
    keys = [fp.key for fp in free]
    for i, (fp, v, e) in enumerate(zip(free, values, stderr)):
        trades = tuple(keys[j] for j in range(len(keys)) if j != i and abs(corr[i, j]) > CORRELATION_FLAG)
        size = abs(v) if abs(v) > 1e-3 * fp.scale else fp.scale
        identifiable = bool(math.isfinite(e) and e <= MAX_RELATIVE_STDERR * size and not trades)
        out.append(CalibratedParameter(key=fp.key, value=float(v), stderr=float(e), start=fp.start, lower=fp.lower,
                                       upper=fp.upper, correlation=tuple(float(c) for c in corr[i]),
                                       identifiable=identifiable, trades_with=trades))
    return tuple(out)
