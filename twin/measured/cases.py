"""A measured log with the controller that made it, the rows a calibration fits and those it validates on.

case = make_case(log, controller, fit_window_s=(0, 1.73), validate_window_s=(1.73, 5.3))
e_twin = tracking_error(params, case, case.fit_rows, seed=0)        # the twin's tracking error on those rows, m

A run of the twin on a case starts where the log is at rest before the rows
it needs (the reference constant, the measured error within two encoder
quanta of 0 ever since the log began: the controller's state is then the one
it starts with), and ends at the last row needed: a 5 s log whose motion
starts at 1 s costs the twin 4 s of run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin.errors import DataError, arg
from twin.loop.closedloop import run_closed_loop
from twin.loop.registry import Design
from twin.machine.sim import Twin
from twin.measured.logs import MeasuredLog, twin_positions

__all__ = ["LogCase", "make_case", "start_row", "tracking_error", "replay_speed", "measured_speed", "logged_speed",
           "REST_QUANTA",
           "START_MARGIN_S", "SPEED_WINDOW_S", "TARGETS"]

REST_QUANTA = 2.0
"""A log is at rest where its measured error has stayed within this many encoder quanta of 0."""
START_MARGIN_S = 0.02
"""A run starts at least this long before the first row it scores, s."""
SPEED_WINDOW_S = 0.005
"""Span of the Savitzky-Golay differentiator that turns logged positions into speeds (the twin's alike), s."""
TARGETS = ("tracking", "replay", "both")
"""What a calibration fits: the closed loop's tracking error, the open-loop replay's speed, or both."""


@dataclass(frozen=True, eq=False)
class LogCase:
    """One log, its controller, and which of its rows are fitted and validated.

    Attributes
    ----------
    log : MeasuredLog
    controller : ControllerFile or twin.loop.registry.Controller
    fit_rows, validate_rows : (N,) bool ndarray
        Rows of the log in the fit and in the validation (``validate_rows``
        all False when there is none).
    fit_window_s, validate_window_s : (float, float) or None
        The spans they come from (None: the whole log for the fit, none for the validation).
    """

    log: MeasuredLog
    controller: Any = field(repr=False)
    fit_rows: np.ndarray = field(repr=False)
    validate_rows: np.ndarray = field(repr=False)
    fit_window_s: tuple | None = None
    validate_window_s: tuple | None = None

    @property
    def name(self) -> str:
        return getattr(self.controller, "name", str(self.controller))

    @property
    def axes(self) -> tuple[str, ...]:
        return self.log.axes

    def measured_error(self, rows: np.ndarray) -> np.ndarray:
        """The measured tracking error on ``rows``, m (N, 2)."""
        return self.log.xy_m[rows] - self.log.ref_xy_m[rows]


def make_case(log: MeasuredLog, controller, params, *, fit_window_s=None, validate_window_s=None) -> LogCase:
    """A :class:`LogCase`; refused when the log has no measured positions or the windows overlap."""
    if not log.has_measured:
        raise DataError(f"log {log.source!r} has no measured positions (x_mm, y_mm); expected a closed-loop log")
    if isinstance(controller, str):
        controller = Design.of(None, params).controller(controller)
    fit = log.window_mask(fit_window_s, "fit window")
    val = (log.window_mask(validate_window_s, "validation window") if validate_window_s is not None
           else np.zeros(log.n_samples, dtype=bool))
    if np.any(fit & val):
        raise DataError(f"the validation window {validate_window_s[0]:g}:{validate_window_s[1]:g} s overlaps the fit "
                        f"window {_span(fit_window_s)} of {log.source!r}; expected separate spans (the validation must be "
                        f"data the fit never saw)")
    return LogCase(log=log, controller=controller, fit_rows=fit, validate_rows=val,
                   fit_window_s=None if fit_window_s is None else tuple(float(v) for v in fit_window_s),
                   validate_window_s=None if validate_window_s is None else tuple(float(v) for v in validate_window_s))


def _span(w) -> str:
    return "(the whole log)" if w is None else f"{w[0]:g}:{w[1]:g} s"


def start_row(log: MeasuredLog, first: int, quantum_m: float) -> int:
    """The latest row at least :data:`START_MARGIN_S` before ``first`` at which the log has been at rest since row 0."""
    e = np.abs(log.xy_m - log.ref_xy_m).max(axis=1)
    moving = np.abs(np.diff(log.ref_xy_m, axis=0)).max(axis=1) > 0.0
    still = (e <= REST_QUANTA * quantum_m) & np.concatenate([[True], ~moving])
    broken = np.flatnonzero(~still)
    rest_until = int(broken[0]) - 1 if broken.size else log.n_samples - 1
    margin = int(round(START_MARGIN_S / log.period_s))
    return max(0, min(rest_until, first - margin))


def _quantum_m(params) -> float:
    return min(2 * np.pi * a.m_per_rad / a.encoder_counts_per_rev for a in (params.x, params.y))


def tracking_error(params, case: LogCase, rows: np.ndarray, *, seed: int = 0, position: str = "feedback",
                   runtime: Any = None) -> np.ndarray:
    """The twin's tracking error on ``rows`` of the case's log, m (N, 2): one closed-loop run on its reference.

    The run spans the log from a rest row before the first of ``rows``
    (:func:`start_row`) to the last; its positions are read at the log's
    times (linear between servo ticks when the periods differ).
    """
    log = case.log
    idx = np.flatnonzero(rows)
    first, last = int(idx[0]), int(idx[-1])
    k0 = start_row(log, first, _quantum_m(params))
    ref = log.reference(params, start_row=k0, until_s=float(log.clock_s[last]))
    ctrl = runtime if runtime is not None else case.controller.runtime(params)
    traj = run_closed_loop(params, ctrl, ref, name=case.name, seed=seed)
    grid = twin_positions(traj, params, position)
    t = log.t_s[idx] - log.t_s[k0]
    if np.any(t > traj.t_s[-1] + 1e-9 * params.sim.servo_period_s):  # pragma: no cover - the reference covers them
        raise DataError(f"the twin's run of {log.source!r} ends before the rows it scores")
    xy = np.column_stack([np.interp(t, traj.t_s, grid[:, i]) for i in range(2)])
    return xy - log.ref_xy_m[idx]


def measured_speed(xy_m: np.ndarray, period_s: float) -> np.ndarray:
    """Speeds from sampled positions, m/s (N, 2): a quadratic Savitzky-Golay derivative over
    :data:`SPEED_WINDOW_S` (the encoder's quantisation averaged out, the phase kept)."""
    # Imported here: scipy.signal takes 0.4 s to import, and most commands that import this module never need it.
    from scipy.signal import savgol_filter

    n = xy_m.shape[0]
    window = max(5, int(round(SPEED_WINDOW_S / period_s)) | 1)
    if n < window:
        return np.gradient(xy_m, period_s, axis=0) if n > 1 else np.zeros_like(xy_m)
    return savgol_filter(xy_m, window, 2, deriv=1, delta=period_s, axis=0, mode="interp")


def replay_speed(params, case: LogCase, rows: np.ndarray, *, seed: int = 0, twin=None) -> np.ndarray:
    """The twin driven open loop by the log's own command: its speed on ``rows``, m/s (N, 2).

    The replay starts at a rest row before the first of ``rows`` at the
    measured position and holds each logged command until the next log row
    (the command reaches the drive after ``command_delay_s``, as in the loop).
    Speed, not position, is compared: an integrating axis driven open loop
    drifts in position, while its speed forgets an error in its start. The
    twin's feedback positions go through the same differentiator as the log's
    (:func:`measured_speed`), so the comparison sees the same filter on both.
    """
    log = case.log
    if log.u_v is None:
        raise DataError(f"log {log.source!r} has no command (u_x_V); the replay target drives the twin with the "
                        f"logged command: expected a log that carries it, or {arg('target')} tracking")
    idx = np.flatnonzero(rows)
    first, last = int(idx[0]), int(idx[-1])
    k0 = start_row(log, first, _quantum_m(params))
    T = params.sim.servo_period_s
    t_rel = log.t_s[k0:last + 1] - log.t_s[k0]
    n = int(np.floor(t_rel[-1] / T + 1e-9)) + 1
    held = np.searchsorted(t_rel, np.arange(n) * T + 1e-9 * T, side="right") - 1  # the latest log row at each tick
    u = log.u_v[k0:last + 1][held]
    tw = twin if twin is not None else Twin(params, seed=seed)
    tw.reset(seed)
    r = np.array([params.x.m_per_rad, params.y.m_per_rad])
    tw.set_state(log.xy_m[k0] / r)
    pos = np.empty((n, 2))
    for k in range(n):
        tw.read_feedback(pos[k])
        tw.tick(u[k])
    xy = np.column_stack([np.interp(t_rel, np.arange(n) * T, pos[:, i] * r[i]) for i in range(2)])
    return measured_speed(xy, log.period_s)[idx - k0]


def logged_speed(params, case: LogCase, rows: np.ndarray) -> np.ndarray:
    """The log's own speed on ``rows``, m/s (N, 2), differentiated over the span :func:`replay_speed` replays."""
    log = case.log
    idx = np.flatnonzero(rows)
    k0 = start_row(log, int(idx[0]), _quantum_m(params))
    return measured_speed(log.xy_m[k0:int(idx[-1]) + 1], log.period_s)[idx - k0]
