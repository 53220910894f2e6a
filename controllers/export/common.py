"""What every export shares: the machine's facts a target file states, the refusal, the number format.

facts = MachineFacts(x=AxisFacts(...), y=AxisFacts(...), servo_period_s=1e-3, command_limit_v=10.0)
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from controllers.errors import ControllerError

__all__ = ["AxisFacts", "ExportError", "MachineFacts", "number", "parse_number"]


class ExportError(ControllerError):
    """A law the target cannot hold, or a target file that does not parse."""


@dataclass(frozen=True)
class AxisFacts:
    """One axis as a controller's configuration states it.

    Attributes
    ----------
    m_per_rad : float
        Table travel per motor radian (lead / 2π), m.
    counts_per_rev : int
        Encoder edges per motor revolution.
    max_velocity_m_s : float
        The axis' top speed, m/s.
    max_accel_m_s2 : float
        The planner's acceleration limit, m/s^2.
    travel_m : (float, float)
        Travel limits, m.
    """

    m_per_rad: float
    counts_per_rev: int
    max_velocity_m_s: float
    max_accel_m_s2: float
    travel_m: tuple = (-math.inf, math.inf)

    @property
    def lead_mm(self) -> float:
        """Screw lead, mm per revolution."""
        return 2e3 * math.pi * self.m_per_rad

    @property
    def edges_per_mm(self) -> float:
        """Encoder edges per mm of travel (the MC206X's UNITS for a user unit of 1 mm)."""
        return self.counts_per_rev / self.lead_mm

    @property
    def mm_per_rad(self) -> float:
        return 1e3 * self.m_per_rad


@dataclass(frozen=True)
class MachineFacts:
    """The machine a controller configuration is exported for.

    Attributes
    ----------
    x, y : AxisFacts
        ``y`` is None on a table of one axis.
    servo_period_s : float
    command_limit_v : float
        The drives' command limit, V.
    source : str
        What machine this is (a file name), for the file's header.
    """

    x: AxisFacts
    y: AxisFacts | None
    servo_period_s: float
    command_limit_v: float
    source: str = "the twin"

    @property
    def axes(self) -> tuple[AxisFacts, ...]:
        return (self.x,) if self.y is None else (self.x, self.y)


def number(value: float) -> str:
    """``value`` in plain decimal notation, the shortest that reads back to the same float (no exponent)."""
    v = float(value)
    if not math.isfinite(v):
        raise ExportError(f"a value to export must be finite; got {value!r}")
    text = np.format_float_positional(v, unique=True, trim="-")
    return "0" if text in ("-0", "0") else text


NUMERAL = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
"""The grammar of a number in a configuration file: ASCII decimal digits, sign, point, exponent. The same text as
``twin.io.NUMERAL`` (a test holds them equal; this package may not import the twin): no ``1_000``, ``１２``,
``0x10`` or ``inf``, which Python's ``float()`` would take."""
_NUMERAL = re.compile(NUMERAL)


def parse_number(text: str, where: str) -> float:
    """A finite number from a configuration file's text; one :class:`ExportError` naming ``where`` otherwise."""
    s = text.strip(" \t\r\n") if isinstance(text, str) else None
    if s is None or not _NUMERAL.fullmatch(s):
        raise ExportError(f"{where}: expected a number (ASCII decimal digits such as 12, -0.5 or 1e-3); got {text!r}")
    v = float(s)
    if not math.isfinite(v):
        raise ExportError(f"{where}: expected a finite number; got {text!r}")
    return v
