"""The small sections of the parameter file: coupling, drive, geometry, load and simulation (SI, V).

Each is a frozen, keyword-only dataclass with ``validate()``, as
:class:`~twin.machine.axis_params.AxisParams` (the ``[x]`` and ``[y]``
sections); :class:`twin.machine.params.GantryParams` holds them all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.errors import ParamsError
from twin.machine import linear
from twin.machine.checks import in_range as _in_range
from twin.machine.checks import non_negative as _non_negative

__all__ = ["MachineParams", "CouplingParams", "DriveParams", "DEFAULT_TIMESTEP_S", "SimParams", "GeometryParams",
           "LoadParams"]


AXIS_SETS = (("x", "y"), ("x",))


@dataclass(frozen=True, kw_only=True)
class MachineParams:
    """The machine as a whole: which axes it has, and its home positions for G28 and G30.

    Parameters
    ----------
    axes : tuple of str
        ``("x", "y")``, or ``("x",)`` for a table of one axis (its Y axis is
        held at home, uncommanded and unscored).
    home_g28_mm, home_g30_mm : (float, float)
        Where ``G28`` and ``G30`` return to, mm in the table frame.
    """

    axes: tuple = ("x", "y")
    home_g28_mm: tuple = (0.0, 0.0)
    home_g30_mm: tuple = (0.0, 0.0)

    def validate(self) -> None:
        if tuple(self.axes) not in AXIS_SETS:
            raise ParamsError(f"[machine] axes must be [\"x\", \"y\"] or [\"x\"] (a table of one axis); "
                              f"got {list(self.axes)!r}")
        for key in ("home_g28_mm", "home_g30_mm"):
            v = getattr(self, key)
            if len(v) != 2 or not all(isinstance(c, float) and math.isfinite(c) and abs(c) <= 1e4 for c in v):
                raise ParamsError(f"[machine] {key} must be two finite numbers of mm (x, y); got {list(v)!r}")

    @property
    def single_axis(self) -> bool:
        return tuple(self.axes) == ("x",)


@dataclass(frozen=True, kw_only=True)
class CouplingParams:
    """Cross-axis coupling (eq. 16), rad/s^2 per V.

    Parameters
    ----------
    k_wx_uy : float
        Effect of u_y on d(omega_x)/dt, rad/s^2 per V (26.65; B[0,1]).
    k_wy_ux : float
        Effect of u_x on d(omega_y)/dt, rad/s^2 per V (24.46; B[2,0]).
    """

    k_wx_uy: float = linear.PAPER_K_WX_UY
    k_wy_ux: float = linear.PAPER_K_WY_UX

    def validate(self) -> None:
        for key in ("k_wx_uy", "k_wy_ux"):
            v = getattr(self, key)
            if not math.isfinite(v) or abs(v) > 1e6:
                raise ParamsError(f"[coupling] {key} must be a finite number of magnitude below 1e6 rad/s^2 per V; got {v!r}")


@dataclass(frozen=True, kw_only=True)
class DriveParams:
    """The drive amplifier.

    Parameters
    ----------
    command_limit_v : float
        Symmetric limit of the drive command, V (the actuator saturates there).
    """

    command_limit_v: float = 10.0

    def validate(self) -> None:
        _in_range("[drive] command_limit_v", self.command_limit_v, 1e-3, 1000.0, "V")


DEFAULT_TIMESTEP_S = 1e-4
"""The physics step a servo period of 1 ms and more gets when the file states none, s (10 kHz)."""


@dataclass(frozen=True, kw_only=True)
class SimParams:
    """Time steps and seeds of the simulation.

    Parameters
    ----------
    timestep_s : float or None
        Physics time step, s (MuJoCo ``opt.timestep``). ``None`` (not stated):
        the twin chooses it from the machine's modes when the machine is built
        (:mod:`twin.machine.timestep`); a section on its own holds the largest
        step of at most :data:`DEFAULT_TIMESTEP_S` that divides the servo
        period until then. :attr:`timestep_stated` says which.
    servo_period_s : float
        Servo (controller and encoder sampling) period, s, down to 1e-5 s; an
        integer multiple of ``timestep_s``.
    noslip_iterations : int
        MuJoCo noslip iterations: they make the Coulomb friction stick
        instead of creeping below breakaway (models/README.md).
    """

    timestep_s: float | None = None
    servo_period_s: float = 1e-3
    noslip_iterations: int = 4

    def __post_init__(self) -> None:
        T = self.servo_period_s
        # Not a field: a parameter file cannot state it, and a chosen step compares equal to the same step stated.
        object.__setattr__(self, "_timestep_stated", self.timestep_s is not None)
        if self.timestep_s is None and isinstance(T, (int, float)) and math.isfinite(T) and T > 0:
            # Until the machine chooses (GantryParams): the fewest steps of at most 0.1 ms per tick.
            ratio = T / DEFAULT_TIMESTEP_S
            n = max(1, math.ceil(ratio * (1.0 - 1e-9)))
            h = DEFAULT_TIMESTEP_S if abs(ratio - round(ratio)) <= 1e-9 * ratio and ratio >= 1 else T / n
            object.__setattr__(self, "timestep_s", h)

    @property
    def timestep_stated(self) -> bool:
        """True when ``timestep_s`` was given; False when the twin chooses it."""
        return self.__dict__.get("_timestep_stated", True)

    def with_chosen_timestep(self, h: float) -> "SimParams":
        """A copy whose step is ``h``, chosen by the twin (still not stated)."""
        out = SimParams(timestep_s=h, servo_period_s=self.servo_period_s, noslip_iterations=self.noslip_iterations)
        object.__setattr__(out, "_timestep_stated", False)
        return out

    def validate(self) -> None:
        _in_range("[sim] servo_period_s", self.servo_period_s, 1e-5, 0.1, "s")
        _in_range("[sim] timestep_s", self.timestep_s, 1e-6, 1e-2, "s")
        if self.timestep_s > self.servo_period_s:
            raise ParamsError(
                f"[sim] timestep_s must not exceed servo_period_s; got {self.timestep_s!r} s > {self.servo_period_s!r} s"
            )
        ratio = self.servo_period_s / self.timestep_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ParamsError(
                f"[sim] servo_period_s must be an integer multiple of timestep_s; "
                f"got {self.servo_period_s!r} s / {self.timestep_s!r} s = {ratio:.6g}"
            )
        if not 0 <= self.noslip_iterations <= 1000:
            raise ParamsError(f"[sim] noslip_iterations must be an integer from 0 to 1000; got {self.noslip_iterations!r}")

    @property
    def steps_per_tick(self) -> int:
        """Physics steps per servo period."""
        return int(round(self.servo_period_s / self.timestep_s))


@dataclass(frozen=True, kw_only=True)
class GeometryParams:
    """Geometric errors between the axes.

    Parameters
    ----------
    squareness_rad : float
        Out-of-squareness: the Y axis' direction is tilted from 90° to X by
        this angle; positive leans Y toward +X (a +Y move also moves the tool
        toward +X by ``y·sin(squareness_rad)``).
    """

    squareness_rad: float = 0.0

    def validate(self) -> None:
        _in_range("[geometry] squareness_rad", self.squareness_rad, -0.01, 0.01, "rad")


@dataclass(frozen=True, kw_only=True)
class LoadParams:
    """What the machine carries.

    Parameters
    ----------
    payload_kg : float
        Workpiece and fixture on the Y table, kg (X carries it too).
    """

    payload_kg: float = 0.0

    def validate(self) -> None:
        _non_negative("[load] payload_kg", self.payload_kg, "kg")
        _in_range("[load] payload_kg", self.payload_kg, 0.0, 1000.0, "kg")
