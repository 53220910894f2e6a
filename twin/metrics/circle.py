"""The circular test (ISO 230-4 style) and the quadrant-crossing spikes of a circle."""

from __future__ import annotations

import math

import numpy as np

from twin.errors import TwinError
from twin.metrics.checks import _points, _radius, _xy
from twin.paths import Reference

# --- circular test (ISO 230-4 style) -----------------------------------------------------


def fit_circle(xy) -> tuple[np.ndarray, float]:
    """Least-squares circle through points (algebraic Kasa fit).

    center, radius = fit_circle(xy)

    Parameters
    ----------
    xy : (N, 2) array_like
        Points, m (N >= 3, not collinear).

    Returns
    -------
    center : (2,) ndarray
        Fitted centre, m.
    radius : float
        Fitted radius, m.

    Notes
    -----
    Solves ``2 a x + 2 b y + c = x**2 + y**2`` in the least-squares sense, with
    ``R**2 = c + a**2 + b**2``. The points are centred first, which makes the
    fit translation invariant and well conditioned far from the origin. For
    points on a full circle with small deviations, the Kasa centre agrees with
    the geometric least-squares centre to first order.
    """
    p = _points("xy", xy)
    if p.shape[0] < 3:
        raise TwinError(f"a circle fit needs at least 3 points; got {p.shape[0]}")
    m = p.mean(axis=0)
    q = p - m
    A = np.column_stack([2.0 * q, np.ones(q.shape[0])])
    rhs = np.sum(q * q, axis=1)
    sol, _, rank, _ = np.linalg.lstsq(A, rhs, rcond=None)
    if rank < 3:
        raise TwinError("a circle fit needs points that are not all on one line")
    center = sol[:2] + m
    radius = math.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0))
    return center, radius


def circle_metrics(xy, center, radius) -> dict:
    """Circular-test metrics of actual positions against a nominal circle.

    m = circle_metrics(xy, center, radius)

    Parameters
    ----------
    xy : (N, 2) array_like
        Actual positions, m.
    center : (2,) array_like
        Nominal centre, m.
    radius : float
        Nominal radius, m.

    Returns
    -------
    dict
        ``radial_deviation_min_m``, ``radial_deviation_max_m``: extremes of
        (actual radius about the nominal centre - nominal radius), m;
        ``circular_deviation_m``: G, the radial spread (max - min radius)
        about the least-squares centre, m; ``fitted_center_xy_m`` [x, y] and
        ``fitted_radius_m``: the least-squares circle, m;
        ``center_offset_m``: distance from the nominal to the fitted centre, m.

    References
    ----------
    ISO 230-4:2005, Test code for machine tools — Circular tests for
    numerically controlled machine tools (radial deviation F, circular
    deviation G).
    """
    p = _points("xy", xy)
    c = _xy("center", center)
    r = _radius(radius)
    radial = np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) - r
    fc, fr = fit_circle(p)
    about_fit = np.hypot(p[:, 0] - fc[0], p[:, 1] - fc[1])
    return {
        "radial_deviation_min_m": float(radial.min()),
        "radial_deviation_max_m": float(radial.max()),
        "circular_deviation_m": float(about_fit.max() - about_fit.min()),
        "fitted_center_xy_m": [float(fc[0]), float(fc[1])],
        "fitted_radius_m": float(fr),
        "center_offset_m": float(np.hypot(*(fc - c))),
    }


# --- quadrant-crossing spikes -----------------------------------------------------------------

QUADRANT_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)


def reversal_spikes(path: Reference, xy, window_deg: float = 10.0) -> dict:
    """Heights of the radial-error spikes at a circle's quadrant crossings.

    s = reversal_spikes(path, xy, window_deg=10.0)

    At 0 deg and 180 deg about the centre the X axis reverses, at 90 deg and
    270 deg the Y axis does; friction makes the reversing axis stick and the
    radial deviation jumps just after the crossing.

    Parameters
    ----------
    path : Reference
        A circle path.
    xy : (N, 2) array_like
        Actual positions on the path's time grid, m.
    window_deg : float, optional
        Angular window after each crossing, in the direction of travel, deg
        (default 10).

    Returns
    -------
    dict
        ``spikes_m``: four values (crossings at 0, 90, 180, 270 deg), each the
        largest radial deviation in the window after the crossing minus the
        median radial deviation over the motion, m (None if no sample falls
        in the window); ``max_spike_m``: the largest of them, m;
        ``angles_deg``: the crossing angles; ``median_radial_deviation_m``.

    Notes
    -----
    Only samples between ``path.move_start_s`` and ``path.move_end_s`` count,
    and the angle is that of the actual position about the nominal centre.
    A crossing at the start angle is where the motion begins from rest: its
    window holds the break-away, not a reversal at speed.
    """
    if path.kind != "circle":
        raise TwinError(f"reversal spikes are defined for circle paths; got a {path.kind} path")
    p = _points("xy", xy)
    if p.shape != path.xy_m.shape:
        raise TwinError(f"xy must match the path's samples {path.xy_m.shape}; got {p.shape}")
    w = float(window_deg)
    if not 0.0 < w < 90.0:
        raise TwinError(f"window_deg must be in (0, 90) deg; got {w!r}")
    moving = (path.t_s >= path.move_start_s) & (path.t_s <= path.move_end_s)
    d = p[moving] - path.center_xy_m
    radial = np.hypot(d[:, 0], d[:, 1]) - path.radius_m
    theta = np.arctan2(d[:, 1], d[:, 0])
    median = float(np.median(radial))
    sense = 1.0 if path.direction == "ccw" else -1.0
    spikes: list[float | None] = []
    for q in QUADRANT_ANGLES_DEG:
        past = np.angle(np.exp(1j * sense * (theta - math.radians(q))))  # wrapped to (-pi, pi]
        inside = (past >= 0.0) & (past <= math.radians(w))
        spikes.append(float(radial[inside].max() - median) if np.any(inside) else None)
    present = [s for s in spikes if s is not None]
    return {
        "spikes_m": spikes,
        "max_spike_m": max(present) if present else None,
        "angles_deg": list(QUADRANT_ANGLES_DEG),
        "median_radial_deviation_m": median,
    }
