"""The physics step from the model: the modes a machine has, the step that resolves them, the stated step checked.

choice = choose_timestep(modes(p.x, p.y, p.load), servo_period_s=1e-3)   # the twin's step when the file states none
check_timestep(modes(p.x, p.y, p.load), 2e-4)                           # a stated step: refused if it under-resolves

The modes are continuous properties of the parts (none depends on the step):

- **axial** (oscillatory), per compliant screw: the two-mass mode ``ω = sqrt(K/m_red)``
  (:func:`twin.machine.drivetrain.axial_spring`), the carriage and payload against the rotor;
- **presliding** (oscillatory), per LuGre axis: the bristles against the moving mass, ``sqrt(σ0/m)``;
- **velocity-loop integral** (oscillatory), per PI velocity loop: ``sqrt(K_i/J)``;
- **drive pole** (real), per axis: ``1/T_M = (K_v + b)/J`` of the loaded axis;
- **current loop** (real), per axis that has one: ``2π f_c``;
- **Coulomb smoothing** (real), once if any joint has Coulomb friction (MuJoCo's friction loss): the
  friction constraint's time constant ``τ_f`` (``solreffriction`` in ``models/gantry.xml``), ``λ = 1/τ_f``.

**The rule** (models/README.md, "The physics step"): the step is the largest ``h = T/n`` (``T`` the
servo period, ``n ≥ 1`` whole, and each velocity loop's period a whole number of steps) with
``ω h ≤ 0.6`` for every oscillatory mode and ``|λ| h ≤ 1`` for the drive pole and the current loop
(``≤ 0.5`` for the Coulomb smoothing). Why these bounds, for MuJoCo's semi-implicit Euler
(``option.integrator = "Euler"``): the pre-warped axial spring's static compliance is off by ``(ωh)²/12``
and an explicit spring's frequency by ``(ωh)²/24``: 3 % and 1.5 % at 0.6, the accuracy target. The drive
pole (pre-warped to the zero-order hold) and the current loop (MuJoCo's ``filterexact``) are integrated
exactly at any step; ``|λ| h ≤ 1`` keeps the step within their time constant (the rule ``T_M ≥ h`` the
twin always had). MuJoCo replaces a constraint time constant below ``2h`` by ``2h`` (its ``refsafe``), so
``h ≤ τ_f/2`` keeps the Coulomb law's smoothing at its stated 0.2 ms.

A stated step is refused above ``ω h = 2`` (the stability limit of an undamped explicit spring under
semi-implicit Euler, and below the aliasing of the pre-warped one at π), ``1`` for the presliding mode
(its explicit damping lowers the limit), and ``|λ| h = 1`` for the real poles; between the chosen and the
refused bound the step is the user's. A stated step above ``τ_f/2`` stretches the Coulomb smoothing to
``2h`` (reported, not refused).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.errors import ParamsError
from twin.machine.axis_params import AxisParams
from twin.machine.drivetrain import (
    axial_stiffness_n_m,
    moving_masses_kg,
    rotating_inertia_kg_m2,
)
from twin.machine.friction import presliding_mode_rad_s
from twin.machine.sections import LoadParams

__all__ = ["Mode", "TimestepChoice", "modes", "choose_timestep", "check_timestep", "OSCILLATORY_CHOSEN",
           "OSCILLATORY_REFUSED", "REAL_CHOSEN", "FRICTION_TIME_CONSTANT_S", "MIN_TIMESTEP_S"]

OSCILLATORY_CHOSEN = 0.6
"""Largest ω·h the twin chooses for an oscillatory mode (compliance (ωh)²/12 ≤ 3 %, frequency (ωh)²/24 ≤ 1.5 %)."""
OSCILLATORY_REFUSED = 2.0
"""Largest ω·h a stated step may give an oscillatory mode (semi-implicit Euler's limit for an explicit spring)."""
PRESLIDING_REFUSED = 1.0
"""Largest ω·h a stated step may give the LuGre presliding mode (its damping is explicit too)."""
REAL_CHOSEN = 1.0
"""Largest |λ|·h for the drive pole and the current loop, chosen or stated (both integrated exactly)."""
FRICTION_TIME_CONSTANT_S = 2e-4
"""The Coulomb friction constraint's time constant, s: ``solreffriction`` in ``models/gantry.xml``."""
FRICTION_CHOSEN = 0.5
"""Largest h/τ_f the twin chooses: MuJoCo stretches a constraint time constant below 2h to 2h."""
MIN_TIMESTEP_S = 1e-6
"""The shortest step the twin takes, s (``[sim] timestep_s``'s lower bound)."""
_EPS = 1e-9


@dataclass(frozen=True)
class Mode:
    """One mode the machine models: its name, kind, rate (ω or |λ|, rad/s) and the bounds on rate·h."""

    key: str  # "x.axial", "y.drive_pole", "coulomb_smoothing", ...
    name: str  # "X axial mode"
    kind: str  # "oscillatory" or "real"
    rate_rad_s: float
    chosen: float  # largest rate·h the twin chooses
    refused: float | None  # rate·h above which a stated step is refused (None: never)

    @property
    def hz(self) -> float:
        return self.rate_rad_s / (2.0 * math.pi)

    @property
    def symbol(self) -> str:
        return "omega*h" if self.kind == "oscillatory" else "|lambda|*h"

    def describe(self) -> str:
        """``"X axial mode at 923.1 Hz"``, ``"X drive pole 1/T_M (time constant 0.0245 s)"``."""
        if self.kind == "oscillatory":
            hz = f"{self.hz:.4g}" if self.hz < 1e4 else f"{self.hz:.0f}" if self.hz < 1e9 else f"{self.hz:.3g}"
            return f"{self.name} at {hz} Hz"
        return f"{self.name} (time constant {1.0 / self.rate_rad_s:.3g} s)"

    def max_step_s(self, bound: float) -> float:
        return bound / self.rate_rad_s

    def to_dict(self, h: float) -> dict:
        return {"key": self.key, "name": self.name, "kind": self.kind, "hz": self.hz, "rate_rad_s": self.rate_rad_s,
                "rate_h": self.rate_rad_s * h, "chosen_at_most": self.chosen, "refused_above": self.refused}


def _axis_modes(name: str, ax: AxisParams, m_unl: float, payload: float) -> list[Mode]:
    r = ax.actual_m_per_rad
    J_rot = rotating_inertia_kg_m2(ax, name, m_unl, r)
    J_unl = J_rot + m_unl * r * r
    m = m_unl + payload
    J = J_rot + m * r * r
    up = name.upper()
    out = []
    if not ax.rigid_screw:
        m_red = 1.0 / (1.0 / m + r * r / J_rot)
        out.append(Mode(f"{name}.axial", f"{up} axial mode", "oscillatory", math.sqrt(axial_stiffness_n_m(ax) / m_red),
                        OSCILLATORY_CHOSEN, OSCILLATORY_REFUSED))
    if ax.friction_model == "lugre":
        m_b = J / r ** 2 if ax.rigid_screw else m
        out.append(Mode(f"{name}.presliding", f"{up} presliding mode (LuGre sigma_0 = "
                        f"{ax.presliding_stiffness_n_m:g} N/m against {m_b:.4g} kg)", "oscillatory",
                        presliding_mode_rad_s(ax.presliding_stiffness_n_m, m_b), OSCILLATORY_CHOSEN,
                        PRESLIDING_REFUSED))
    Kt = ax.torque_constant_n_m_per_a
    Ki = (ax.velocity_integral_gain_a_per_rad or 0.0) * Kt
    if Ki > 0.0:
        out.append(Mode(f"{name}.velocity_integral", f"{up} velocity loop's integral", "oscillatory",
                        math.sqrt(Ki / J), OSCILLATORY_CHOSEN, OSCILLATORY_REFUSED))
    b = ax.motor_damping_n_m_s_per_rad or 0.0
    if not ax.states_drive_constants:
        damping = J_unl / ax.T_M  # K_v + b of the continuous drive, as derived from K_M and T_M
    elif ax.drive_mode == "velocity":
        damping = ax.velocity_gain_a_s_per_rad * Kt + b
    elif ax.drive_mode == "voltage":
        Ke = ax.back_emf_v_s_per_rad if ax.back_emf_v_s_per_rad is not None else Kt
        damping = Kt * Ke / ax.winding_resistance_ohm + b
    else:
        damping = b
    if damping > 0.0:
        out.append(Mode(f"{name}.drive_pole", f"{up} drive pole 1/T_M", "real", damping / J, REAL_CHOSEN, REAL_CHOSEN))
    if ax.current_loop_bandwidth_hz > 0.0:
        out.append(Mode(f"{name}.current_loop", f"{up} current loop", "real", 2.0 * math.pi * ax.current_loop_bandwidth_hz,
                        REAL_CHOSEN, REAL_CHOSEN))
    return out


def _has_coulomb(ax: AxisParams) -> bool:
    """True when a joint of this axis carries MuJoCo friction loss (the nut's drag, the static law's guides)."""
    nut = ax.nut_drag_torque_n_m > 0.0 or (ax.nut_static_torque_n_m or 0.0) > 0.0
    guides = ax.friction_model == "static" and (
        ax.coulomb_n > 0.0 or ax.coulomb_negative_n > 0.0 or (ax.static_n or 0.0) > 0.0
        or (ax.friction_profile is not None and max(ax.friction_profile.coulomb_n + (ax.friction_profile.coulomb_neg_n
                                                                                     or ())) > 0.0))
    return nut or guides


def modes(x: AxisParams, y: AxisParams, load: LoadParams) -> tuple[Mode, ...]:
    """Every mode the machine models (module notes), fastest first within each kind as listed."""
    m_unl = moving_masses_kg(x, y)
    out = _axis_modes("x", x, m_unl[0], load.payload_kg) + _axis_modes("y", y, m_unl[1], load.payload_kg)
    if _has_coulomb(x) or _has_coulomb(y):
        out.append(Mode("coulomb_smoothing", "Coulomb friction's smoothing (MuJoCo's friction-loss constraint)", "real", 1.0 / FRICTION_TIME_CONSTANT_S,
                        FRICTION_CHOSEN, None))
    return tuple(out)


@dataclass(frozen=True)
class TimestepChoice:
    """The physics step, whether the file stated it, and what limits it.

    ``limited_by`` is the mode that sets the step (``None``: the servo period, n = 1).
    """

    timestep_s: float
    stated: bool
    servo_period_s: float
    limited_by: Mode | None
    modes: tuple[Mode, ...]

    @property
    def steps_per_tick(self) -> int:
        return int(round(self.servo_period_s / self.timestep_s))

    def fastest(self) -> Mode | None:
        """The mode nearest its bound at this step (the one a shorter servo period or stiffer part would hit)."""
        return max(self.modes, key=lambda md: md.rate_rad_s * self.timestep_s / md.chosen, default=None)

    def reason(self) -> str:
        h = self.timestep_s
        if self.stated:
            md = self.fastest()
            tail = f"; its fastest mode: the {md.describe()} ({md.symbol} = {md.rate_rad_s * h:.3g})" if md else ""
            fric = [m for m in self.modes if m.key == "coulomb_smoothing" and m.rate_rad_s * h > m.chosen * (1 + _EPS)]
            if fric:
                tail += f"; MuJoCo stretches the Coulomb friction's smoothing to 2 h = {2 * h * 1e3:.3g} ms"
            return f"stated in the file{tail}"
        if self.limited_by is None:
            return "the servo period (every mode is resolved at one step per tick)"
        md = self.limited_by
        return f"the {md.describe()} ({md.symbol} = {md.rate_rad_s * h:.3g}; the twin chooses {md.symbol} <= {md.chosen:g})"

    def to_dict(self) -> dict:
        md = self.limited_by if not self.stated else self.fastest()
        h = self.timestep_s
        return {"s": h, "stated": self.stated, "steps_per_tick": self.steps_per_tick,
                "limited_by": ("servo_period" if md is None else md.key),
                "mode_hz": None if md is None else md.hz, "rate_h": None if md is None else md.rate_rad_s * h,
                "reason": self.reason(), "modes": [m.to_dict(h) for m in self.modes]}

    def text(self) -> str:
        return (f"physics step {self.timestep_s:.4g} s ({self.steps_per_tick} per servo period), "
                f"{'stated' if self.stated else 'chosen'}: {self.reason()}")


def _divides(period_s: float, h: float) -> bool:
    n = period_s / h
    return round(n) >= 1 and abs(n - round(n)) <= _EPS * n


def choose_timestep(all_modes: tuple[Mode, ...], servo_period_s: float,
                    loop_periods_s: tuple[float, ...] = ()) -> TimestepChoice:
    """The largest ``h = T/n`` that resolves every mode (module notes) and divides each velocity loop's period.

    Raises :class:`ParamsError` when that step is shorter than :data:`MIN_TIMESTEP_S`.
    """
    T = servo_period_s
    limits = [(md.max_step_s(md.chosen), md) for md in all_modes]
    h_max, limit = min(limits, key=lambda t: t[0], default=(T, None))
    if h_max >= T * (1.0 - _EPS):
        h_max, limit = T, None
    n_most = int(T / MIN_TIMESTEP_S * (1.0 + _EPS))
    # A mode at the edge of floating point (a rate of 1e300 rad/s) asks for a step of 0 s: beyond every n.
    steps = T / h_max * (1.0 - _EPS) if h_max > 0.0 else math.inf
    n = max(1, math.ceil(steps)) if steps <= n_most else n_most + 1
    while n <= n_most and not all(_divides(tv, T / n) for tv in loop_periods_s):
        n += 1
    if n > n_most:
        why = (f"the {limit.describe()} needs a physics step of at most {h_max:.3g} s "
               f"({limit.symbol} <= {limit.chosen:g})") if limit is not None else \
            "no step of at least 1e-06 s divides the servo period and each velocity_loop_period_s"
        raise ParamsError(f"{why}, below the shortest the twin takes ({MIN_TIMESTEP_S:g} s); expected a softer or "
                          f"slower machine (check the stiffnesses, masses, inertias and drive constants)")
    return TimestepChoice(timestep_s=T / n, stated=False, servo_period_s=T, limited_by=limit, modes=tuple(all_modes))


def check_timestep(all_modes: tuple[Mode, ...], h: float, servo_period_s: float) -> TimestepChoice:
    """A stated step, refused in one sentence if it under-resolves a mode (the worst one is named)."""
    bad = [md for md in all_modes if md.refused is not None and md.rate_rad_s * h > md.refused * (1.0 + _EPS)]
    if bad:
        md = max(bad, key=lambda md: md.rate_rad_s * h / md.refused)
        raise ParamsError(
            f"[sim] timestep_s = {h:g} s under-resolves the {md.describe()} ({md.symbol} = "
            f"{md.rate_rad_s * h:.2g}, at most {md.refused:g} is accepted); expected timestep_s <= "
            f"{md.max_step_s(md.refused):.2g} s or leave it out to let the twin choose")
    return TimestepChoice(timestep_s=h, stated=True, servo_period_s=servo_period_s, limited_by=None,
                          modes=tuple(all_modes))
