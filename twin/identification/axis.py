"""One axis identified from a machine's closed-loop logs: its command and its position, as the logs come.

ident = identify_axis([p_step, p_ramp], params, validation=[ll_step], axis="x")
ident.K_M, ident.T_M, ident.coulomb_v        # the first-order-plus-integrator drive, with Coulomb friction
ident.stated                                  # the model the parameter file's constants give
ident.validation_fit_percent                  # per validation log, %

The model is the paper's drive with Coulomb friction at the command,
``dω/dt = (K_M (u − f sign ω) − ω) / T_M``, ``dθ/dt = ω`` (eqs. 12–15). It is
identified from the command the controller logged and the angle it read by
least squares on filtered derivatives (a state-variable filter: the angle's
speed and acceleration and the command, smoothed alike by a Savitzky–Golay
filter of :data:`FILTER_S`, regressed on the moving samples), which needs no
simulation of an integrating axis. It is validated as an integrating axis
can be: over windows of :data:`WINDOW_S`, each started at the measured angle
and speed, simulated from the logged command alone (with sticking), the fit
% of the motion within the windows.

In a closed loop the command depends on the measurement through the
controller, so the angle's noise and every unmodelled force reach the
regressors; the logged command avoids the worst of it (the reference would
put the controller inside the model), but a log of one speed (a ramp)
cannot tell the viscous from the Coulomb term, nor a slow loop (P) the
inertia: docs/identification.md, "Real data".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from controllers.states import AXES
from twin.errors import DataError
from twin.identification.model import _simulate_axis
from twin.identification.validation import _Z99, _xcorr
from twin.loop.results import EdgeResult
from twin.measured.logs import MeasuredLog

__all__ = ["AxisIdentification", "identify_axis", "FILTER_S", "WINDOW_S"]

FILTER_S = 5e-3
"""Length of the Savitzky–Golay filter (cubic) that gives the angle's speed and acceleration, s."""
WINDOW_S = 0.1
"""Length of the validation's windows, s: each starts at the measured state."""
_MOVING_COUNTS = 20.0  # a sample moves when its filtered speed exceeds this many encoder counts per filter length


@dataclass(frozen=True)
class AxisIdentification(EdgeResult):
    """One axis' drive identified from logs, beside the model the stated constants give (SI, commands in V)."""

    axis: str
    K_M: float
    T_M: float
    coulomb_v: float
    stderr: dict
    stated: dict
    fit_percent: dict  # log -> windowed fit % on the identification logs
    validation_fit_percent: dict  # log -> windowed fit % on logs the identification never saw
    residual_tests: dict
    sample_period_s: float
    samples: int

    def to_dict(self) -> dict[str, Any]:
        return {"axis": self.axis, self.axis: {"K_M": self.K_M, "T_M": self.T_M},
                "friction": {"coulomb_v": self.coulomb_v}, "stderr": self.stderr, "stated": self.stated,
                "fit_percent": self.fit_percent, "validation_fit_percent": self.validation_fit_percent,
                "residual_tests": self.residual_tests, "sample_period_s": self.sample_period_s,
                "samples": self.samples, "method": "least squares on filtered derivatives; windowed simulation"}

    def text(self) -> str:
        s = self.stated
        lines = [f"{self.axis.upper()} axis from logged commands and positions: K_M = {self.K_M:.4g} +- "
                 f"{self.stderr['K_M']:.2g} rad/s per V, T_M = {self.T_M:.4g} +- {self.stderr['T_M']:.2g} s, Coulomb "
                 f"{self.coulomb_v:.4g} +- {self.stderr['coulomb_v']:.2g} V ({self.samples} moving samples)",
                 f"the stated constants give K_M = {s['K_M']:.4g} rad/s per V, T_M = {s['T_M']:.4g} s; acceleration "
                 f"per volt K_M/T_M {self.K_M / self.T_M:.4g} identified, {s['K_M'] / s['T_M']:.4g} stated (rad/s^2)"]
        for label, fits in (("identification", self.fit_percent), ("validation", self.validation_fit_percent)):
            for name, f in fits.items():
                lines.append(f"{label} fit over {WINDOW_S:g} s windows, {name}: {f:.2f} %")
        rt = self.residual_tests
        lines.append(f"residual whiteness {'pass' if rt['whiteness']['pass'] else 'fail'} (worst lag "
                     f"{rt['whiteness']['worst_lag']}: {rt['whiteness']['worst_value']:+.3f}, bound {rt['bound']:.3f}); "
                     f"independence of the command {'pass' if rt['independence']['pass'] else 'fail'} (worst lag "
                     f"{rt['independence']['worst_lag']}: {rt['independence']['worst_value']:+.3f})")
        return "\n".join(lines)


def _signals(log: MeasuredLog, params, i: int) -> tuple[np.ndarray, ...]:
    """Angle (rad), its filtered speed and acceleration, the filtered command, the command, and the count size."""
    from scipy.signal import savgol_filter  # SciPy, loaded when an axis is identified

    if log.u_v is None:
        raise DataError(f"log {log.source!r} has no command (u_{AXES[i]}_v); identification needs the command the "
                        f"controller sent and the position it read")
    ax = params.axis(AXES[i])
    T = log.period_s
    win = max(5, int(round(FILTER_S / T)) | 1)
    if log.n_samples < 3 * win:
        raise DataError(f"log {log.source!r} has {log.n_samples} rows; expected at least {3 * win} to identify from")
    theta = log.xy_m[:, i] / ax.m_per_rad
    u = log.u_v[:, i]
    w = savgol_filter(theta, win, 3, deriv=1, delta=T)
    a = savgol_filter(theta, win, 3, deriv=2, delta=T)
    uf = savgol_filter(u, win, 3)
    return theta, w, a, uf, u, 2.0 * math.pi / ax.encoder_counts_per_rev, win * T


def _windows(theta: np.ndarray, w: np.ndarray, u: np.ndarray, p: tuple, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Measured and simulated motion within each window from its measured start (angle increments), rad."""
    K_M, T_M, f = p
    n = max(10, int(round(WINDOW_S / T)))
    meas, sim = [], []
    for a in range(0, theta.size - n + 1, n):
        b = a + n
        s = _simulate_axis([K_M, T_M, 0.0, f, 0.0, 0.0, float(w[a])], T, u[a:b], np.zeros(n))
        meas.append(theta[a:b] - theta[a])
        sim.append(s)
    return np.concatenate(meas), np.concatenate(sim)


def _fit(meas: np.ndarray, sim: np.ndarray) -> float:
    spread = np.linalg.norm(meas - meas.mean())
    return float(100.0 * (1.0 - np.linalg.norm(meas - sim) / spread)) if spread > 0 else float("nan")


def _tests(res: np.ndarray, u: np.ndarray, max_lag: int = 25) -> dict:
    """Whiteness of the residual and its independence of the command (MATLAB ``resid``'s, one output)."""
    n = res.size
    bound = _Z99 / np.sqrt(n)
    pos, both = np.arange(1, max_lag + 1), np.arange(-max_lag, max_lag + 1)

    def verdict(values, lags):
        k = int(np.argmax(np.abs(values)))
        return {"pass": bool(np.all(np.abs(values) <= bound)), "worst_lag": int(lags[k]),
                "worst_value": float(values[k]), "n_outside": int(np.sum(np.abs(values) > bound)),
                "n_lags": int(lags.size)}

    return {"whiteness": verdict(_xcorr(res, res, pos), pos), "independence": verdict(_xcorr(res, u, both), both),
            "bound": float(bound), "n_samples": int(n)}


def identify_axis(logs: Sequence[MeasuredLog], params, *, validation: Sequence[MeasuredLog] = (),
                  axis: str = "x") -> AxisIdentification:
    """Identify one axis' drive from logs with its command (module notes); validate on other logs.

    ident = identify_axis(logs, params, validation=(), axis="x")

    Raises :class:`DataError` for a log without the command, too short a log,
    logs of different sample periods, or data in which the axis does not move.
    """
    i = AXES.index(axis)
    if not logs:
        raise DataError("expected at least one log to identify from")
    T = logs[0].period_s
    for lg in [*logs, *validation]:
        if abs(lg.period_s - T) > 1e-6 * T:
            raise DataError(f"all logs must share one sample period; {lg.source!r} has {lg.period_s:g} s against {T:g} s")
    rows, ys = [], []
    for lg in logs:
        _, w, a, uf, _, q, span = _signals(lg, params, i)
        moving = np.abs(w) > _MOVING_COUNTS * q / span
        rows.append(np.column_stack([w[moving], uf[moving], np.sign(w[moving])]))
        ys.append(a[moving])
    X, y = np.vstack(rows), np.concatenate(ys)
    if X.shape[0] < 10 * X.shape[1]:
        raise DataError(f"the axis hardly moves in these logs ({X.shape[0]} moving samples); expected motion to "
                        f"identify from")
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    cov = np.linalg.pinv(X.T @ X) * float(res @ res) / max(1, X.shape[0] - 3)
    a1, b0, c = coef
    if not (a1 < 0.0 and b0 != 0.0):  # no drive to identify: K_M, T_M and the friction would divide by zero
        why = "its command does not move it" if b0 == 0.0 else f"its speed does not decay (rate {a1:.3g} 1/s)"
        raise DataError(f"the logs give axis {axis} no first-order drive to identify ({why}); expected logs in which "
                        f"the logged command drives the axis")
    T_M = -1.0 / a1
    K_M, f = b0 * T_M, -c / b0
    # Standard errors by the delta method: T_M = -1/a1, K_M = -b0/a1, f = -c/b0.
    g = np.array([[1 / a1**2, 0, 0], [b0 / a1**2, -1 / a1, 0], [0, c / b0**2, -1 / b0]])
    sd = np.sqrt(np.clip(np.diag(g @ cov @ g.T), 0.0, None))
    p = (K_M, T_M, f)
    fits, vfits, resid, inputs = {}, {}, [], []
    for store, group in ((fits, logs), (vfits, validation)):
        for lg in group:
            theta, w, _, _, u, _, _ = _signals(lg, params, i)
            meas, sim = _windows(theta, w, u, p, T)
            store[lg.source] = _fit(meas, sim)
            if store is fits:
                resid.append(meas - sim)
                inputs.append(u[:meas.size])
    d = params.derived().x if axis == "x" else params.derived().y
    return AxisIdentification(
        axis=axis, K_M=float(K_M), T_M=float(T_M), coulomb_v=float(f),
        stderr={"T_M": float(sd[0]), "K_M": float(sd[1]), "coulomb_v": float(sd[2])},
        stated={"K_M": d.K_M, "T_M": d.T_M, "source": "the parameter file's drive constants (friction off)"},
        fit_percent=fits, validation_fit_percent=vfits,
        residual_tests=_tests(np.concatenate(resid), np.concatenate(inputs)), sample_period_s=T, samples=int(y.size))
