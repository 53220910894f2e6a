"""Input checks the metrics share: arrays, point sets, centres, radii (one message style)."""

from __future__ import annotations

import math

import numpy as np

from twin.errors import TwinError

# --- input checking ---------------------------------------------------------------


def _as_array(name: str, a) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[0] == 0:
        raise TwinError(f"{name} must be a non-empty (N,) or (N, m) array; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise TwinError(f"{name} contains NaN or inf")
    return arr


def _pair(reference, actual) -> tuple[np.ndarray, np.ndarray]:
    ref = _as_array("reference", reference)
    act = _as_array("actual", actual)
    if ref.shape != act.shape:
        raise TwinError(f"reference and actual must have the same shape; got {ref.shape} and {act.shape}")
    return ref, act


def _points(name: str, xy) -> np.ndarray:
    p = np.asarray(xy, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] == 0:
        raise TwinError(f"{name} must be a non-empty (N, 2) array of points in m; got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise TwinError(f"{name} contains NaN or inf")
    return p


def _xy(name: str, c) -> np.ndarray:
    a = np.asarray(c, dtype=float)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise TwinError(f"{name} must be a finite pair (x, y) in m; got {np.asarray(c).tolist()!r}")
    return a


def _radius(radius) -> float:
    r = float(radius)
    if not math.isfinite(r) or r <= 0.0:
        raise TwinError(f"radius must be positive; got {r!r} m")
    return r


def _scalar_or_array(v: np.ndarray):
    return float(v) if np.ndim(v) == 0 else v
