"""Metrics that cannot flatter a run that does not move: progress along the path and windowed contour error.

The contour error (distance to the path's geometry, :func:`twin.metrics.contour_error`)
rewards standing still: a carriage stuck at the start of a circle is *on* the
circle, so its contour error is 0. Two measures put the time back in:

- **progress**: how far along the path the carriage got, as arc length.
  :func:`arc_length_reached` follows the carriage's nearest point on the
  geometry from the start, one window of arc length at a time, so it can
  only advance by moving (a closed path's start and end are the same point;
  a stuck carriage stays at ``s = 0`` there, it is not "at the end").
  :func:`fraction_completed` is the reached arc length over the
  reference's.
- **windowed contour error**: the distance to the part of the path within a
  window of arc length around where the *reference* is at that instant
  (:func:`windowed_contour_error`); a carriage left behind is as far from
  it as it is from the reference's neighbourhood.

A run *follows* (:func:`follow_check`) when it completed at least
:data:`MIN_FRACTION` of the path and never left the window's reach
(windowed contour error below the window half-width). Circles, squares
and part programs (:data:`FOLLOW_KINDS`; a step has no path length). Exact
geometry (:mod:`twin.paths.geometry`, windows exact in arc length), not a
sampled polyline.
"""

from __future__ import annotations

import math

import numpy as np

from twin.errors import TwinError
from twin.paths import Reference

WINDOW_M = 0.005
"""Half-width of the arc-length window, m (5 mm: more than any following lag of a working run here)."""
MIN_FRACTION = 0.95
"""Fraction of the path a run must complete to count as following it."""

FOLLOW_KINDS = ("circle", "square", "program")
"""The paths progress is measured on: a circle (a ballbar test's too), a square, a part program."""


def _check_kind(path: Reference) -> None:
    if path.kind not in FOLLOW_KINDS:
        raise TwinError(f"progress is measured on circles, squares and part programs; got a {path.kind} path")


def nearest_in_window(path: Reference, xy, s_ref_m, window_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point of a path's programmed geometry within ``window_m`` of arc length of ``s_ref_m``.

    d_m, s_m = nearest_in_window(path, xy, s_ref_m, window_m)

    Parameters
    ----------
    path : Reference
        A circle, square or part program.
    xy : (N, 2) array_like
        Points, m.
    s_ref_m : (N,) array_like or float
        Centre of each point's arc-length window, m.
    window_m : float
        Half-width of the window, m (> 0).

    Returns
    -------
    d_m : (N,) ndarray
        Exact distance to the part of the path with ``|s - s_ref| <= window``, m.
    s_m : (N,) ndarray
        Arc length of that nearest point, m.

    Notes
    -----
    :meth:`twin.paths.geometry.Geometry.nearest` on the path's programmed geometry,
    whose window is exact in arc length (each segment's projection clipped
    to it), so a full circle, one arc, is searched only inside the window.
    """
    _check_kind(path)
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    s_ref = np.broadcast_to(np.asarray(s_ref_m, dtype=float), (p.shape[0],))
    near = path.programmed_geometry.nearest(p, s_ref_m=s_ref, window_m=window_m)
    return near.distance_m, near.s_m


def arc_length_reached(path: Reference, xy, window_m: float = WINDOW_M) -> np.ndarray:
    """Arc length the carriage has reached at each sample, following it from the path's start.

    s_m = arc_length_reached(path, xy_actual, window_m=0.005)

    The carriage's nearest point is searched only within ``window_m`` ahead
    of the arc length reached so far (behind it could never advance it), so
    a path that retraces itself (a ballbar test's second direction, a
    feed-out and the next feed-in) is followed along its arc length, not
    caught on the part already passed; samples are taken often enough that
    the reference moves less than a tenth of the window between two of them.

    Returns
    -------
    (N,) ndarray
        Reached arc length per sample, m (held between the samples examined).
    """
    p = np.asarray(xy, dtype=float)
    if p.shape != path.xy_m.shape:
        raise TwinError(f"xy must match the path's samples {path.xy_m.shape}; got {p.shape}")
    w = float(window_m)
    if not (math.isfinite(w) and w > 0.0):
        raise TwinError(f"window_m must be a positive number of m; got {window_m!r}")
    step = float(np.max(np.abs(np.diff(path.s_m)))) if path.n_samples > 1 else 0.0
    stride = max(1, int(0.1 * w / step)) if step > 0.0 else path.n_samples
    ks = np.unique(np.append(np.arange(0, path.n_samples, stride), path.n_samples - 1))
    _, guess = nearest_in_window(path, p[ks], path.s_m[ks], w)  # where the carriage is, near the reference
    reached = _reached(path, p[ks], w, guess)
    idx = np.searchsorted(ks, np.arange(path.n_samples), side="right") - 1
    return reached[idx]


_ROUNDS = 4
"""Rounds of the vectorised search in :func:`_reached` before it goes on one sample at a time."""


def _reached(path: Reference, pts: np.ndarray, w: float, guess: np.ndarray) -> np.ndarray:
    """Reached arc length after each point: ``s_j = max(s_{j-1}, nearest(p_j in [s_{j-1}, s_{j-1} + w]))``.

    The recurrence one point at a time costs a geometry search per point. It is solved here as a fixed
    point instead: every point's window is placed at a guess of ``s_{j-1}``, all points are searched at
    once, and the guesses are replaced by what that gives, until they no longer change. Each round's
    guesses are right up to the first point they change at (by induction from ``s_{-1} = 0``), so the
    answer is the recurrence's (to the last bits: a projection of many points at once may round apart
    from one of a single point, by 1e-18 m in the suite's runs).

    The guess is the carriage's own arc length (``guess``, its nearest point near the reference) less
    half a window: a guess short of the truth by less than a window is put right in one round, one
    beyond it only a point per round. A run that follows its path needs two rounds; one that does not
    goes on one point at a time from the first point still unsettled after :data:`_ROUNDS` rounds.
    """
    n = pts.shape[0]
    low = np.maximum(np.asarray(guess, dtype=float) - 0.5 * w, 0.0)
    prev = np.concatenate([[0.0], np.maximum.accumulate(low)[:-1]])
    start = 0  # prev[:start] is known to be right
    for _ in range(_ROUNDS):
        _, near = nearest_in_window(path, pts, prev + 0.5 * w, 0.5 * w)  # [s, s + w] each
        reached = np.maximum.accumulate(np.maximum(near, prev))
        new = np.concatenate([[0.0], reached[:-1]])
        changed = np.flatnonzero(new != prev)
        if changed.size == 0:
            return reached
        start, prev = int(changed[0]), new
    out = np.empty(n)
    out[:start] = np.maximum.accumulate(np.maximum(near[:start], prev[:start]))  # settled (prev[0] never moves)
    s = float(prev[start])
    for j in range(start, n):
        _, nj = nearest_in_window(path, pts[j : j + 1], s + 0.5 * w, 0.5 * w)
        s = max(s, float(nj[0]))
        out[j] = s
    return out


def fraction_completed(path: Reference, xy, window_m: float = WINDOW_M) -> float:
    """Arc length the carriage reached over the arc length the reference covers (0 to 1)."""
    total = float(path.s_m[-1])
    if total <= 0.0:
        raise TwinError("the reference does not move; there is no path to complete")
    return float(min(1.0, arc_length_reached(path, xy, window_m)[-1] / total))


def windowed_contour_error(path: Reference, xy, window_m: float = WINDOW_M) -> np.ndarray:
    """Distance to the part of the path within ``window_m`` of arc length of the reference's position, m."""
    p = np.asarray(xy, dtype=float)
    if p.shape != path.xy_m.shape:
        raise TwinError(f"xy must match the path's samples {path.xy_m.shape}; got {p.shape}")
    d, _ = nearest_in_window(path, p, path.s_m, window_m)
    return d


def follow_check(path: Reference, xy, window_m: float = WINDOW_M) -> dict:
    """Progress metrics of a run and whether it follows the path.

    Returns
    -------
    dict
        ``fraction_completed`` (0-1), ``max_windowed_contour_error_m``,
        ``rms_windowed_contour_error_m``, ``window_m``, ``follows`` (bool)
        and ``warning`` (a sentence, or None when it follows).
    """
    frac = fraction_completed(path, xy, window_m)
    ce = windowed_contour_error(path, xy, window_m)
    mx = float(ce.max())
    follows = frac >= MIN_FRACTION and mx < window_m
    warning = None
    if not follows:
        warning = (f"the carriage did not follow the {path.kind}: it completed {frac:.0%} of the path's length and "
                   f"was up to {mx * 1e3:.3g} mm from the part of the path within {window_m * 1e3:g} mm of the "
                   f"reference")
    return {"fraction_completed": frac, "max_windowed_contour_error_m": mx,
            "rms_windowed_contour_error_m": float(np.sqrt(np.mean(ce**2))), "window_m": float(window_m),
            "follows": bool(follows), "warning": warning}
