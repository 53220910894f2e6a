"""Fit % (MATLAB's ``compare``) and per-axis tracking errors."""

from __future__ import annotations

import math

import numpy as np

from twin.errors import TwinError
from twin.metrics.checks import _pair, _scalar_or_array

# --- fit and tracking errors --------------------------------------------------------


def fit_percent(reference, actual):
    """NRMSE fit of MATLAB's ``compare``, in percent.

    fit = fit_percent(reference, actual)

    Parameters
    ----------
    reference : (N,) or (N, m) array_like
        Reference (or measured) signal, any unit.
    actual : (N,) or (N, m) array_like
        Signal compared with it, same unit and shape.

    Returns
    -------
    float or (m,) ndarray
        ``100 * (1 - ||ref - act|| / ||ref - mean(ref)||)`` per column: 100 for
        a perfect match, 0 for the reference's mean, negative when worse than
        the mean. Never above 100.

    Raises
    ------
    TwinError
        If the shapes differ, a value is not finite, or a reference column is
        constant (the fit is then undefined).

    References
    ----------
    MATLAB System Identification Toolbox, ``compare`` (NRMSE fit); the
    paper's Table I uses this fit.

    Examples
    --------
    >>> fit_percent([0.0, 1.0, 2.0], [0.0, 1.0, 2.0])
    100.0
    >>> fit_percent([0.0, 1.0, 2.0], [1.0, 1.0, 1.0])
    0.0
    """
    ref, act = _pair(reference, actual)
    r2 = ref.reshape(ref.shape[0], -1)
    a2 = act.reshape(r2.shape)
    centred = r2 - r2.mean(axis=0)
    denom = np.linalg.norm(centred, axis=0)
    # Constant up to rounding: mean subtraction leaves at most a few ulps.
    scale = np.max(np.abs(r2), axis=0)
    tiny = denom <= 1e-12 * math.sqrt(r2.shape[0]) * scale
    if np.any(tiny | (denom == 0.0)):
        col = int(np.flatnonzero(tiny | (denom == 0.0))[0])
        where = "" if ref.ndim == 1 else f" (column {col})"
        raise TwinError(f"fit % is undefined for a constant reference{where}: ||ref - mean(ref)|| = 0")
    fit = 100.0 * (1.0 - np.linalg.norm(r2 - a2, axis=0) / denom)
    return float(fit[0]) if ref.ndim == 1 else fit


def rms_error(reference, actual):
    """Root-mean-square of ``actual - reference`` per column.

    e = rms_error(reference, actual)

    Parameters
    ----------
    reference, actual : (N,) or (N, m) array_like
        Same shape and unit (m for positions).

    Returns
    -------
    float or (m,) ndarray
        RMS error, in the signals' unit.
    """
    ref, act = _pair(reference, actual)
    return _scalar_or_array(np.sqrt(np.mean((act - ref) ** 2, axis=0)))


def max_abs_error(reference, actual):
    """Largest ``|actual - reference|`` per column.

    e = max_abs_error(reference, actual)

    Parameters
    ----------
    reference, actual : (N,) or (N, m) array_like
        Same shape and unit (m for positions).

    Returns
    -------
    float or (m,) ndarray
        Maximum absolute error, in the signals' unit.
    """
    ref, act = _pair(reference, actual)
    return _scalar_or_array(np.max(np.abs(act - ref), axis=0))
