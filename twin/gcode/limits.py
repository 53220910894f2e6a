"""What the planner may use: its settings and the machine's per-axis limits.

config = PlannerConfig(kind="scurve", accel_m_s2=0.5)
limits = machine_limits(params, config)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.errors import TwinError, arg
from twin.gcode.profile import KINDS
from twin.io import brief

DEFAULT_ACCEL_M_S2 = 0.5
"""Default per-axis acceleration limit, m/s^2 (500 mm/s^2, the twin's path default)."""
DEFAULT_JERK_M_S3 = 20.0
"""Default per-axis jerk limit of the S-curve, m/s^3 (a 25 ms ramp to 0.5 m/s^2)."""
DEFAULT_TOLERANCE_M = 1e-5
"""Path tolerance when a program states no G64 P, m (0.01 mm)."""
DEFAULT_LOOKAHEAD = 128
"""Look-ahead queue, in pieces: deeper than grbl's planner buffer (BLOCK_BUFFER_SIZE 16 on
the AVR, planner.h; 36 in grblHAL)."""
MAX_LOOKAHEAD = 100_000
"""Deepest look-ahead queue, in pieces (a queue longer than a program plans as one of the whole program)."""


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """What the planner may use.

    Parameters
    ----------
    kind : {"trapezoid", "scurve"}
        Speed profile along the path.
    accel_m_s2 : float
        Acceleration limit of each axis, m/s^2.
    jerk_m_s3 : float
        Jerk limit of each axis, m/s^3 (S-curve only; reported either way).
    tolerance_m : float
        Path tolerance when the program states no G64 P, m.
    lookahead : int
        Depth of the look-ahead queue, pieces (2 to :data:`MAX_LOOKAHEAD`).
    rapid_m_s : float or None
        Speed of G0, m/s (None: the machine's maximum for the direction).
    """

    kind: str = "trapezoid"
    accel_m_s2: float = DEFAULT_ACCEL_M_S2
    jerk_m_s3: float = DEFAULT_JERK_M_S3
    tolerance_m: float = DEFAULT_TOLERANCE_M
    lookahead: int = DEFAULT_LOOKAHEAD
    rapid_m_s: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise TwinError(f"unknown planner {self.kind!r}; expected one of {', '.join(KINDS)}")
        for name, unit, scale in (("accel_m_s2", "mm/s^2", 1e3), ("jerk_m_s3", "mm/s^3", 1e3),
                                  ("tolerance_m", "mm", 1e3)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise TwinError(f"planner {name.split('_')[0]} must be a positive finite number of {unit}; "
                                f"got {v * scale if isinstance(v, (int, float)) else v!r}")
        if isinstance(self.lookahead, bool) or not isinstance(self.lookahead, int) \
                or not 2 <= self.lookahead <= MAX_LOOKAHEAD:
            raise TwinError(f"planner {arg('lookahead')} must be a whole number of pieces from 2 to {MAX_LOOKAHEAD:,}; "
                            f"got {brief(self.lookahead)}")
        if self.rapid_m_s is not None and not (math.isfinite(self.rapid_m_s) and self.rapid_m_s > 0):
            raise TwinError(f"rapid speed must be a positive finite number of mm/s; got {self.rapid_m_s * 1e3!r}")


@dataclass(frozen=True)
class MachineLimits:
    """Per-axis limits the planner keeps, (x, y) each.

    speed_m_s : the drive's speed at the command limit, ``K_M * U * lead / 2 pi``.
    accel_m_s2 : the planner's acceleration limit, the smaller of the configured one and the drive's.
    jerk_m_s3 : the planner's jerk limit.
    drive_accel_m_s2 : what the drive's current limit allows (:func:`drive_limits`).
    """

    speed_m_s: tuple[float, float]
    accel_m_s2: tuple[float, float]
    jerk_m_s3: tuple[float, float]
    drive_accel_m_s2: tuple[float, float] = (math.inf, math.inf)


def drive_limits(params) -> tuple[tuple[float, float], tuple[float, float]]:
    """The drives' top speed and acceleration per axis: ((v_x, v_y) m/s, (a_x, a_y) m/s^2).

    speed, accel = drive_limits(params)

    The top speed is the speed demand at the command limit, ``K_M *
    command_limit_v * lead / (2 pi)`` (``K_M`` as the machine realises it,
    payload and lead error included: eq. 17's first-order drive). The
    acceleration is what the current limit leaves after the Coulomb friction
    of nut and guides, over the inertia the motor sees:
    ``(K_t I_peak - T_friction) / J * lead / (2 pi)`` (:mod:`twin.machine.drivetrain`).
    """
    d = params.derived()
    U = params.drive.command_limit_v
    speed, accel = [], []
    for ax in ("x", "y"):
        a = getattr(d, ax)
        speed.append(float(a.K_M * U * a.m_per_rad))
        accel.append(float(max(a.torque_limit_n_m - a.friction_torque_n_m, 0.0) / a.inertia_kg_m2 * a.m_per_rad))
    return (speed[0], speed[1]), (accel[0], accel[1])


def machine_limits(params, config: PlannerConfig) -> MachineLimits:
    """The planner's per-axis limits: the drives' (:func:`drive_limits`) and ``config``'s.

    limits = machine_limits(params, config)

    Speed: the drive's top speed. Acceleration: the configured limit, or the
    drive's current-limited acceleration where that is lower. Jerk: configured.
    """
    speed, drive_accel = drive_limits(params)
    accel = tuple(min(config.accel_m_s2, a) for a in drive_accel)
    if min(accel) <= 0.0:
        raise TwinError("the drive's current limit does not overcome its friction: no acceleration is left to plan with")
    return MachineLimits(speed, accel, (config.jerk_m_s3,) * 2, drive_accel)
