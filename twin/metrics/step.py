"""Step-response metrics: rise and settling time, overshoot, final error."""

from __future__ import annotations

import math

import numpy as np

from twin.errors import TwinError
from twin.metrics.checks import _as_array

# --- step response ----------------------------------------------------------------------------


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> float | None:
    """Time z first reaches ``level`` from below, interpolated between samples."""
    above = np.flatnonzero(z >= level)
    if above.size == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    z0, z1 = z[k - 1], z[k]
    return float(t[k - 1] + (level - z0) / (z1 - z0) * (t[k] - t[k - 1]))


def step_metrics(t, y, target, start: float = 0.0, *, band: float = 0.02, step_time_s: float = 0.0) -> dict:
    """Rise time, settling time and overshoot of a step response.

    m = step_metrics(t, y, target, start=0.0, band=0.02, step_time_s=0.0)

    Parameters
    ----------
    t : (N,) array_like
        Sample times, s, increasing.
    y : (N,) array_like
        Response (m, rad, ...).
    target : float
        Final value the step commands, same unit as ``y``.
    start : float, optional
        Value before the step (default 0).
    band : float, optional
        Settling band as a fraction of the step (default 0.02, i.e. 2 %).
    step_time_s : float, optional
        When the step was applied, s (default 0); times are measured from it.

    Returns
    -------
    dict
        ``rise_time_s``: 10 % to 90 % of the step (crossings interpolated
        linearly between samples), or None if 90 % is never reached;
        ``settling_time_s``: from the step until the response enters the band
        about ``target`` for good (interpolated), or None if it is outside the
        band at the last sample; ``overshoot_percent``: peak beyond the target
        in % of the step (0 if none); ``peak_time_s``: time of the peak;
        ``final_error``: ``y[-1] - target``.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 100001)
    >>> m = step_metrics(t, 1.0 - np.exp(-t / 0.1), 1.0)
    >>> round(m["rise_time_s"], 5), round(m["settling_time_s"], 5)  # tau ln 9, tau ln 50
    (0.21972, 0.3912)
    """
    tt = _as_array("t", t)
    yy = _as_array("y", y)
    if tt.ndim != 1 or yy.shape != tt.shape:
        raise TwinError(f"t and y must be (N,) arrays of one shape; got {tt.shape} and {yy.shape}")
    if tt.shape[0] < 2 or np.any(np.diff(tt) <= 0.0):
        raise TwinError("t must hold at least 2 strictly increasing times")
    step = float(target) - float(start)
    if not math.isfinite(step) or step == 0.0:
        raise TwinError(f"target must differ from start; got start {start!r} and target {target!r}")
    if not 0.0 < band < 1.0:
        raise TwinError(f"band must be a fraction in (0, 1); got {band!r}")
    rel = tt - float(step_time_s)
    z = (yy - float(start)) / step  # normalised: 0 before, 1 at the target
    t10 = _first_crossing(rel, z, 0.1)
    t90 = _first_crossing(rel, z, 0.9)
    rise = None if t10 is None or t90 is None else t90 - t10

    dev = np.abs(z - 1.0)
    outside = np.flatnonzero(dev > band)
    if outside.size == 0:
        settling = float(max(rel[0], 0.0))
    elif outside[-1] == z.shape[0] - 1:
        settling = None
    else:
        k = int(outside[-1])
        d0, d1 = dev[k], dev[k + 1]
        settling = float(rel[k] + (d0 - band) / (d0 - d1) * (rel[k + 1] - rel[k]))
    kp = int(np.argmax(z))
    return {
        "rise_time_s": rise,
        "settling_time_s": settling,
        "overshoot_percent": float(max(0.0, 100.0 * (z[kp] - 1.0))),
        "peak_time_s": float(rel[kp]),
        "final_error": float(yy[-1] - float(target)),
    }
