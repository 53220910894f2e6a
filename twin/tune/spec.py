"""What a tuning is asked: the family and its start, the keys and their search ranges, the task, the constraints.

keys = parse_keys("x.kp,x.kd,contour_gain", start_law, ranges={})
task = parse_task("ballbar:50,50")            # or "gcode:part.ngc", "log:run.csv"
constraints = constraints_with_defaults(["phase_margin_deg>=50"])

Every refusal is one :class:`TuneError` sentence ("what, expected, got").
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.contouring.laws import CCC_KEYS, CccLaw, PidFFLaw
from controllers.contouring.pidff import PID_FF_KEYS, AxisPidFF
from twin.errors import TwinError
from twin.io import parse_number, split_list

__all__ = ["CONSTRAINTS", "FAMILIES", "Constraint", "Task", "TuneError", "TunedKey", "constraints_with_defaults",
           "law_with", "parse_constraint", "parse_keys", "parse_range", "parse_task", "values_of"]

FAMILIES = ("pid-ff", "ccc")
"""The controller families ``twin tune`` tunes (a zpetc has no gains of its own)."""
CONSTRAINTS = {"gain_margin_db": (">=", 6.0), "phase_margin_deg": (">=", 45.0), "overshoot_percent": ("<=", 5.0),
               "saturation_fraction": ("<=", 0.0), "noise_gain_v_per_count": ("<=", None)}
"""Every constraint with its sense and default limit (None: checked only when given)."""
_SPAN = 4.0  # a positive gain is searched within a factor of 4 of its start
_FF_SPAN = 0.5  # a feed-forward within +-50 % of the model's inverse


class TuneError(TwinError):
    """A tuning request that cannot be run (a key, a range, a task or a constraint)."""


@dataclass(frozen=True)
class Constraint:
    """``name op limit``: ``gain_margin_db >= 6``."""

    name: str
    op: str
    limit: float

    def slack(self, value: float | None) -> float:
        """How far ``value`` is inside the limit (negative: violated), in the constraint's unit."""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return -math.inf
        return value - self.limit if self.op == ">=" else self.limit - value

    def met(self, value: float | None) -> bool:
        return self.slack(value) >= 0.0

    def text(self) -> str:
        return f"{self.name} {self.op} {self.limit:g}"


def parse_constraint(text: str) -> Constraint:
    """A constraint from ``NAME>=VALUE`` or ``NAME<=VALUE`` (:data:`CONSTRAINTS` for the names and senses)."""
    m = re.fullmatch(r"\s*([a-z_]+)\s*(>=|<=)\s*(\S+)\s*", text)
    if not m:
        raise TuneError(f"--constraint must be NAME>=VALUE or NAME<=VALUE; got {text!r}")
    name, op, value = m.group(1), m.group(2), m.group(3)
    if name not in CONSTRAINTS:
        raise TuneError(f"unknown constraint {name!r}; expected one of {', '.join(CONSTRAINTS)}")
    if op != CONSTRAINTS[name][0]:
        raise TuneError(f"{name} is a lower bound or an upper bound as it makes sense: {name}{CONSTRAINTS[name][0]}VALUE; "
                        f"got {text!r}")
    limit = parse_number(value, where=f"--constraint {name}: the value after {op}", error=TuneError)
    return Constraint(name, op, limit)


def constraints_with_defaults(given: Sequence[str] = ()) -> tuple[Constraint, ...]:
    """The given constraints, and the defaults of :data:`CONSTRAINTS` for those not given."""
    parsed = {c.name: c for c in (parse_constraint(t) for t in given)}
    out = []
    for name, (op, limit) in CONSTRAINTS.items():
        if name in parsed:
            out.append(parsed[name])
        elif limit is not None:
            out.append(Constraint(name, op, limit))
    return tuple(out)


@dataclass(frozen=True)
class Task:
    """The run a tuning scores.

    Attributes
    ----------
    kind : {"ballbar", "gcode", "log"}
    radius_m, feed_m_s : float or None
        A ballbar test's radius and feed.
    center_xy_m : (float, float)
        Its centre, m (default the table's home).
    file : str or None
        The part program or the log.
    """

    kind: str
    radius_m: float | None = None
    feed_m_s: float | None = None
    center_xy_m: tuple = (0.0, 0.0)
    file: str | None = None

    @property
    def objective_name(self) -> str:
        """What is minimised: ``circularity_G_um`` (ballbar) or ``max_contour_error_um``."""
        return "circularity_G_um" if self.kind == "ballbar" else "max_contour_error_um"

    def text(self) -> str:
        if self.kind == "ballbar":
            c = self.center_xy_m
            return (f"ballbar R {self.radius_m * 1e3:g} mm at {self.feed_m_s * 1e3:g} mm/s about "
                    f"({c[0] * 1e3:g}, {c[1] * 1e3:g}) mm")
        return f"{'part program' if self.kind == 'gcode' else 'logged reference'} {self.file}"


def parse_task(text: str) -> Task:
    """A task from ``ballbar:R,F[,X,Y]`` (mm, mm/s, centre mm), ``gcode:FILE`` or ``log:FILE``."""
    kind, sep, rest = text.partition(":")
    if not sep or not rest.strip():
        raise TuneError(f"--task must be ballbar:R,F[,X,Y], gcode:FILE or log:FILE; got {text!r}")
    if kind in ("gcode", "log"):
        return Task(kind, file=rest.strip())
    if kind != "ballbar":
        raise TuneError(f"unknown task {kind!r}; expected ballbar:R,F[,X,Y], gcode:FILE or log:FILE")
    vals = [parse_number(v, where=f"--task ballbar: item {k + 1} of {rest!r} (R,F[,X,Y] in mm, mm/s, mm)",
                         error=TuneError) for k, v in enumerate(split_list(rest, where="--task ballbar", error=TuneError))]
    if len(vals) not in (2, 4) or vals[0] <= 0 or vals[1] <= 0:
        raise TuneError(f"--task ballbar: expected a radius and a feed > 0 (mm, mm/s) and optionally the centre X,Y "
                        f"(mm); got {rest!r}")
    center = (vals[2] * 1e-3, vals[3] * 1e-3) if len(vals) == 4 else (0.0, 0.0)
    return Task("ballbar", radius_m=vals[0] * 1e-3, feed_m_s=vals[1] * 1e-3, center_xy_m=center)


@dataclass(frozen=True)
class TunedKey:
    """One gain the tuning moves: its name, where it sits in the law, its search range (log or linear)."""

    key: str
    axis: str | None
    gain: str
    lo: float
    hi: float
    log: bool

    def from_unit(self, u: float) -> float:
        """The gain at ``u`` in [0, 1] of its range."""
        if self.log:
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))

    def to_unit(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)


def parse_range(text: str) -> tuple[str, float, float]:
    """``KEY=LO:HI`` as (key, lo, hi)."""
    key, sep, span = text.partition("=")
    lo, sep2, hi = span.partition(":")
    try:
        a, b = parse_number(lo, where=""), parse_number(hi, where="")
    except TwinError:
        a = b = math.nan
    if not sep or not sep2 or not (math.isfinite(a) and math.isfinite(b)) or not a < b:
        raise TuneError(f"--range must be KEY=LO:HI with LO < HI; got {text!r}")
    return key.strip(), a, b


def _start(law, axis: str | None, gain: str) -> float:
    if axis is None:
        return float(getattr(law, gain))
    axes = law.axis if isinstance(law, CccLaw) else law
    return float(getattr(getattr(axes, axis), gain))


def _default_range(law, axis: str | None, gain: str, key: str) -> tuple[float, float, bool]:
    """A gain's search range when none is given: around its start (module notes of :mod:`twin.tune`)."""
    v = _start(law, axis, gain)
    axes = law.axis if isinstance(law, CccLaw) else law
    if gain in ("ff1", "ff2") and v > 0:
        return v * (1 - _FF_SPAN), v * (1 + _FF_SPAN), False
    if gain == "derivative_filter_s":
        return 0.0, max(4.0 * v, 10.0 * axes.sample_time_s), False
    if v > 0 and gain in ("kp", "ki", "kd", "contour_kp", "contour_ki", "contour_gain"):
        return v / _SPAN, v * _SPAN, True
    kp = max(axes.x.kp, axes.y.kp)
    scale = {"ki": kp * 20.0, "kd": kp * axes.sample_time_s * 20.0, "contour_kp": kp * _SPAN,
             "contour_ki": getattr(law, "contour_kp", kp) * 20.0, "contour_gain": _SPAN}.get(gain)
    if scale is None or scale <= 0:
        raise TuneError(f"{key} starts at {v:g} and has no scale to search around; give its range as --range "
                        f"{key}=LO:HI")
    return 0.0, scale, False


def parse_keys(text: str | Sequence[str], law, ranges: Mapping[str, tuple[float, float]] | None = None
               ) -> tuple[TunedKey, ...]:
    """The keys to tune (``x.kp,y.kd,contour_gain``) of ``law``, each with its search range."""
    names = (split_list(text, where="--tune", error=TuneError) if isinstance(text, str)
             else [k.strip() for k in text if k.strip()])
    if not names:
        raise TuneError("--tune needs at least one key (e.g. x.kp,x.kd,x.ff1)")
    allowed_top = CCC_KEYS if isinstance(law, CccLaw) else ()
    ranges = dict(ranges or {})
    out = []
    for key in names:
        axis, dot, gain = key.partition(".")
        if not dot:
            axis, gain = None, key
        if (axis is None and gain not in allowed_top) or (axis is not None and (axis not in ("x", "y")
                                                                              or gain not in PID_FF_KEYS)):
            expected = [f"x.{g}" for g in PID_FF_KEYS] + [f"y.{g}" for g in PID_FF_KEYS] + list(allowed_top)
            raise TuneError(f"unknown key {key!r} to tune for a {law.kind}; expected some of {', '.join(expected)}")
        if key in [k.key for k in out]:
            raise TuneError(f"--tune names {key!r} twice")
        if key in ranges:
            lo, hi = ranges.pop(key)
            log = False
        else:
            lo, hi, log = _default_range(law, axis, gain, key)
        if gain in ("ki", "kd", "derivative_filter_s", "deadband", "contour_ki", "contour_gain") and lo < 0:
            raise TuneError(f"--range {key}: {gain} must stay >= 0; got {lo:g}:{hi:g}")
        out.append(TunedKey(key, axis, gain, lo, hi, log))
    if ranges:
        raise TuneError(f"--range {next(iter(ranges))} is not a key being tuned; expected one of "
                        f"{', '.join(k.key for k in out)}")
    return tuple(out)


def values_of(law, keys: Sequence[TunedKey]) -> np.ndarray:
    """The tuned keys' values in ``law``."""
    return np.array([_start(law, k.axis, k.gain) for k in keys])


def law_with(law, keys: Sequence[TunedKey], values: Sequence[float]) -> Any:
    """``law`` with the tuned keys set to ``values`` (a PidFFLaw or a CccLaw)."""
    axes = law.axis if isinstance(law, CccLaw) else law
    per_axis: dict[str, dict[str, float]] = {"x": axes.x.to_dict(), "y": axes.y.to_dict()}
    top = {}
    for k, v in zip(keys, values):
        if k.axis is None:
            top[k.gain] = float(v)
        else:
            per_axis[k.axis][k.gain] = float(v)
    new_axes = PidFFLaw(AxisPidFF(**per_axis["x"]), AxisPidFF(**per_axis["y"]), axes.error_unit, axes.sample_time_s)
    if isinstance(law, CccLaw):
        vals = {"contour_kp": law.contour_kp, "contour_ki": law.contour_ki, "contour_gain": law.contour_gain, **top}
        return CccLaw(new_axes, **vals)
    return new_axes
