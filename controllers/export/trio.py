"""A TrioBASIC block setting an MC206X's servo loops, and its reading back.

text = write_trio(law, facts, name="servo-designed")
law = read_trio(text, source="axes.bas")          # an Mc206xLaw: gains in the manual's units, UNITS, SPEED, ...
ctrl = law.runtime(counts_per_rev=(4000, 4000), u_limit_v=10.0)   # controllers.mc206x.MC206X

The gains are the MC206X's own (:mod:`controllers.mc206x`: output units per
encoder edge, DAC_SCALE 16, so one output unit is 10 V / 2048); the user unit
is 1 mm, so ``UNITS`` is encoder edges per mm (manual 8-179), ``SPEED`` mm/s,
``ACCEL`` and ``DECEL`` mm/s^2. ``SERVO_PERIOD`` is a system parameter in
microseconds (1000 by default, manual 8-17). The syntax is TrioBASIC's: an
apostrophe starts a comment, ``BASE(n)`` selects the axis the next axis
parameters set, ``NAME = value`` or ``NAME AXIS(n) = value`` sets one;
keywords are not case-sensitive.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from controllers.export.common import ExportError, MachineFacts, number, parse_number
from controllers.mc206x import GAIN_NAMES, MC206X

__all__ = ["AXIS_KEYS", "Mc206xLaw", "read_trio", "write_trio"]

AXIS_KEYS = ("UNITS", "SPEED", "ACCEL", "DECEL", *GAIN_NAMES)
"""The axis parameters a block sets, in the order it writes them."""
_LINE = re.compile(r"(?P<key>[A-Z_]+)(\s+AXIS\s*\(\s*(?P<axis>[0-9]+)\s*\))?\s*=\s*(?P<value>\S+)$")
_BASE = re.compile(r"BASE\s*\(\s*(?P<axis>[0-9]+)\s*\)$")


@dataclass(frozen=True)
class Mc206xLaw:
    """The MC206X loops of a TrioBASIC block: per axis its gains (manual units) and motion parameters.

    Attributes
    ----------
    axes : tuple of dict
        Per axis (BASE 0 is X, BASE 1 is Y) every key of :data:`AXIS_KEYS` it sets.
    sample_time_s : float
        ``SERVO_PERIOD``, s.
    """

    axes: tuple
    sample_time_s: float
    kind = "mc206x"

    def gains(self, i: int) -> dict[str, float]:
        """The five gains of axis ``i`` (0 where the block sets none)."""
        a = self.axes[i] if i < len(self.axes) else {}
        return {k: float(a.get(k, 0.0)) for k in GAIN_NAMES}

    def counts_per_rev(self, i: int, lead_mm: float) -> float:
        """Encoder edges per motor revolution the block's ``UNITS`` (edges per mm) means at a lead of ``lead_mm``."""
        return float(self.axes[i]["UNITS"]) * lead_mm

    def runtime(self, *, counts_per_rev: Sequence[int], u_limit_v: float = 10.0) -> MC206X:
        """The controller's loop for encoders of ``counts_per_rev`` edges per revolution (x, y)."""
        lim = int(min(2**15 - 1, math.floor(u_limit_v / (10.0 / 2**15) + 1e-9)))
        return MC206X(self.gains(0), self.gains(1), counts_per_rev=tuple(int(c) for c in counts_per_rev),
                      servo_period_s=self.sample_time_s, outlimit=lim)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "sample_time_s": self.sample_time_s,
                **{ax: dict(a) for ax, a in zip(("x", "y"), self.axes)}}


def write_trio(axes: Sequence[Mapping[str, float]], facts: MachineFacts, *, name: str,
               notes: Sequence[str] = ()) -> str:
    """The TrioBASIC block setting each axis' MC206X gains (``axes``: per axis the five gains) on ``facts``' machine."""
    T_us = facts.servo_period_s * 1e6
    if abs(T_us - round(T_us)) > 1e-6:
        raise ExportError(f"SERVO_PERIOD is a whole number of microseconds; the machine's servo period is "
                          f"{facts.servo_period_s:g} s")
    lines = [f"' Written by twin export: {name} for {facts.source}, the MC206X servo loops (TrioBASIC).",
             "' Gains in the manual's units: output units per encoder edge (DAC_SCALE 16: 10 V / 2048 per unit);",
             "' user unit 1 mm: UNITS encoder edges per mm, SPEED mm/s, ACCEL and DECEL mm/s^2; SERVO_PERIOD in us.",
             *[f"' not held: {note}" for note in notes],
             f"SERVO_PERIOD = {round(T_us)}"]
    for i, (a, g) in enumerate(zip(facts.axes, axes)):
        values = {"UNITS": a.edges_per_mm, "SPEED": a.max_velocity_m_s * 1e3, "ACCEL": a.max_accel_m_s2 * 1e3,
                  "DECEL": a.max_accel_m_s2 * 1e3, **{k: g.get(k, 0.0) for k in GAIN_NAMES}}
        lines += [f"BASE({i})"] + [f"{k} = {number(values[k])}" for k in AXIS_KEYS]
    return "\n".join(lines) + "\n"


def read_trio(text: str, *, source: str = "<trio>") -> Mc206xLaw:
    """The loops a TrioBASIC block sets (module notes for the syntax); refusals are one :class:`ExportError`."""
    base, period = 0, None
    axes: dict[int, dict[str, float]] = {}
    for no, raw in enumerate(text.splitlines(), 1):
        line = raw.split("'", 1)[0].strip().upper()
        if not line or line.startswith("REM"):
            continue
        m = _BASE.fullmatch(line)
        if m:
            base = int(m.group("axis"))
            continue
        m = _LINE.fullmatch(line)
        if not m:
            raise ExportError(f"{source}:{no}: expected BASE(n), NAME = value or NAME AXIS(n) = value; got "
                              f"{raw.strip()!r}")
        key, value = m.group("key"), parse_number(m.group("value"), f"{source}:{no} {m.group('key')}")
        if key == "SERVO_PERIOD":
            period = value
            continue
        if key not in AXIS_KEYS:
            raise ExportError(f"{source}:{no}: {key} is not a parameter this reader takes; expected SERVO_PERIOD "
                              f"or one of {', '.join(AXIS_KEYS)}")
        axis = base if m.group("axis") is None else int(m.group("axis"))
        axes.setdefault(axis, {})[key] = value
    if period is None:
        raise ExportError(f"{source}: SERVO_PERIOD is missing; expected the servo period in microseconds")
    if not 50.0 <= period <= 1e5:
        raise ExportError(f"{source}: SERVO_PERIOD is in microseconds, from 50 to 100000; got {period:g}")
    if 0 not in axes or sorted(axes) not in ([0], [0, 1]):
        raise ExportError(f"{source}: expected axis 0 (X) and optionally axis 1 (Y); got axes {sorted(axes)}")
    for i, a in axes.items():
        if not a.get("UNITS", 0.0) > 0.0:
            raise ExportError(f"{source}: UNITS of axis {i} must be > 0 edges per mm; got {a.get('UNITS', 'none')}")
    return Mc206xLaw(axes=tuple(axes[i] for i in sorted(axes)), sample_time_s=period / 1e6)
