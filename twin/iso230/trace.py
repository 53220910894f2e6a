"""Ballbar traces: the radial deviation against angle, per direction, from a run or a CSV file.

trace = trace_from_positions(motion, xy_m)        # a run on the twin
trace = read_trace_csv("trace.csv", radius_m=0.05)  # a measured trace

A :class:`DirectionTrace` is one direction's 360° of data: the angle of the
tool about the ballbar's pivot and the radial deviation a ballbar of nominal
length R measures there, ``|p - c| - R``. The angle is the tool's own
(``atan2`` of its position about the pivot) when positions are known, so a
lag common to both axes moves a point along the circle without changing the
trace; a file that gives only time and radial deviation gets the angle from
the programmed feed, as a ballbar's software does.

The CSV format (``#`` comment lines, a header, one row per sample)::

    direction,angle_deg,radial_um       # or
    direction,time_s,radial_um          # the angle from time, feed and start angle, or
    direction,x_mm,y_mm                 # positions about --center-mm, or
    direction,time_s,x_mm,y_mm

``direction`` is ``ccw`` or ``cw``; both directions must be present, each
covering a full 360° turn in its own sense. Extra columns are ignored.

Never imports MuJoCo or Rerun.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from twin.errors import DataError, arg
from twin.io import (
    ANGLE_DEG,
    TIME_S,
    Quantity,
    check_sample_period,
    check_values,
    read_csv,
    write_text_atomic,
)

DIRECTIONS = ("ccw", "cw")
SIGN = {"ccw": 1.0, "cw": -1.0}
MIN_SAMPLES = 36
"""Fewest samples per direction a trace may have (one every 10 degrees)."""
MAX_GAP_DEG = 10.0
"""Largest angular gap allowed between consecutive samples of a trace, deg."""


class TraceError(DataError):
    """A ballbar trace (file or arrays) is unusable."""


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class DirectionTrace:
    """One direction's 360° of ballbar data.

    Attributes
    ----------
    direction : {"ccw", "cw"}
    angle_rad : (N,) ndarray
        Angle of the tool about the pivot, rad, in [0, 2 pi), in the order measured.
    radial_m : (N,) ndarray
        Radial deviation ``|p - c| - R``, m.
    t_s : (N,) ndarray or None
        Sample times, s.
    xy_m : (N, 2) ndarray or None
        Tool positions, m.
    """

    direction: str
    angle_rad: np.ndarray
    radial_m: np.ndarray
    t_s: np.ndarray | None = field(default=None, repr=False)
    xy_m: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise TraceError(f"unknown direction {self.direction!r}; expected one of {', '.join(DIRECTIONS)}")
        for name in ("angle_rad", "radial_m", "t_s", "xy_m"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _readonly(getattr(self, name)))
        n = self.angle_rad.shape[0]
        if self.angle_rad.shape != (n,) or self.radial_m.shape != (n,):
            raise TraceError(f"angle and radial deviation must be (N,) arrays of one length; "
                             f"got {self.angle_rad.shape} and {self.radial_m.shape}")
        if not (np.all(np.isfinite(self.angle_rad)) and np.all(np.isfinite(self.radial_m))):
            raise TraceError(f"the {self.direction} trace contains NaN or inf")

    @property
    def sign(self) -> float:
        """+1 for ccw, -1 for cw."""
        return SIGN[self.direction]

    @property
    def n_samples(self) -> int:
        return int(self.angle_rad.shape[0])


@dataclass(frozen=True, eq=False)
class BallbarTrace:
    """Both directions of one test, with the nominal circle and the feed.

    Attributes
    ----------
    ccw, cw : DirectionTrace
    radius_m : float
        Nominal radius R (the ballbar's length), m.
    center_xy_m : (2,) ndarray
        The pivot, in machine coordinates, m (the cyclic-error signature needs
        the absolute axis positions).
    feed_m_s : float or None
        Feed along the circle, m/s (None if unknown: then the servo mismatch
        is given as a radial amplitude only).
    source : str
        Where the trace came from ("twin", or the file name).
    """

    ccw: DirectionTrace
    cw: DirectionTrace
    radius_m: float
    center_xy_m: np.ndarray
    feed_m_s: float | None = None
    source: str = "twin"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy_m", _readonly(self.center_xy_m))
        if self.ccw.direction != "ccw" or self.cw.direction != "cw":
            raise TraceError("a ballbar trace needs its ccw trace first and its cw trace second")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise TraceError(f"the nominal radius must be positive; got {self.radius_m!r} m")

    def direction(self, name: str) -> DirectionTrace:
        return self.ccw if name == "ccw" else self.cw

    @property
    def directions(self) -> tuple[DirectionTrace, DirectionTrace]:
        return (self.ccw, self.cw)


def _check_coverage(name: str, direction: str, unwrapped: np.ndarray, where=None) -> None:
    """Refuse a trace that does not run one full turn in its own sense without large gaps (``where(k)`` names
    sample ``k``'s line)."""
    if unwrapped.shape[0] < MIN_SAMPLES:
        raise TraceError(f"{name}: the {direction} trace has {unwrapped.shape[0]} samples; "
                         f"expected at least {MIN_SAMPLES} over a full turn")
    step = np.diff(unwrapped) * SIGN[direction]
    if np.any(step < -1e-9):
        k = int(np.flatnonzero(step < -1e-9)[0])
        at = f" ({where(k + 1)})" if where is not None else ""
        raise TraceError(f"{name}: the {direction} trace turns backwards at sample {k + 2}{at}; "
                         f"expected the angle to advance {'counter-clockwise' if direction == 'ccw' else 'clockwise'}")
    span = math.degrees(abs(unwrapped[-1] - unwrapped[0]))
    gap = math.degrees(float(np.max(np.abs(np.diff(unwrapped))))) if unwrapped.shape[0] > 1 else 360.0
    if span < 360.0 - MAX_GAP_DEG or span > 360.0 + MAX_GAP_DEG:
        raise TraceError(f"{name}: the {direction} trace covers {span:.1f} deg; expected one full turn (360 deg)")
    if gap > MAX_GAP_DEG:
        raise TraceError(f"{name}: the {direction} trace has a gap of {gap:.1f} deg; expected samples at most "
                         f"{MAX_GAP_DEG:g} deg apart")


def trace_from_positions(motion, xy_m, *, t_s=None) -> BallbarTrace:
    """The ballbar trace of a run of :class:`~twin.paths.ballbar.BallbarMotion`.

    trace = trace_from_positions(motion, xy_m)

    Parameters
    ----------
    motion : BallbarMotion
        The test that was run.
    xy_m : (N, 2) array_like
        Tool positions on the motion's time grid, m.
    t_s : (N,) array_like, optional
        Their times, s (default: the motion's).

    Returns
    -------
    BallbarTrace
        For each direction, the samples of its test arc whose angle lies in
        the 360° data arc: from the data start angle through one full turn
        in the direction of travel, the overshoot arcs left out.
    """
    ref = motion.reference
    xy = np.asarray(xy_m, dtype=float)
    if xy.shape != ref.xy_m.shape:
        raise TraceError(f"positions must match the motion's samples {ref.xy_m.shape}; got {xy.shape}")
    t = ref.t_s if t_s is None else np.asarray(t_s, dtype=float)
    c, R = motion.center_xy_m, motion.radius_m
    out = {}
    for arc in motion.arcs:
        d = 1.0 if arc.direction == "ccw" else -1.0
        on = (t >= arc.window_s[0]) & (t < arc.window_s[1])
        p = xy[on] - c
        theta = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
        # Unwrap relative to the arc's programmed start so that progress counts from there.
        theta += 2.0 * math.pi * round((arc.arc_start_angle_rad - theta[0]) / (2.0 * math.pi))
        # The arc starts an overshoot before the data start angle: progress starts near -overshoot.
        progress = d * (theta - motion.data_start_angle_rad)
        keep = (progress >= 0.0) & (progress < 2.0 * math.pi)
        if np.count_nonzero(keep) < MIN_SAMPLES:
            raise TraceError(f"the {arc.direction} run never covered the 360 deg data arc; "
                             f"the machine did not follow the circle")
        pk = p[keep]
        out[arc.direction] = DirectionTrace(
            arc.direction,
            np.mod(np.arctan2(pk[:, 1], pk[:, 0]), 2.0 * math.pi),
            np.hypot(pk[:, 0], pk[:, 1]) - R,
            t_s=t[on][keep],
            xy_m=xy[on][keep],
        )
    return BallbarTrace(out["ccw"], out["cw"], R, c, motion.feed_m_s, "twin")


# --- the CSV file ------------------------------------------------------------------------------

def _columns(table) -> tuple[bool, list[str]]:
    """Which layout the trace has (positions, or radial deviation with angle or time) and its number columns."""
    name = table.name
    if not table.has("direction"):
        raise TraceError(f"{name}: no 'direction' column; expected a header such as direction,angle_deg,radial_um")
    has_xy = table.has("x_mm") and table.has("y_mm")
    if table.has("x_mm") != table.has("y_mm"):
        raise TraceError(f"{name}: positions need both 'x_mm' and 'y_mm' columns; got only one")
    if not has_xy and not table.has("radial_um"):
        raise TraceError(f"{name}: no 'radial_um' column and no 'x_mm','y_mm' columns; expected one of them")
    if not has_xy and not table.has("angle_deg") and not table.has("time_s"):
        raise TraceError(f"{name}: no 'angle_deg' or 'time_s' column; expected one with 'radial_um'")
    return has_xy, [h for h in ("angle_deg", "time_s", "radial_um", "x_mm", "y_mm") if table.has(h)]


def _radial(radius_m: float) -> Quantity:
    return Quantity("radial deviation", "um", radius_m * 1e6, "the bar's length")


def _quantities(radius_m: float, c: np.ndarray) -> dict[str, Quantity]:
    """What each column of a trace may hold: radial deviations within the bar's length, positions within two
    lengths of the pivot, angles and times as every table's (1e300 is a typo, not a measurement)."""
    reach = [Quantity("position", "mm", (2.0 * radius_m + abs(float(v))) * 1e3, "two bar lengths from the pivot")
             for v in c]
    return {"angle_deg": ANGLE_DEG, "time_s": TIME_S, "radial_um": _radial(radius_m), "x_mm": reach[0], "y_mm": reach[1]}


def _direction_trace(name: str, d: str, cols: dict[str, np.ndarray], has_xy: bool, radius_m: float, c: np.ndarray,
                     feed_m_s: float | None, start_angle_rad: float, where=None) -> tuple[DirectionTrace, float | None]:
    """One direction's trace from its columns, and the feed its time column measures (None without one).

    ``where(k)`` names the direction's sample ``k`` in a message (its line of the file)."""
    where = where or (lambda k: f"sample {k + 1} of the {d} trace of {name}")
    n = cols[next(iter(cols))].size
    if n == 0:
        raise TraceError(f"{name}: no {d} rows; expected both directions (ccw and cw)")
    if n < MIN_SAMPLES:
        raise TraceError(f"{name}: the {d} trace has {n} samples; expected at least {MIN_SAMPLES} over a full turn")
    t = cols.get("time_s")
    if t is not None:  # increasing, at a sampling rate the documented range allows (not necessarily uniform)
        check_sample_period(t, where, f"{name}: the {d} trace", error=TraceError, uniform=False)
    xy = None
    if has_xy:
        xy = np.column_stack([cols["x_mm"], cols["y_mm"]]) * 1e-3
        p = xy - c
        theta = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
        radial = np.hypot(p[:, 0], p[:, 1]) - radius_m
        # The positions' distance from the pivot is the bar's: its deviation cannot exceed the bar's length.
        check_values(radial * 1e6, _radial(radius_m), lambda k: f"{where(k)}, columns 'x_mm', 'y_mm' (the radial "
                     f"deviation they give)", error=TraceError)
    else:
        radial = cols["radial_um"] * 1e-6
        if "angle_deg" in cols:
            theta = np.unwrap(np.radians(cols["angle_deg"]))
        else:
            theta = start_angle_rad + SIGN[d] * (t - t[0]) * feed_m_s / radius_m
    _check_coverage(name, d, theta, where)
    feed = None
    if t is not None and (has_xy or "angle_deg" in cols):
        feed = abs(theta[-1] - theta[0]) * radius_m / (t[-1] - t[0])
    return DirectionTrace(d, np.mod(theta, 2.0 * math.pi), radial, t_s=t, xy_m=xy), feed


def read_trace_csv(path: str | Path, *, radius_m: float, center_xy_m: Sequence[float] = (0.0, 0.0),
                   feed_m_s: float | None = None, start_angle_rad: float = 0.0) -> BallbarTrace:
    """Read a measured ballbar trace (see the module notes for the format).

    trace = read_trace_csv(path, radius_m=0.05, center_xy_m=(0, 0), feed_m_s=None, start_angle_rad=0.0)

    Parameters
    ----------
    path : path-like
        The CSV file.
    radius_m : float
        Nominal radius R (the ballbar's length), m.
    center_xy_m : (2,) array_like, optional
        The pivot in machine coordinates, m: the centre for ``x_mm, y_mm``
        and the origin of the axis positions for the cyclic error.
    feed_m_s : float or None, optional
        Feed, m/s. Needed to turn ``time_s`` into an angle when the file has
        no angle or positions; otherwise, when the file has ``time_s``, the
        feed is measured from it.
    start_angle_rad : float, optional
        Angle of each direction's first sample when the angle comes from
        time, rad (default 0).

    Returns
    -------
    BallbarTrace

    Raises
    ------
    TraceError
        One sentence naming the file and the line, column or direction:
        unknown direction, missing or duplicate column, text or NaN in a
        number column, too few samples, time not increasing, a direction
        missing, or a trace not covering one full turn in its own sense.
    """

    if not (isinstance(radius_m, (int, float)) and math.isfinite(radius_m) and radius_m > 0.0):
        raise TraceError(f"the nominal radius must be a positive number of mm; got {radius_m!r} m")
    c = np.asarray(center_xy_m, dtype=float)
    table = read_csv(path, what="ballbar trace", expected="a CSV file with a header direction,angle_deg,radial_um "
                     "(or time_s, or x_mm,y_mm)", error=TraceError)
    has_xy, numeric = _columns(table)
    if not has_xy and not table.has("angle_deg") and feed_m_s is None:
        raise TraceError(f"{table.name}: the angle must come from 'time_s' and the feed; pass {arg('feed_mm_s')}")
    directions = [d.lower() for d in table.text("direction")]
    for k, d in enumerate(directions):
        if d not in DIRECTIONS:
            raise TraceError(f"{table.where(k)}: direction {table.text('direction')[k]!r}; expected ccw or cw")
    values = {h: table.values(h, q, error=TraceError) for h, q in _quantities(float(radius_m), c).items() if h in numeric}
    rows = np.array(directions)
    traces, feeds = {}, []
    for d in DIRECTIONS:
        idx = np.flatnonzero(rows == d)
        cols = {h: v[idx] for h, v in values.items()}
        traces[d], f = _direction_trace(table.name, d, cols, has_xy, float(radius_m), c, feed_m_s, start_angle_rad,
                                        where=lambda k, idx=idx: table.where(int(idx[k])))
        if f is not None:
            feeds.append(f)
    feed = feed_m_s if feed_m_s is not None else (float(np.mean(feeds)) if feeds else None)
    return BallbarTrace(traces["ccw"], traces["cw"], float(radius_m), c, feed, str(path))


def write_trace_csv(path: str | Path, trace: BallbarTrace) -> Path:
    """Write ``trace`` in the CSV format :func:`read_trace_csv` reads (angle and radial deviation, and
    time and positions when known), atomically."""

    has_t = all(dt.t_s is not None for dt in trace.directions)
    has_xy = all(dt.xy_m is not None for dt in trace.directions)
    head = ["direction", "angle_deg", "radial_um"] + (["time_s"] if has_t else []) + (["x_mm", "y_mm"] if has_xy else [])
    lines = [f"# ballbar trace: R = {trace.radius_m * 1e3:g} mm about ({trace.center_xy_m[0] * 1e3:g}, "
             f"{trace.center_xy_m[1] * 1e3:g}) mm" + (f", feed {trace.feed_m_s * 1e3:g} mm/s" if trace.feed_m_s else ""),
             ",".join(head)]
    for dt in trace.directions:
        # Angles unwrapped in the direction of travel, so a reader sees one turn.
        ang = np.degrees(np.unwrap(dt.angle_rad))
        for k in range(dt.n_samples):
            row = [dt.direction, f"{ang[k]:.6f}", f"{dt.radial_m[k] * 1e6:.5f}"]
            if has_t:
                row.append(f"{dt.t_s[k]:.6f}")
            if has_xy:
                row += [f"{dt.xy_m[k, 0] * 1e3:.7f}", f"{dt.xy_m[k, 1] * 1e3:.7f}"]
            lines.append(",".join(row))
    return write_text_atomic(path, "\n".join(lines) + "\n")


def binned(dt: DirectionTrace, n_bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trace averaged in ``n_bins`` equal angle bins over [0, 2 pi): (bin-centre angles, means, counts).

    Empty bins are left out. Averaging in angle keeps every angular feature
    wider than a bin and lowers the noise; it also gives both directions the
    same weight per degree whatever their sampling.
    """
    k = np.minimum((dt.angle_rad / (2.0 * math.pi) * n_bins).astype(int), n_bins - 1)
    counts = np.bincount(k, minlength=n_bins)
    sums = np.bincount(k, weights=dt.radial_m, minlength=n_bins)
    asum = np.bincount(k, weights=dt.angle_rad, minlength=n_bins)
    ok = counts > 0
    return asum[ok] / counts[ok], sums[ok] / counts[ok], counts[ok]


def trace_to_dict(trace: BallbarTrace) -> Mapping[str, object]:
    """Nominal circle and sample counts for JSON (no arrays)."""
    return {
        "radius_mm": trace.radius_m * 1e3,
        "center_mm": {"x": float(trace.center_xy_m[0] * 1e3), "y": float(trace.center_xy_m[1] * 1e3)},
        "feed_mm_s": None if trace.feed_m_s is None else trace.feed_m_s * 1e3,
        "samples": {dt.direction: dt.n_samples for dt in trace.directions},
        "source": trace.source,
    }
