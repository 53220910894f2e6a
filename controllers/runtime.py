"""Runtime controllers: one call per servo tick, NumPy in, NumPy out.

The closed loop calls a controller once per servo period (1 kHz by default)
with the measured (quantised) motor angles and the reference; the controller
returns the two drive commands in volts, clamped to the command limit.

- :class:`SpeedEstimator` — motor speeds from encoder angles (backward
  difference at the servo rate, optional first-order low-pass).
- :class:`StateFeedback` — ``u = N r - K x_hat`` (eqs. 19, 32–33) with
  ``x_hat = [omega_hat_x, theta_x, omega_hat_y, theta_y]``.
- :class:`ServoLoop` — a Trio MC206X style loop per axis with P, I, D,
  output-velocity (OV) and velocity feed-forward (VFF) gains (section V).

Both controllers take an optional Coulomb-friction feed-forward
``u_ff = friction_ff_v * tanh(omega_ref / ff_smooth_rad_s)`` (off by default).

This is the hot path, so the per-tick code uses plain float arithmetic on
gains unpacked at construction, validates nothing per tick, and can write
into a caller's array (``out=``) to avoid allocating. It imports neither
MuJoCo, Rerun nor python-control.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from controllers.design.checks import check_shape
from controllers.design.designs import StateFeedbackDesign
from controllers.design.gains import SERVO_GAIN_NAMES, AxisServoGains, ServoGains
from controllers.errors import DesignError
from controllers.speed import SpeedEstimator, positive
from controllers.states import STATES

__all__ = ["SpeedEstimator", "StateFeedback", "ServoLoop"]

_I_WX = STATES.index("omega_x")
_I_TX = STATES.index("theta_x")
_I_WY = STATES.index("omega_y")
_I_TY = STATES.index("theta_y")


def _pair_nonneg(name: str, value: Any, unit: str) -> tuple[float, float]:
    arr = check_shape(name, value, (2,))
    if np.iscomplexobj(arr) or np.any(arr < 0.0):
        raise DesignError(f"{name} must be two values >= 0 {unit} (x, y); got {arr.tolist()}")
    return float(arr[0]), float(arr[1])


class _Clamped:
    """What every runtime loop commanding volts shares: its period, its limit and the clamped output.

    A subclass sets ``_T`` (s) and ``_lim`` (V) when it is made and ends each
    tick with ``return self._emit(u_x, u_y, out)``.
    """

    @property
    def servo_period_s(self) -> float:
        """Servo period T, s."""
        return self._T

    @property
    def u_limit_v(self) -> float:
        """Command limit, V (the output is clamped to +-u_limit_v)."""
        return self._lim

    def _emit(self, u_x: float, u_y: float, out: np.ndarray | None) -> np.ndarray:
        lim = self._lim
        u_x = lim if u_x > lim else (-lim if u_x < -lim else u_x)
        u_y = lim if u_y > lim else (-lim if u_y < -lim else u_y)
        if out is None:
            return np.array((u_x, u_y))
        out[0] = u_x
        out[1] = u_y
        return out


def _out(u_x: float, u_y: float, out: np.ndarray | None) -> np.ndarray:
    """Two commands as a new array, or written into ``out``."""
    if out is None:
        return np.array((u_x, u_y))
    out[0] = u_x
    out[1] = u_y
    return out


def _omega_ref(omega_ref_rad_s: Any) -> tuple[float, float]:
    """The reference speeds as floats (0 for None: no speed reference)."""
    if omega_ref_rad_s is None:
        return 0.0, 0.0
    return float(omega_ref_rad_s[0]), float(omega_ref_rad_s[1])


class _Runtime(_Clamped):
    """What both controllers share: period and limit (checked here), speed estimate, friction feed-forward."""

    def __init__(
        self,
        servo_period_s: float,
        u_limit_v: float,
        speed_cutoff_hz: float | None,
        friction_ff_v: Any,
        ff_smooth_rad_s: float,
    ) -> None:
        self._est = SpeedEstimator(servo_period_s, speed_cutoff_hz)
        self._T = self._est.servo_period_s
        try:
            lim = float(u_limit_v)
        except (TypeError, ValueError):
            raise DesignError(f"u_limit_v must be a number of volts; got {u_limit_v!r}") from None
        if not lim > 0.0:  # also rejects NaN; inf means no saturation
            raise DesignError(f"u_limit_v must be > 0 V; got {u_limit_v!r}")
        self._lim = lim
        self._ff_x, self._ff_y = _pair_nonneg("friction_ff_v", friction_ff_v, "V")
        self._inv_smooth = 1.0 / positive("ff_smooth_rad_s", ff_smooth_rad_s, "rad/s")

    def _ff(self, omega_ref_rad_s: Any) -> tuple[float, float, float, float]:
        """Reference speeds and the friction feed-forward, as floats."""
        if omega_ref_rad_s is None:
            return 0.0, 0.0, 0.0, 0.0
        return self._ff_of(float(omega_ref_rad_s[0]), float(omega_ref_rad_s[1]))

    def _ff_of(self, wr_x: float, wr_y: float) -> tuple[float, float, float, float]:
        """The reference speeds (floats) and their friction feed-forward."""
        ff_x = self._ff_x * math.tanh(wr_x * self._inv_smooth) if self._ff_x else 0.0
        ff_y = self._ff_y * math.tanh(wr_y * self._inv_smooth) if self._ff_y else 0.0
        return wr_x, wr_y, ff_x, ff_y


class StateFeedback(_Runtime):
    """State feedback with reference pre-filter, ``u = N r - K x_hat``.

    ctrl = StateFeedback(K, N, servo_period_s=1e-3, u_limit_v=10.0, ...)
    u_v = ctrl(theta_meas_rad, theta_ref_rad, omega_ref_rad_s=None, out=None)

    Parameters
    ----------
    K : (2, 4) array_like
        State-feedback gain on :data:`~controllers.states.STATES` (V per rad/s, V per rad).
    N : (2, 2) array_like
        Reference pre-filter (F of eq. 19 or N of eq. 33), V per rad.
    servo_period_s : float, optional
        Servo period T, s (default 1e-3).
    u_limit_v : float, optional
        Command limit, V (default 10; ``inf`` disables the clamp).
    speed_cutoff_hz : float or None, optional
        Low-pass of the speed estimate (:class:`SpeedEstimator`), Hz.
    friction_ff_v : (2,) array_like, optional
        Coulomb feed-forward amplitude per axis, V (default 0: off).
    ff_smooth_rad_s : float, optional
        Reference speed at which the feed-forward reaches tanh(1) = 76 % of
        its amplitude, rad/s (default 1).

    Notes
    -----
    Per tick, with ``x_hat = [omega_hat_x, theta_x, omega_hat_y, theta_y]``
    from the measured angles (speeds by :class:`SpeedEstimator`)::

        u = clamp(N r - K x_hat + friction_ff_v tanh(omega_ref / ff_smooth_rad_s), +-u_limit_v)

    The reference speed ``omega_ref_rad_s`` enters only through the friction
    feed-forward: the paper's law (eqs. 19, 32) has no speed reference.

    Calling: ``theta_meas_rad`` and ``theta_ref_rad`` are (2,) rad,
    ``omega_ref_rad_s`` (2,) rad/s or None; returns (2,) V, a new array, or
    `out` filled in place. Inputs are not validated per tick.

    Example
    -------
    >>> ctrl = StateFeedback([[0.15, 9.11, 0, 0], [0, 0, 0.05, 4.39]], [[9.11, 0], [0, 4.39]], 1e-3)
    >>> ctrl(np.zeros(2), np.array([0.1, 0.0])).round(3).tolist()
    [0.911, 0.0]
    """

    def __init__(
        self,
        K: Any,
        N: Any,
        servo_period_s: float = 1e-3,
        u_limit_v: float = 10.0,
        speed_cutoff_hz: float | None = None,
        friction_ff_v: Any = (0.0, 0.0),
        ff_smooth_rad_s: float = 1.0,
    ) -> None:
        K = check_shape("K", K, (2, len(STATES)))
        N = check_shape("N", N, (2, 2))
        if np.iscomplexobj(K) or np.iscomplexobj(N):
            raise DesignError("K and N must be real; got complex entries")
        super().__init__(servo_period_s, u_limit_v, speed_cutoff_hz, friction_ff_v, ff_smooth_rad_s)
        self._K = K
        self._N = N
        self._k = tuple(tuple(float(K[i, j]) for j in (_I_WX, _I_TX, _I_WY, _I_TY)) for i in range(2))
        self._n = tuple(tuple(float(v) for v in row) for row in N)

    @classmethod
    def from_design(cls, design: StateFeedbackDesign, *, discrete: bool = True, **kwargs: Any) -> StateFeedback:
        """Build from a :class:`~controllers.design.StateFeedbackDesign`.

        ctrl = StateFeedback.from_design(design, discrete=True, **kwargs)

        With ``discrete=True`` (default) the controller runs the design's
        ``K_d``, ``N_d`` at its ``servo_period_s`` (a different
        ``servo_period_s`` in `kwargs` is refused: the gains hold only at the
        period they were designed for); with ``discrete=False`` its
        continuous ``K``, ``N``. Other `kwargs` as the constructor's.
        """
        if not isinstance(design, StateFeedbackDesign):
            raise DesignError(f"design must be a StateFeedbackDesign; got {type(design).__name__}")
        if not discrete:
            return cls(design.K, design.N, **kwargs)
        T = kwargs.setdefault("servo_period_s", design.servo_period_s)
        if T != design.servo_period_s:
            raise DesignError(f"the discrete {design.name} design holds at its servo period "
                              f"{design.servo_period_s:g} s; got servo_period_s={T!r}")
        return cls(design.K_d, design.N_d, **kwargs)

    @property
    def K(self) -> np.ndarray:
        """The state-feedback gain (a copy), (2, 4)."""
        return self._K.copy()

    @property
    def N(self) -> np.ndarray:
        """The reference pre-filter (a copy), (2, 2)."""
        return self._N.copy()

    def reset(self) -> None:
        """Restore the state after construction (speed estimator)."""
        self._est.reset()

    def __call__(
        self,
        theta_meas_rad: np.ndarray,
        theta_ref_rad: np.ndarray,
        omega_ref_rad_s: np.ndarray | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        try:  # arrays, as the loop passes them: tolist is the cheapest read of two floats
            th_x, th_y = theta_meas_rad.tolist()
            r_x, r_y = theta_ref_rad.tolist()
        except AttributeError:  # any other pair of numbers
            th_x, th_y = map(float, theta_meas_rad)
            r_x, r_y = map(float, theta_ref_rad)
        if (self._ff_x or self._ff_y) and omega_ref_rad_s is not None:  # the speeds enter only the feed-forward
            u = self.step_floats(th_x, th_y, r_x, r_y, float(omega_ref_rad_s[0]), float(omega_ref_rad_s[1]))
        else:
            u = self.step_floats(th_x, th_y, r_x, r_y)
        if out is None:
            return np.array(u)
        out[0], out[1] = u
        return out

    def step_floats(self, th_x: float, th_y: float, r_x: float, r_y: float, wr_x: float = 0.0,
                    wr_y: float = 0.0) -> tuple[float, float]:
        """One tick on plain floats, what the closed loop's fused path calls: measured angles, reference
        angles (rad) and reference speeds (rad/s) in, the clamped commands ``(u_x, u_y)`` (V) out."""
        w_x, w_y = self._est.update(th_x, th_y)
        (k0, k1, k2, k3), (k4, k5, k6, k7) = self._k
        (n0, n1), (n2, n3) = self._n
        u_x = n0 * r_x + n1 * r_y - (k0 * w_x + k1 * th_x + k2 * w_y + k3 * th_y)
        u_y = n2 * r_x + n3 * r_y - (k4 * w_x + k5 * th_x + k6 * w_y + k7 * th_y)
        if self._ff_x or self._ff_y:  # the feed-forward, when there is one
            _, _, ff_x, ff_y = self._ff_of(wr_x, wr_y)
            u_x += ff_x
            u_y += ff_y
        lim = self._lim
        return (lim if u_x > lim else (-lim if u_x < -lim else u_x),
                lim if u_y > lim else (-lim if u_y < -lim else u_y))

    _floats_call = __call__  # the __call__ that step_floats stands for (a subclass's own __call__ is called)


def _axis_gains(name: str, gains: Any) -> tuple[float, float, float, float, float]:
    if isinstance(gains, AxisServoGains):
        gains = gains.to_dict()  # finite already; the signs are checked below
    if not isinstance(gains, Mapping):
        names = ", ".join(SERVO_GAIN_NAMES)
        raise DesignError(f"{name} must be a mapping of servo gains ({names}); got {type(gains).__name__}")
    unknown = sorted(set(gains) - set(SERVO_GAIN_NAMES))
    if unknown:
        raise DesignError(
            f"{name} has unknown key(s) {', '.join(map(repr, unknown))}; expected some of {', '.join(SERVO_GAIN_NAMES)}"
        )
    vals = []
    for key in SERVO_GAIN_NAMES:
        raw = gains.get(key, 0.0)
        try:
            v = float(raw)
        except (TypeError, ValueError):
            raise DesignError(f"{name}[{key!r}] must be a number; got {raw!r}") from None
        if not (math.isfinite(v) and v >= 0.0):
            raise DesignError(
                f"{name}[{key!r}] must be finite and >= 0 (the loop applies the signs itself); got {raw!r}"
            )
        vals.append(v)
    return tuple(vals)  # type: ignore[return-value]


class ServoLoop(_Runtime):
    """Per-axis Trio MC206X style servo loop (section V, Fig. 9).

    ctrl = ServoLoop(gains_x, gains_y, servo_period_s=1e-3, u_limit_v=10.0, ...)
    u_v = ctrl(theta_meas_rad, theta_ref_rad, omega_ref_rad_s=None, out=None)

    Parameters
    ----------
    gains_x, gains_y : AxisServoGains or mapping
        Servo gains of each axis, typed or by name (missing ones are 0), all >= 0:
        ``P_GAIN`` V per rad, ``I_GAIN`` V per (rad s), ``D_GAIN`` V per
        rad/s of error change, ``OV_GAIN`` V per rad/s of measured speed,
        ``VFF_GAIN`` V per rad/s of reference speed (as returned by
        :func:`controllers.design.servo_gains`; or an
        :class:`~controllers.design.AxisServoGains`).
    servo_period_s : float, optional
        Servo period T, s (default 1e-3).
    u_limit_v : float, optional
        Command limit, V (default 10).
    speed_cutoff_hz, friction_ff_v, ff_smooth_rad_s
        As :class:`StateFeedback`.

    Notes
    -----
    Per axis and tick, with the following error ``e = theta_ref - theta``::

        u = P e + I S + D (e - e_prev) / T - OV omega_hat + VFF omega_ref + u_ff
        S = sum of e T over the ticks (rad s)

    clamped to +-u_limit_v. On the first tick after construction or
    :meth:`reset` the D term is 0 (no previous error, no derivative kick).

    Anti-windup by conditional integration (clamping): when adding the
    tick's ``e T`` would take the command beyond the limit in the direction
    of the error (``u > limit`` with ``e > 0``, or ``u < -limit`` with
    ``e < 0``), S grows only as far as makes the command equal the limit,
    and never moves back. While saturated the integral therefore stays
    bounded by ``(limit - (P e + ...)) / I`` instead of growing with time,
    and it integrates normally again as soon as the error reverses or the
    command is within the limit.

    Example
    -------
    >>> ctrl = ServoLoop({"P_GAIN": 9.21, "OV_GAIN": 0.21}, {"P_GAIN": 4.55, "OV_GAIN": 0.13}, 1e-3)
    >>> ctrl(np.zeros(2), np.array([0.1, -0.1])).round(3).tolist()
    [0.921, -0.455]
    """

    def __init__(
        self,
        gains_x: AxisServoGains | Mapping[str, float],
        gains_y: AxisServoGains | Mapping[str, float],
        servo_period_s: float = 1e-3,
        u_limit_v: float = 10.0,
        speed_cutoff_hz: float | None = None,
        friction_ff_v: Any = (0.0, 0.0),
        ff_smooth_rad_s: float = 1.0,
    ) -> None:
        gx = _axis_gains("gains_x", gains_x)
        gy = _axis_gains("gains_y", gains_y)
        super().__init__(servo_period_s, u_limit_v, speed_cutoff_hz, friction_ff_v, ff_smooth_rad_s)
        self._g = (gx, gy)
        self.reset()

    @classmethod
    def from_gains(cls, servo: ServoGains | Mapping[str, Mapping[str, float]], **kwargs: Any) -> ServoLoop:
        """Build from a :class:`~controllers.design.ServoGains` (e.g. ``design(...).servo``)
        or its mapping form ``{"x": {...}, "y": {...}}`` (e.g. ``design_all(...)["servo"]``);
        `kwargs` as the constructor's."""
        if isinstance(servo, ServoGains):
            return cls(servo.x, servo.y, **kwargs)
        try:
            gx, gy = servo["x"], servo["y"]
        except (KeyError, TypeError):
            raise DesignError("servo gains must have an 'x' and a 'y' entry") from None
        return cls(gx, gy, **kwargs)

    @property
    def gains(self) -> dict[str, dict[str, float]]:
        """The gains in use, ``{"x": {...}, "y": {...}}`` (a copy)."""
        return {ax: dict(zip(SERVO_GAIN_NAMES, g)) for ax, g in zip(("x", "y"), self._g)}

    @property
    def integral_rad_s(self) -> tuple[float, float]:
        """The integrated following error S of each axis, rad s."""
        return self._s_x, self._s_y

    def reset(self) -> None:
        """Restore the state after construction (speed estimator, integrals, previous errors)."""
        self._est.reset()
        self._s_x = self._s_y = 0.0
        self._e_x = self._e_y = 0.0
        self._first = True

    def _axis(self, g: tuple[float, ...], e: float, e_prev: float, s: float, w: float, wr: float, ff: float):
        P, I, D, OV, VFF = g
        T = self._T
        d = 0.0 if self._first else (e - e_prev) / T
        base = P * e + D * d - OV * w + VFF * wr + ff
        s_new = s + e * T
        u = base + I * s_new
        lim = self._lim
        if u > lim and e > 0.0:
            # Integrate only as far as the command reaching the limit, never back.
            s_new = max(s, (lim - base) / I) if I > 0.0 else s
            u = base + I * s_new
        elif u < -lim and e < 0.0:
            s_new = min(s, (-lim - base) / I) if I > 0.0 else s
            u = base + I * s_new
        return u, s_new

    def __call__(
        self,
        theta_meas_rad: np.ndarray,
        theta_ref_rad: np.ndarray,
        omega_ref_rad_s: np.ndarray | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        wr_x, wr_y = _omega_ref(omega_ref_rad_s)
        return _out(*self.step_floats(float(theta_meas_rad[0]), float(theta_meas_rad[1]), float(theta_ref_rad[0]),
                                      float(theta_ref_rad[1]), wr_x, wr_y), out)

    def step_floats(self, th_x: float, th_y: float, r_x: float, r_y: float, wr_x: float = 0.0,
                    wr_y: float = 0.0) -> tuple[float, float]:
        """One tick on plain floats (as :meth:`StateFeedback.step_floats`): the clamped commands, V."""
        e_x = r_x - th_x
        e_y = r_y - th_y
        w_x, w_y = self._est.update(th_x, th_y)
        _, _, ff_x, ff_y = self._ff_of(wr_x, wr_y)
        gx, gy = self._g
        u_x, self._s_x = self._axis(gx, e_x, self._e_x, self._s_x, w_x, wr_x, ff_x)
        u_y, self._s_y = self._axis(gy, e_y, self._e_y, self._s_y, w_y, wr_y, ff_y)
        self._e_x, self._e_y = e_x, e_y
        self._first = False
        lim = self._lim
        return (lim if u_x > lim else (-lim if u_x < -lim else u_x),
                lim if u_y > lim else (-lim if u_y < -lim else u_y))

    _floats_call = __call__  # as StateFeedback's
