"""The rest-to-rest trapezoidal move on the servo grid, and the checks the path builders share."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from twin.errors import PathError
from twin.paths.reference import DIRECTIONS

# --- validation helpers -------------------------------------------------------


def _mm(v_m: float) -> str:
    return f"{v_m * 1e3:g}"


def _xy_mm(xy_m: np.ndarray) -> str:
    return f"({_mm(xy_m[0])}, {_mm(xy_m[1])}) mm"


MAX_FEED_M_S = 1e3
MAX_ACCEL_M_S2 = 1e6
"""Largest feed (m/s) and acceleration (m/s^2) a path takes: far beyond any machine, and small enough that the
profile's arithmetic (v**2 / a) cannot overflow."""


def _check_positive(name: str, value: float, scale: float, unit: str, most: float = math.inf) -> float:
    """Refuse a non-positive or non-finite value (or one above ``most``), quoting it in its edge unit."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PathError(f"{name} must be a number; got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise PathError(f"{name} must be positive; got {v * scale:g} {unit}")
    if v > most:
        raise PathError(f"{name} must be at most {most * scale:g} {unit}; got {v * scale:g} {unit}")
    return v


def _check_feed_accel(feed_m_s: float, accel_m_s2: float) -> tuple[float, float]:
    """The feed (m/s) and acceleration (m/s^2) of a path, refused above :data:`MAX_FEED_M_S`, :data:`MAX_ACCEL_M_S2`."""
    return (_check_positive("feed", feed_m_s, 1e3, "mm/s", MAX_FEED_M_S),
            _check_positive("acceleration", accel_m_s2, 1e3, "mm/s^2", MAX_ACCEL_M_S2))


def _check_period(servo_period_s: float) -> float:
    return _check_positive("servo period", servo_period_s, 1.0, "s")


def _check_xy(name: str, xy: Sequence[float]) -> np.ndarray:
    a = np.asarray(xy, dtype=float)
    if a.shape != (2,):
        raise PathError(f"{name} must be a pair (x, y) in m; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PathError(f"{name} must be finite; got {a.tolist()}")
    return a


def _check_direction(direction: str) -> str:
    if direction not in DIRECTIONS:
        raise PathError(f"unknown direction {direction!r}; expected one of {', '.join(DIRECTIONS)}")
    return direction


def _dwell_pair(dwell_s: float | Sequence[float]) -> tuple[float, float]:
    """A dwell given as one time (both ends) or as (start, end), s."""
    if np.ndim(dwell_s) == 0:
        pair = (float(dwell_s), float(dwell_s))
    else:
        seq = tuple(float(d) for d in dwell_s)
        if len(seq) != 2:
            raise PathError(f"dwell_s must be one time or a (start, end) pair in s; got {len(seq)} values")
        pair = seq
    for d in pair:
        if not math.isfinite(d) or d < 0.0:
            raise PathError(f"dwell must be non-negative; got {d:g} s")
    return pair


def _periods(duration_s: float, T: float) -> int:
    """Servo periods needed to cover ``duration_s`` (rounded up, robust to float noise)."""
    return int(math.ceil(duration_s / T * (1.0 - 1e-12)))


# --- the trapezoidal move -----------------------------------------------------


@dataclass(frozen=True)
class _Move:
    """A rest-to-rest trapezoid of length ``length_m`` on the servo grid."""

    length_m: float
    n_acc: int  # periods of acceleration (= of deceleration)
    n_cruise: int
    speed_m_s: float  # peak speed, <= feed
    accel_m_s2: float  # tangential acceleration, <= limit

    @property
    def n_total(self) -> int:
        return 2 * self.n_acc + self.n_cruise


def trapezoid_time_s(length_m: float, feed_m_s: float, accel_m_s2: float) -> float:
    """Duration of the analytic (continuous-time) trapezoidal move, s.

    t = trapezoid_time_s(length_m, feed_m_s, accel_m_s2)

    Parameters
    ----------
    length_m : float
        Move length, m (>= 0).
    feed_m_s : float
        Speed limit, m/s.
    accel_m_s2 : float
        Acceleration limit, m/s^2.

    Returns
    -------
    float
        ``L/v + v/a`` when the feed is reached (``L >= v**2/a``), else the
        triangle's ``2*sqrt(L/a)``, s.

    Examples
    --------
    >>> trapezoid_time_s(0.01, 0.05, 0.5)  # L/v + v/a = 0.2 s + 0.1 s
    0.3
    """
    if length_m >= feed_m_s * feed_m_s / accel_m_s2:  # a product, not **: an absurd feed gives inf, not OverflowError
        return length_m / feed_m_s + feed_m_s / accel_m_s2
    return 2.0 * math.sqrt(length_m / accel_m_s2)


def _plan_move(length_m: float, feed_m_s: float, accel_m_s2: float, T: float) -> _Move:
    if length_m >= feed_m_s * feed_m_s / accel_m_s2:
        t_acc = feed_m_s / accel_m_s2
        t_cruise = length_m / feed_m_s - t_acc
    else:
        t_acc = math.sqrt(length_m / accel_m_s2)
        t_cruise = 0.0
    n_acc = max(1, _periods(t_acc, T))
    n_cruise = max(0, _periods(t_cruise, T))
    # L = v' (n_acc + n_cruise) T and a' = v' / (n_acc T); both are no larger
    # than the limits because the period counts were rounded up.
    speed = length_m / ((n_acc + n_cruise) * T)
    accel = speed / (n_acc * T)
    return _Move(length_m, n_acc, n_cruise, min(speed, feed_m_s), min(accel, accel_m_s2))


def _move_profile(move: _Move, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, ds/dt, d2s/dt2 at local samples k = 0..n_total-1 (the end sample is excluded)."""
    k = np.arange(move.n_total, dtype=float)
    tau = k * T
    t_a = move.n_acc * T
    t_end = move.n_total * T
    a, v = move.accel_m_s2, move.speed_m_s
    s = np.empty_like(tau)
    ds = np.empty_like(tau)
    dds = np.empty_like(tau)
    acc = k < move.n_acc
    cru = (k >= move.n_acc) & (k < move.n_acc + move.n_cruise)
    dec = k >= move.n_acc + move.n_cruise
    s[acc] = 0.5 * a * tau[acc] ** 2
    ds[acc] = a * tau[acc]
    dds[acc] = a
    s[cru] = 0.5 * a * t_a**2 + v * (tau[cru] - t_a)
    ds[cru] = v
    dds[cru] = 0.0
    rem = t_end - tau[dec]
    # The decelerating branch is written from the end so that s reaches the
    # length exactly; it meets the other branches because L = v (t_a + t_c).
    s[dec] = move.length_m - 0.5 * a * rem**2
    ds[dec] = a * rem
    dds[dec] = -a
    return s, ds, dds


def _profile(
    moves: Sequence[_Move], T: float, n_dwell_start: int, n_dwell_end: int, n_between: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Concatenate moves (with dwells) into per-sample segment index, local s, ds, dds.

    Returns ``seg, s, ds, dds, k_move_start, k_move_end`` where ``seg[k]`` is the
    index of the move sample k belongs to (the position along it is ``s``).
    """
    seg, s, ds, dds = [], [], [], []

    def rest(n: int, index: int, at: float) -> None:
        seg.append(np.full(n, index))
        s.append(np.full(n, at))
        ds.append(np.zeros(n))
        dds.append(np.zeros(n))

    rest(n_dwell_start, 0, 0.0)
    for i, m in enumerate(moves):
        if i > 0:
            rest(n_between, i, 0.0)
        ms, mds, mdds = _move_profile(m, T)
        seg.append(np.full(m.n_total, i))
        s.append(ms)
        ds.append(mds)
        dds.append(mdds)
    k_end = n_dwell_start + sum(m.n_total for m in moves) + n_between * (len(moves) - 1)
    # The final rest includes the last sample (t = duration).
    rest(n_dwell_end + 1, len(moves) - 1, moves[-1].length_m)
    return (
        np.concatenate(seg),
        np.concatenate(s),
        np.concatenate(ds),
        np.concatenate(dds),
        n_dwell_start,
        k_end,
    )
