"""The motor speeds a servo loop estimates from its encoder angles, one call per tick.

est = SpeedEstimator(servo_period_s, cutoff_hz=None)
omega_x, omega_y = est.update(theta_x_rad, theta_y_rad)

Used by every runtime loop of :mod:`controllers.runtime`; plain float arithmetic, nothing validated per tick.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controllers.errors import DesignError

__all__ = ["SpeedEstimator", "positive"]


def positive(name: str, value: Any, unit: str, allow_inf: bool = False) -> float:
    """``value`` as a float, refused in one sentence naming ``name`` and ``unit`` unless > 0 (and finite,
    unless ``allow_inf``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DesignError(f"{name} must be a number in {unit}; got {value!r}") from None
    if not (v > 0.0 and (allow_inf or math.isfinite(v))):
        bound = "> 0" if allow_inf else "finite and > 0"
        raise DesignError(f"{name} must be {bound} {unit}; got {value!r}")
    return v



class SpeedEstimator:
    """Motor speeds of both axes from their measured angles.

    est = SpeedEstimator(servo_period_s, cutoff_hz=None)

    Parameters
    ----------
    servo_period_s : float
        Servo period T, s.
    cutoff_hz : float or None, optional
        Cutoff of a first-order low-pass on the difference, Hz, below the
        Nyquist frequency ``1 / (2 T)``. Default None: no filter.

    Notes
    -----
    ``omega_raw[k] = (theta[k] - theta[k-1]) / T`` (backward difference); on
    the first tick after construction or :meth:`reset` there is no previous
    angle and the estimate is 0 (the machine starts at rest). The filter is
    the pole-matched discretisation of ``1 / (tau s + 1)``, ``tau = 1 / (2 pi
    f_c)``: ``omega[k] = omega[k-1] + a (omega_raw[k] - omega[k-1])`` with
    ``a = 1 - exp(-2 pi f_c T)``, starting from 0. With an encoder of
    resolution ``q`` rad the raw estimate moves in steps of ``q / T``.

    Example
    -------
    >>> est = SpeedEstimator(1e-3)
    >>> _ = est(np.array([0.0, 0.0]))
    >>> est(np.array([0.002, -0.001])).round(6).tolist()
    [2.0, -1.0]
    """

    __slots__ = ("_T", "_inv_T", "_alpha", "_cutoff_hz", "_first", "_th_x", "_th_y", "_w_x", "_w_y")

    def __init__(self, servo_period_s: float, cutoff_hz: float | None = None) -> None:
        self._T = positive("servo_period_s", servo_period_s, "s")
        self._inv_T = 1.0 / self._T
        if cutoff_hz is None:
            self._cutoff_hz = None
            self._alpha = 1.0
        else:
            fc = positive("speed_cutoff_hz", cutoff_hz, "Hz")
            nyquist = 0.5 / self._T
            if fc >= nyquist:
                raise DesignError(
                    f"speed_cutoff_hz must be below the Nyquist frequency {nyquist:g} Hz of the servo rate; got {fc:g}"
                )
            self._cutoff_hz = fc
            self._alpha = 1.0 - math.exp(-2.0 * math.pi * fc * self._T)
        self.reset()

    @property
    def servo_period_s(self) -> float:
        """Servo period T, s."""
        return self._T

    @property
    def cutoff_hz(self) -> float | None:
        """Low-pass cutoff, Hz, or None when unfiltered."""
        return self._cutoff_hz

    def reset(self) -> None:
        """Forget the previous angle and the filter state."""
        self._first = True
        self._th_x = self._th_y = 0.0
        self._w_x = self._w_y = 0.0

    def update(self, theta_x_rad: float, theta_y_rad: float) -> tuple[float, float]:
        """One tick on plain floats; returns ``(omega_x, omega_y)`` in rad/s."""
        if self._first:
            self._first = False
            raw_x = raw_y = 0.0
        else:
            raw_x = (theta_x_rad - self._th_x) * self._inv_T
            raw_y = (theta_y_rad - self._th_y) * self._inv_T
        self._th_x = theta_x_rad
        self._th_y = theta_y_rad
        a = self._alpha
        self._w_x += a * (raw_x - self._w_x)
        self._w_y += a * (raw_y - self._w_y)
        return self._w_x, self._w_y

    def __call__(self, theta_rad: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """One tick: measured angles (2,) rad -> speed estimates (2,) rad/s."""
        w_x, w_y = self.update(float(theta_rad[0]), float(theta_rad[1]))
        if out is None:
            return np.array((w_x, w_y))
        out[0] = w_x
        out[1] = w_y
        return out
