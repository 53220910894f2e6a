"""A path in the edge units (mm, mm/s), placed on a machine's servo grid: what :func:`twin.run` follows.

spec = circle(radius_mm=10, feed_mm_s=30)
reference = spec.build(params)            # a twin.paths.Reference, checked against the travel
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from twin.errors import Kind, TwinError, accepts, choice, number
from twin.machine.params import GantryParams
from twin.paths.profile import trapezoid_time_s
from twin.paths.reference import DIRECTIONS, STEP_AXES, check_kind
from twin.paths.shapes import make_path

__all__ = ["DEFAULT_FEED_MM_S", "DEFAULT_ACCEL_MM_S2", "MAX_PATH_S", "PathSpec", "circle", "square", "step",
           "path_spec", "build_path"]

DEFAULT_FEED_MM_S = 30.0
"""Default feed, mm/s (1800 mm/min): a small CNC's contouring feed. The paper gives none."""
DEFAULT_ACCEL_MM_S2 = 500.0
"""Default tangential acceleration limit, mm/s^2."""
MAX_PATH_S = 3600.0
"""Longest motion a path may take, s (an hour: 3.6 million servo samples)."""


_SIZE = number(positive=True, unit="mm")
_FEED = number(positive=True, unit="mm/s")
_ACCEL = number(positive=True, unit="mm/s^2")
_SECONDS = number(nonnegative=True, unit="s")
_DWELL = _SECONDS | Kind("a pair of them (before, after)", lambda v: isinstance(v, (list, tuple)) and len(v) == 2
                         and all(_SECONDS.test(x) for x in v))
_DIRECTION = choice(*DIRECTIONS)


@dataclass(frozen=True)
class PathSpec:
    """A path in the edge units, placed on a machine by :meth:`build`.

    Attributes
    ----------
    kind : {"step", "circle", "square"}
    size_mm : float
        Step size (signed), circle radius or square side, mm.
    feed_mm_s, accel_mm_s2 : float
        Feed and tangential acceleration limit, mm/s and mm/s^2.
    options : tuple of (name, value)
        Further keywords of :func:`twin.paths.make_path` (``direction``, ``axis``, ...).
    """

    kind: str
    size_mm: float
    feed_mm_s: float = DEFAULT_FEED_MM_S
    accel_mm_s2: float = DEFAULT_ACCEL_MM_S2
    options: tuple = ()

    def build(self, params: GantryParams):
        """The sampled :class:`twin.paths.Reference` on ``params``' servo grid, checked against the travel."""
        return build_path(params, self.kind, self.size_mm, self.feed_mm_s, self.accel_mm_s2, **dict(self.options))

    @property
    def label(self) -> str:
        return f"{self.kind} of {self.size_mm:g} mm"


@accepts(_closed=True, radius_mm=_SIZE, feed_mm_s=_FEED, accel_mm_s2=_ACCEL, direction=_DIRECTION,
         start_angle_rad=number(unit="rad"), dwell_s=_DWELL)
def circle(radius_mm: float, feed_mm_s: float = DEFAULT_FEED_MM_S, *, accel_mm_s2: float = DEFAULT_ACCEL_MM_S2,
           **options: Any) -> PathSpec:
    """A full circle of ``radius_mm`` from the table's home, at ``feed_mm_s`` (mm/s)."""
    return PathSpec("circle", radius_mm, feed_mm_s, accel_mm_s2, tuple(sorted(options.items())))


@accepts(_closed=True, side_mm=_SIZE, feed_mm_s=_FEED, accel_mm_s2=_ACCEL, direction=_DIRECTION, dwell_s=_DWELL,
         corner_dwell_s=_SECONDS)
def square(side_mm: float, feed_mm_s: float = DEFAULT_FEED_MM_S, *, accel_mm_s2: float = DEFAULT_ACCEL_MM_S2,
           **options: Any) -> PathSpec:
    """A square of ``side_mm`` from the table's home, exact stop at each corner, at ``feed_mm_s`` (mm/s)."""
    return PathSpec("square", side_mm, feed_mm_s, accel_mm_s2, tuple(sorted(options.items())))


@accepts(_closed=True, size_mm=number(nonzero=True, unit="mm (signed)"), axis=choice(*STEP_AXES), settle_s=_SECONDS)
def step(size_mm: float, **options: Any) -> PathSpec:
    """A step of ``size_mm`` (signed) on ``axis`` ("x", "y" or "both"; keyword, default "x")."""
    return PathSpec("step", size_mm, options=tuple(sorted(options.items())))


@accepts(kind=Kind("a path kind (str)", lambda v: isinstance(v, str)), size_mm=number(unit="mm"), feed_mm_s=number(unit="mm/s"),
         accel_mm_s2=number(unit="mm/s^2"))  # the signs by kind: build_path
def path_spec(kind: str, size_mm: float, feed_mm_s: float = DEFAULT_FEED_MM_S,
              accel_mm_s2: float = DEFAULT_ACCEL_MM_S2) -> PathSpec:
    """A path by kind name (the CLI's ``--path``), checked."""
    return PathSpec(check_kind(kind), size_mm, feed_mm_s, accel_mm_s2)


def build_path(params: GantryParams, kind: str, size_mm: float, feed_mm_s: float = DEFAULT_FEED_MM_S,
               accel_mm_s2: float = DEFAULT_ACCEL_MM_S2, **kw):
    """A path from the edge units (mm), starting at home, checked against the travel (the one place that does)."""
    check_kind(kind)
    for label, v, unit in (("size", size_mm, "mm"), ("feed", feed_mm_s, "mm/s"), ("acceleration", accel_mm_s2, "mm/s^2")):
        if not (isinstance(v, (int, float)) and math.isfinite(v)) or (v <= 0 and not (label == "size" and kind == "step" and v < 0)):
            raise TwinError(f"{label} must be a positive finite number of {unit}; got {v!r}")
    travel = ((params.x.travel_min_m, params.x.travel_max_m), (params.y.travel_min_m, params.y.travel_max_m))
    if kind != "step":
        # Checked before the path is sampled: a tiny feed would otherwise fill the memory.
        feed, accel = feed_mm_s * 1e-3, accel_mm_s2 * 1e-3
        if kind == "circle":
            move_s = trapezoid_time_s(2 * math.pi * size_mm * 1e-3, feed, accel)
        else:  # four sides, each from rest to rest
            move_s = 4 * trapezoid_time_s(size_mm * 1e-3, feed, accel)
        if move_s > MAX_PATH_S:
            raise TwinError(f"a {kind} of {size_mm:g} mm at {feed_mm_s:g} mm/s and {accel_mm_s2:g} mm/s^2 takes "
                            f"{move_s:.4g} s; expected at most {MAX_PATH_S:g} s of motion (raise the feed or acceleration)")
    return make_path(kind, size_mm * 1e-3, feed_mm_s * 1e-3, accel_mm_s2 * 1e-3, (0.0, 0.0),
                     params.sim.servo_period_s, travel_m=travel, **kw)
