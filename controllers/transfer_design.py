"""Design time of the controller-file loops: continuous shorthands and their discretisation.

num, den = pid_tf(kp=2.0, ki=20.0, kd=0.01, derivative_filter_s=2e-4)
num, den = lead_lag_integral_tf(gain=2.0, zero_hz=10.0, pole_hz=90.0, integral_hz=3.0)
tf = discretise(num, den, sample_time_s=1e-4, method="tustin")     # a controllers.transfer.DiscreteTF

The shorthands are continuous transfer functions from the position error
(in the file's unit) to volts, as polynomials in ``s``, highest power
first::

    PID:                  C(s) = kp + ki/s + kd s / (Tf s + 1)
    lead-lag + integral:  C(s) = gain (1 + w_i/s) (1 + s/w_z) / (1 + s/w_p),  w = 2 pi f

:func:`discretise` samples one with python-control's ``sample_system``
(Tustin, the bilinear map ``s = 2/T (z - 1)/(z + 1)``, or the zero-order
hold). python-control is imported here when called, never by the runtime
loop (:mod:`controllers.transfer`), which runs the difference equations.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from controllers.errors import ControllerError
from controllers.transfer import DiscreteTF, _coefficients

__all__ = ["DISCRETISATIONS", "pid_tf", "lead_lag_integral_tf", "discretise", "continuous_poly"]

DISCRETISATIONS = ("tustin", "zoh")
"""The discretisations of a continuous transfer function (python-control's method names)."""


def _finite(name: str, value: float, *, positive: bool = False, non_negative: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a number; got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0.0) or (non_negative and v < 0.0):
        need = "finite and > 0" if positive else ("finite and >= 0" if non_negative else "finite")
        raise ControllerError(f"{name} must be {need}; got {value!r}")
    return v


def continuous_poly(name: str, values: Sequence[float]) -> np.ndarray:
    """A polynomial in ``s`` (highest power first) with its leading zeros dropped; refused if empty, not finite or zero."""
    a = _coefficients(name, values)
    nz = np.flatnonzero(a)
    if nz.size == 0:
        raise ControllerError(f"{name} must not be all zeros")
    return a[nz[0]:]


def pid_tf(kp: float, ki: float = 0.0, kd: float = 0.0, derivative_filter_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``kp + ki/s + kd s/(Tf s + 1)`` as (num, den) in ``s``.

    num, den = pid_tf(kp, ki=0.0, kd=0.0, derivative_filter_s=None)

    Parameters
    ----------
    kp : float
        Proportional gain, V per error unit.
    ki : float
        Integral gain, V per (error unit s); 0 for none.
    kd : float
        Derivative gain, V s per error unit; 0 for none.
    derivative_filter_s : float
        Time constant Tf of the derivative's first-order filter, s (> 0;
        needed with ``kd``: an unfiltered derivative is not proper).

    Examples
    --------
    >>> num, den = pid_tf(2.0, 10.0, 0.1, 0.01)
    >>> num.round(6).tolist(), den.round(6).tolist()
    ([0.12, 2.1, 10.0], [0.01, 1.0, 0.0])
    """
    kp = _finite("kp", kp)
    ki = _finite("ki", ki)
    kd = _finite("kd", kd)
    if kd != 0.0:
        if derivative_filter_s is None:
            raise ControllerError("derivative_filter_s is needed with kd (the derivative is filtered: kd s/(Tf s + 1)); "
                                  "expected a time constant > 0 in s")
        tf = _finite("derivative_filter_s", derivative_filter_s, positive=True)
    else:
        tf = 0.0 if derivative_filter_s is None else _finite("derivative_filter_s", derivative_filter_s, non_negative=True)
    if kp == 0.0 and ki == 0.0 and kd == 0.0:
        raise ControllerError("kp, ki and kd are all 0; expected at least one gain")
    # Over the common denominator s (Tf s + 1); without integral action the common factor s cancels.
    num = np.array([kp * tf + kd, kp + ki * tf, ki])
    den = np.array([tf, 1.0, 0.0])
    if ki == 0.0:
        num, den = num[:-1], den[:-1]
    return continuous_poly("num", num), continuous_poly("den", den)


def lead_lag_integral_tf(gain: float, zero_hz: float, pole_hz: float, integral_hz: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``gain (1 + w_i/s)(1 + s/w_z)/(1 + s/w_p)`` as (num, den) in ``s``.

    num, den = lead_lag_integral_tf(gain, zero_hz, pole_hz, integral_hz=0.0)

    Parameters
    ----------
    gain : float
        Gain between the integral corner and the lead-lag's zero, V per error unit (> 0).
    zero_hz, pole_hz : float
        The lead-lag's zero and pole, Hz (> 0): a lead below its pole, a lag above.
    integral_hz : float
        Corner of the integral action ``w_i = 2 pi integral_hz``, Hz (>= 0; 0 for none).

    Examples
    --------
    >>> num, den = lead_lag_integral_tf(1.0, 1 / (2 * np.pi), 10 / (2 * np.pi))
    >>> num.round(6).tolist(), den.round(6).tolist()
    ([1.0, 1.0], [0.1, 1.0])
    """
    k = _finite("gain", gain, positive=True)
    wz = 2.0 * math.pi * _finite("zero_hz", zero_hz, positive=True)
    wp = 2.0 * math.pi * _finite("pole_hz", pole_hz, positive=True)
    wi = 2.0 * math.pi * _finite("integral_hz", integral_hz, non_negative=True)
    num = k * np.array([1.0 / wz, 1.0])
    den = np.array([1.0 / wp, 1.0])
    if wi > 0.0:
        num = np.polymul(num, [1.0, wi])
        den = np.polymul(den, [1.0, 0.0])
    return num, den


def discretise(num: Sequence[float], den: Sequence[float], sample_time_s: float, method: str) -> DiscreteTF:
    """The continuous ``num(s)/den(s)`` sampled at ``sample_time_s`` by python-control's ``sample_system``.

    tf = discretise(num, den, sample_time_s, method)     # "tustin" or "zoh"

    Returns a :class:`controllers.transfer.DiscreteTF` in powers of ``z^-1``
    (python-control's ``b(z)/a(z)`` divided through by the highest power of
    ``z``). Refuses an improper ``num/den`` (more zeros than poles: a
    controller cannot run it causally).

    Examples
    --------
    >>> tf = discretise([1.0], [1.0, 0.0], 1e-3, "tustin")   # 1/s
    >>> (tf.num_z * 1e3).round(6).tolist(), tf.den_z.tolist()
    ([0.5, 0.5], [1.0, -1.0])
    """
    import control

    if method not in DISCRETISATIONS:
        raise ControllerError(f"discretise must be one of {', '.join(map(repr, DISCRETISATIONS))}; got {method!r}")
    T = _finite("sample_time_s", sample_time_s, positive=True)
    b = continuous_poly("num", num)
    a = continuous_poly("den", den)
    if b.size > a.size:
        raise ControllerError(f"num has degree {b.size - 1} above den's {a.size - 1}: the transfer function is "
                              f"improper (no causal controller runs it); expected deg num <= deg den")
    sysd = control.sample_system(control.tf(b, a), T, method=method)
    nz, dz = control.tfdata(sysd)
    nz = np.asarray(nz[0][0], float)
    dz = np.asarray(dz[0][0], float)
    # b(z)/a(z), both in descending powers of z: pad b to a's length (a lower degree is a delay).
    nz = np.concatenate([np.zeros(dz.size - nz.size), nz])
    return DiscreteTF(nz, dz)
