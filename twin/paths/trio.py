"""The MC206X move generator: the paper's circles and squares as the controller plans them.

The paper's paths were driven by TrioBASIC programs (section II) on the MC206X.
Its motion generator turns a move (``MOVE(dx, dy)``, a straight line
interpolated on two axes; ``MOVECIRC(end1, end2, centre1, centre2,
direction)``, an arc) into a demand position (DPOS) per servo period, with the
vector speed ramped up at ACCEL to SPEED and down at DECEL, "taken from the
corresponding parameters of the base axis" (Trio-built Omron TJ1 hardware
reference, *linear interpolation*, p. 21). Moves are buffered: the generator
loads the next move when the current one is finished (MC206 manual 8-130,
PMOVE; Omron GRT1-ML2 programming manual 2.4.1). With MERGE off (the default)
each move therefore runs from rest to rest, so a square stops at every
corner. With MERGE on, consecutive moves are merged: the vector speed is not
ramped down between them and, at a square's corner, the direction of the
demand turns within one servo period at full speed. The text of the MERGE
entry is not in the reference corpora; this is the behaviour the Trio
manuals describe for MERGE and is stated here as an assumption.

The generator itself is not printed in the manual. The one here is the usual
stopping-curve generator, per servo period T::

    v_k = min(v_{k-1} + ACCEL T,  SPEED,  v_stop(rem),  rem / T)
    s_k = s_{k-1} + v_k T

with ``rem`` the length left before the next stop and ``v_stop(rem) = D T
(sqrt(1/4 + 2 rem / (D T^2)) - 1/2)`` the speed from which decelerating by
``D T`` every period covers exactly ``rem`` (D = DECEL). So the speed never
exceeds SPEED, it rises by at most ACCEL T and falls by DECEL T per period
(the last period of a move may fall by less than 2 DECEL T to land exactly),
and a move ends on its end point. It matches the analytic trapezoid to
within about one servo period (tested).

Units: the TrioBASIC program works in user units (UNITS edges per unit, e.g.
mm); this module takes SI (m, m/s, m/s^2) and the interpretations convert.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from twin.errors import PathError
from twin.paths.profile import (
    _check_direction,
    _check_period,
    _check_positive,
    _check_xy,
    _dwell_pair,
    _periods,
)
from twin.paths.reference import DEFAULT_DWELL_S, Reference, _on_grid

__all__ = ["generate_speed", "trio_circle", "trio_square", "trio_path", "ideal_reference", "point_at"]

MAX_TICKS = 3_600_000
"""Longest move sequence the generator will plan, servo periods (an hour at 1 ms)."""


def _v_stop(rem: float, D: float, T: float) -> float:
    """Speed from which decelerating by D T per period covers exactly ``rem``, m/s."""
    if rem <= 0.0:
        return 0.0
    DT = D * T
    return DT * (math.sqrt(0.25 + 2.0 * rem / (DT * T)) - 0.5)


def generate_speed(lengths_m: Sequence[float], speed_m_s: float, accel_m_s2: float, decel_m_s2: float,
                   servo_period_s: float, merge: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The motion generator on a chain of moves: arc length and speed per servo period.

    s, v = generate_speed(lengths_m, speed_m_s, accel_m_s2, decel_m_s2, servo_period_s, merge=False)

    Parameters
    ----------
    lengths_m : sequence of float
        Length of each move along its path, m (> 0).
    speed_m_s, accel_m_s2, decel_m_s2 : float
        SPEED, ACCEL and DECEL of the base axis, in m/s and m/s^2.
    servo_period_s : float
        Servo period T, s.
    merge : bool, optional
        MERGE: False (default) stops at the end of every move; True merges
        the moves into one speed profile that stops only at the end.

    Returns
    -------
    s : (M + 1,) ndarray
        Arc length from the start of the chain at ticks 0..M, m; ``s[0] = 0``,
        ``s[M]`` the total length, and with MERGE off every move's end is a tick.
    v : (M + 1,) ndarray
        Speed over the period ending at each tick, ``(s[k] - s[k-1]) / T``,
        m/s (``v[0] = 0``).
    """
    T = _check_period(servo_period_s)
    V = _check_positive("SPEED", speed_m_s, 1e3, "mm/s")
    A = _check_positive("ACCEL", accel_m_s2, 1e3, "mm/s^2")
    D = _check_positive("DECEL", decel_m_s2, 1e3, "mm/s^2")
    lengths = [_check_positive("move length", L, 1e3, "mm") for L in lengths_m]
    if not lengths:
        raise PathError("the move generator needs at least one move")
    groups = [sum(lengths)] if merge else lengths
    # A bound on the ticks before the loop runs: each group at least covers its ramps at full rate.
    bound = sum(int(g / V / T) + int(V / A / T) + int(V / D / T) + 3 for g in groups)
    slowest = sum(2.0 * math.sqrt(g / min(A, D)) / T for g in groups)
    if min(bound, slowest + len(groups) * 3) > MAX_TICKS:
        raise PathError(f"the moves take more than {MAX_TICKS} servo periods; raise SPEED, ACCEL or DECEL")
    s_out = [0.0]
    v_out = [0.0]
    base = 0.0
    for L in groups:
        s = v = 0.0
        while s < L:
            rem = L - s
            v = min(v + A * T, V, _v_stop(rem, D, T), rem / T)
            s = s + v * T
            if s >= L * (1.0 - 1e-12):  # landed (rounding must not leave a creeping last step)
                s = L
            s_out.append(base + s)
            v_out.append(v)
        base += L
    s_arr = np.array(s_out)
    v_arr = np.array(v_out)
    return s_arr, v_arr


# --- geometry of the two shapes -----------------------------------------------------


def _square_vertices(start: np.ndarray, side: float, direction: str) -> tuple[np.ndarray, np.ndarray]:
    steps = [(1, 0), (0, 1), (-1, 0), (0, -1)] if direction == "ccw" else [(0, 1), (1, 0), (0, -1), (-1, 0)]
    units = np.array(steps, dtype=float)
    vertices = start + side * np.cumsum(np.vstack([[0.0, 0.0], units[:-1]]), axis=0)
    return vertices, units


def _shape_point(kind: str, size: float, geometry: dict, s_m) -> tuple[np.ndarray, np.ndarray]:
    s = np.atleast_1d(np.asarray(s_m, dtype=float))
    if kind == "circle":
        R = size
        sense = 1.0 if geometry["direction"] == "ccw" else -1.0
        th = float(geometry["start_angle_rad"]) + sense * np.clip(s, 0.0, 2.0 * math.pi * R) / R
        radial = np.column_stack([np.cos(th), np.sin(th)])
        return np.asarray(geometry["center_xy_m"]) + R * radial, sense * np.column_stack([-np.sin(th), np.cos(th)])
    if kind == "square":
        L = size
        v = np.asarray(geometry["vertices_m"])
        sc = np.clip(s, 0.0, 4.0 * L)
        seg = np.minimum((sc // L).astype(int), 3)
        units = (np.vstack([v[1:], v[:1]]) - v) / L
        return v[seg] + (sc - seg * L)[:, None] * units[seg], units[seg]
    raise PathError(f"point_at needs a circle or a square; got a {kind} path")


def _geometry(path: Reference) -> dict:
    if path.kind == "circle":
        return {"direction": path.direction, "center_xy_m": path.center_xy_m, "radius_m": path.radius_m,
                "start_angle_rad": path.start_angle_rad}
    if path.kind == "square":
        return {"direction": path.direction, "vertices_m": path.vertices_m}
    raise PathError(f"point_at needs a circle or a square; got a {path.kind} path")


def point_at(path: Reference, s_m) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit tangents of a circle or square at arc lengths ``s_m`` from its start.

    xy, tangent = point_at(path, s_m)

    Parameters
    ----------
    path : Reference
        A circle (centre, radius, start angle, direction) or a square
        (corners in traversal order).
    s_m : (N,) array_like
        Arc lengths, m, clipped to ``[0, perimeter]``.

    Returns
    -------
    xy, tangent : (N, 2) ndarray
        Points, m, and unit tangents in the direction of travel (on a square,
        of the side a corner starts).
    """
    return _shape_point(path.kind, float(path.size_m), _geometry(path), s_m)


def _reference(kind: str, T: float, s_move: np.ndarray, v_move: np.ndarray, n0: int, n1: int,
               geometry: dict, size: float, speed: float, accel: float, start: np.ndarray) -> Reference:
    """Dwell, the generated move, dwell -> a Reference on the servo grid."""
    s = np.concatenate([np.zeros(n0), s_move, np.full(n1, s_move[-1])])
    spd = np.concatenate([np.zeros(n0), v_move, np.zeros(n1)])
    xy, tangent = _shape_point(kind, size, geometry, s)
    k0, k1 = n0, n0 + s_move.shape[0] - 1
    xy[: k0 + 1] = start
    xy[k1:] = start  # both shapes close on their start point
    # Speed over [t_k, t_{k+1}) is spd[k+1]: the reference's convention (velocity at t_k, acceleration over the period).
    ahead = np.append(spd[1:], 0.0)
    vel = ahead[:, None] * tangent
    acc = np.append(np.diff(ahead), 0.0)[:, None] / T * tangent
    if kind == "circle":
        radial = (xy - geometry["center_xy_m"]) / size
        acc = acc - (ahead**2 / size)[:, None] * radial
    return _on_grid(T, k0, k1, kind=kind, xy_m=xy, v_m_s=vel, a_m_s2=acc, s_m=s, size_m=size, feed_m_s=speed,
                    accel_m_s2=accel, start_xy_m=start, **geometry)


def trio_circle(radius_m: float, speed_m_s: float, accel_m_s2: float, start_xy_m: Sequence[float],
                servo_period_s: float, *, decel_m_s2: float | None = None, start_angle_rad: float = 0.0,
                direction: str = "ccw", dwell_s: float | Sequence[float] = DEFAULT_DWELL_S) -> Reference:
    """One full MOVECIRC from the carriage's position, as the MC206X generates it.

    path = trio_circle(radius_m, speed_m_s, accel_m_s2, start_xy_m, servo_period_s, decel_m_s2=None,
                       start_angle_rad=0.0, direction="ccw", dwell_s=(0.05, 0.2))

    Parameters
    ----------
    radius_m : float
        Radius, m.
    speed_m_s, accel_m_s2 : float
        SPEED (m/s) and ACCEL (m/s^2) of the base axis.
    start_xy_m : (2,) array_like
        Carriage position, on the circle at ``start_angle_rad``, m.
    servo_period_s : float
        Servo period, s.
    decel_m_s2 : float, optional
        DECEL, m/s^2 (default: ACCEL).
    start_angle_rad : float, optional
        Angle of the start point about the centre, rad (default 0).
    direction : {"ccw", "cw"}, optional
        Sense (MOVECIRC's direction switch), default counter-clockwise.
    dwell_s : float or (float, float), optional
        Rest before and after, s.

    Returns
    -------
    Reference
        ``kind="circle"``; ``s_m`` the generator's arc length, ``v_m_s`` the
        speed over the next period along the tangent.
    """
    R = _check_positive("radius", radius_m, 1e3, "mm")
    T = _check_period(servo_period_s)
    start = _check_xy("start_xy_m", start_xy_m)
    _check_direction(direction)
    a0 = float(start_angle_rad)
    if not math.isfinite(a0):
        raise PathError(f"start_angle_rad must be finite; got {a0!r}")
    d0, d1 = _dwell_pair(dwell_s)
    s, v = generate_speed([2.0 * math.pi * R], speed_m_s, accel_m_s2,
                          accel_m_s2 if decel_m_s2 is None else decel_m_s2, T)
    center = start - R * np.array([math.cos(a0), math.sin(a0)])
    geometry = {"direction": direction, "center_xy_m": center, "radius_m": R, "start_angle_rad": a0}
    return _reference("circle", T, s, v, _periods(d0, T), _periods(d1, T), geometry, R, float(speed_m_s),
                      float(accel_m_s2), start)


def trio_square(side_m: float, speed_m_s: float, accel_m_s2: float, start_xy_m: Sequence[float],
                servo_period_s: float, *, decel_m_s2: float | None = None, merge: bool = False,
                direction: str = "ccw", dwell_s: float | Sequence[float] = DEFAULT_DWELL_S) -> Reference:
    """Four MOVEs round a square from the carriage's position, MERGE off (stop at corners) or on.

    path = trio_square(side_m, speed_m_s, accel_m_s2, start_xy_m, servo_period_s, decel_m_s2=None,
                       merge=False, direction="ccw", dwell_s=(0.05, 0.2))

    Parameters
    ----------
    side_m : float
        Side, m.
    speed_m_s, accel_m_s2 : float
        SPEED and ACCEL, m/s and m/s^2.
    start_xy_m : (2,) array_like
        First corner (the carriage's position), m.
    servo_period_s : float
        Servo period, s.
    decel_m_s2 : float, optional
        DECEL, m/s^2 (default: ACCEL).
    merge : bool, optional
        MERGE: False (default) stops at every corner, True runs through the
        corners at speed.
    direction : {"ccw", "cw"}, optional
        "ccw": +x, +y, -x, -y; "cw": +y, +x, -y, -x.
    dwell_s : float or (float, float), optional
        Rest before and after, s.

    Returns
    -------
    Reference
        ``kind="square"`` with its four corners.
    """
    L = _check_positive("side", side_m, 1e3, "mm")
    T = _check_period(servo_period_s)
    start = _check_xy("start_xy_m", start_xy_m)
    _check_direction(direction)
    d0, d1 = _dwell_pair(dwell_s)
    s, v = generate_speed([L] * 4, speed_m_s, accel_m_s2, accel_m_s2 if decel_m_s2 is None else decel_m_s2, T,
                          merge=merge)
    vertices, _ = _square_vertices(start, L, direction)
    geometry = {"direction": direction, "vertices_m": vertices}
    return _reference("square", T, s, v, _periods(d0, T), _periods(d1, T), geometry, L, float(speed_m_s),
                      float(accel_m_s2), start)


def trio_path(kind: str, size_m: float, speed_m_s: float, accel_m_s2: float, start_xy_m: Sequence[float],
              servo_period_s: float, *, merge: bool = False, **kw) -> Reference:
    """A circle (size = radius) or a square (size = side) by name; ``merge`` applies to squares."""
    if kind == "circle":
        return trio_circle(size_m, speed_m_s, accel_m_s2, start_xy_m, servo_period_s, **kw)
    if kind == "square":
        return trio_square(size_m, speed_m_s, accel_m_s2, start_xy_m, servo_period_s, merge=merge, **kw)
    raise PathError(f"the MC206X moves are built for 'circle' and 'square'; got {kind!r}")


def ideal_reference(path: Reference, feed_m_s: float | None = None, delay_s: float = 0.0) -> Reference:
    """The same shape run at constant speed from the move's start: no ramps, no corner stops.

    ideal = ideal_reference(path, feed_m_s=None, delay_s=0.0)

    Parameters
    ----------
    path : Reference
        A circle or square (its geometry, time grid and move start are used).
    feed_m_s : float, optional
        The constant speed, m/s (default: the path's feed).
    delay_s : float, optional
        Start the constant-speed motion this much after ``path.move_start_s``,
        s (may be negative; the time alignment of the interpretations).

    Returns
    -------
    Reference
        On ``path.t_s``: at rest at the start until ``move_start_s +
        delay_s``, then ``s = feed (t - t0)`` until the perimeter is covered,
        then at rest at the end. This is the reference a fit "against the
        programmed path at the programmed feed" compares with.
    """
    v = _check_positive("feed", path.feed_m_s if feed_m_s is None else feed_m_s, 1e3, "mm/s")
    d = float(delay_s)
    if not math.isfinite(d):
        raise PathError(f"delay_s must be finite; got {delay_s!r}")
    if path.kind not in ("circle", "square"):
        raise PathError(f"an ideal reference needs a circle or a square; got a {path.kind} path")
    total = 2.0 * math.pi * float(path.radius_m) if path.kind == "circle" else 4.0 * float(path.size_m)
    t0 = path.move_start_s + d
    s = np.clip(v * (path.t_s - t0), 0.0, total)
    xy, tangent = point_at(path, s)
    moving = (s > 0.0) & (s < total)
    xy[s <= 0.0] = path.start_xy_m
    xy[s >= total] = path.start_xy_m
    vel = np.where(moving[:, None], v * tangent, 0.0)
    geometry = _geometry(path)
    acc = np.zeros_like(vel)
    if path.kind == "circle":
        acc = np.where(moving[:, None], -(v**2 / path.radius_m) * (xy - path.center_xy_m) / path.radius_m, 0.0)
    t_end = min(path.t_s[-1], t0 + total / v)
    return Reference(kind=path.kind, t_s=path.t_s, xy_m=xy, v_m_s=vel, a_m_s2=acc, s_m=s, size_m=path.size_m,
                     feed_m_s=v, accel_m_s2=math.inf, start_xy_m=path.start_xy_m,
                     servo_period_s=path.servo_period_s, move_start_s=max(0.0, t0), move_end_s=max(0.0, t_end),
                     **geometry)
