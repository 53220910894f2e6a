"""The drive train's physics: from the parts of :mod:`twin.machine.params` to the constants the MuJoCo model uses.

Per axis the twin is a two-mass drive: the rotor (motor rotor and screw,
inertia ``J_rot``) and the carriage (mass ``m``, for X the whole Y axis, plus
the payload) joined by the screw, an axial spring of stiffness ``K`` (shaft
E·A/L, nut and support bearing in series) and damping ``c``, with the
backlash as a dead band. The servo amplifier acts on the rotor:

    τ = k_u u − K_v ω + K_i ∫(s u − ω) dt,   |τ| ≤ K_t I_peak

with ``k_u`` the torque per volt and ``K_v`` the speed feedback of the drive:
a velocity loop (``k_u = K_v s``, ``K_v = K_p K_t``), a voltage amplifier
(``k_u = K_t g/R``, ``K_v = K_t K_e/R``: back-EMF) or a current amplifier
(``k_u = K_t g_i``, ``K_v = 0``), plus the motor's own damping ``b``.

Rigid, these are the paper's first-order drive, ``T_M = J/(K_v + b)`` and
``K_M = k_u/(K_v + b)`` with ``J = J_rot + m r²`` (eqs. 12, 14). A file that
states K_M and T_M gets the mode's two dynamic constants back-solved for its
own unloaded masses; a payload then adds to ``J`` only, so T_M grows by
``J_loaded/J``. The back-solving is pre-warped: MuJoCo's Euler step treats the
joint damping ``b`` implicitly and the actuator's ``K_v`` explicitly, so one
physics step of the rigid axis maps ω to ``((1 − h K_v/J) ω + h k_u u/J)/(1 +
h b/J)``; the constants make that exactly the zero-order-hold step
``exp(−h/T_M)`` of the continuous model. The coupling of eq. 16 is a cross-feed
of each command into the other drive (:func:`derive`, Notes).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass
from typing import Any

from twin.errors import ParamsError
from twin.machine.axis_params import AxisParams, default_y
from twin.machine.sections import CouplingParams, LoadParams, SimParams

STEEL_MODULUS_PA = 206e9  # Young's modulus of the screw steel (EN 1993-1-1: 210 GPa; bearing steel 206 GPa)


@dataclass(frozen=True)
class AxisDerived:
    """Physical quantities derived for one axis (SI; torques at the motor)."""

    moving_mass_kg: float  # mass the screw drives, payload included
    rotating_inertia_kg_m2: float  # rotor + screw
    inertia_kg_m2: float  # lumped inertia the motor sees: rotating + moving mass × r²
    m_per_rad: float  # actual travel per rotor radian (lead error included)
    torque_per_volt_n_m_v: float  # k_u: drive torque per volt of its own command, at rest
    velocity_feedback_n_m_s_rad: float  # K_v: the drive's torque per rad/s of speed (loop or back-EMF)
    motor_damping_n_m_s_rad: float  # b: viscous torque of the motor itself
    integral_n_m_rad: float  # K_i: integral part of a PI velocity loop, N m per rad
    speed_scale_rad_s_per_v: float  # s: speed demand per volt (k_u / K_v; 0 without speed feedback)
    torque_limit_n_m: float  # K_t × peak current
    coupling_torque_per_volt_n_m_v: float  # torque on this rotor per volt of the OTHER axis' command
    axial_stiffness_n_m: float  # shaft, nut and bearing in series
    model_stiffness_n_m: float  # the spring written into MuJoCo (pre-warped, see axial_spring)
    axial_damping_n_s_m: float
    model_damping_n_s_m: float  # the damper written into MuJoCo (pre-warped with the spring)
    axial_mode_hz: float  # first axial mode of the two-mass drive
    coulomb_n_m: float  # guide Coulomb friction (positive travel) at the motor
    nut_coulomb_n_m: float  # nut drag torque
    viscous_n_m_s_rad: float  # guide and nut viscous friction at the motor
    breakaway_v: float  # command that starts the axis from rest (nut + guide breakaway)
    coulomb_v: float  # mean Coulomb friction (both directions) as a command
    K_M: float  # the first-order model this machine realises (friction off), rad/s per V
    T_M: float  # s
    coupling_rad_s2_v: float  # the coupling gain this machine realises (u_other → dω/dt)

    @property
    def damping_n_m_s_rad(self) -> float:
        """All speed-proportional torque of drive and motor (``K_v + b``), N m s/rad."""
        return self.velocity_feedback_n_m_s_rad + self.motor_damping_n_m_s_rad

    @property
    def friction_torque_n_m(self) -> float:
        """Coulomb torque at the motor, nut and guides (positive travel), N m."""
        return self.coulomb_n_m + self.nut_coulomb_n_m


@dataclass(frozen=True)
class Derived:
    x: AxisDerived
    y: AxisDerived


@dataclass(frozen=True)
class DriveConstants:
    """The servo amplifier and motor of one axis, as stated or as derived from K_M and T_M."""

    drive_mode: str
    derived_from_K_M_T_M: bool
    torque_constant_n_m_per_a: float
    peak_current_a: float
    motor_damping_n_m_s_per_rad: float
    speed_scale_rad_s_per_v: float | None = None
    velocity_gain_a_s_per_rad: float | None = None
    velocity_integral_gain_a_per_rad: float | None = None
    amplifier_gain_v_per_v: float | None = None
    winding_resistance_ohm: float | None = None
    back_emf_v_s_per_rad: float | None = None
    amplifier_gain_a_per_v: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if v is not None}


def moving_masses_kg(x: AxisParams, y: AxisParams) -> tuple[float, float]:
    """Unloaded translating masses (x, y): X carries its carriage and the whole Y axis."""
    return x.carriage_mass_kg + y.carriage_mass_kg + y.motor_mass_kg + y.screw_mass_kg, y.carriage_mass_kg


def axial_stiffness_n_m(ax: AxisParams) -> float:
    """Shaft (E·A/L of the root section), nut and fixed bearing in series, N/m."""
    shaft = STEEL_MODULUS_PA * math.pi * ax.screw_root_diameter_m**2 / 4.0 / ax.screw_loaded_length_m
    return 1.0 / (1.0 / shaft + 1.0 / ax.nut_stiffness_n_m + 1.0 / ax.bearing_stiffness_n_m)


def axial_spring(K: float, zeta: float, m_kg: float, J_rot: float, r: float, h: float) -> tuple[float, float, float, float]:
    """The two-mass axial mode and the spring-damper that realises it at the physics step.

    omega, K_model, c_model, m_red = axial_spring(K, zeta, m_kg, J_rot, r, h)

    The relative mode of the carriage ``m`` against the rotor (``J_rot/r²``
    at the nut) has ``ω = sqrt(K/m_red)``, ``1/m_red = 1/m + r²/J_rot``, and
    damping ratio ``ζ``. MuJoCo's Euler step integrates the tendon's spring
    and damper explicitly: one step of the relative coordinate has the
    characteristic polynomial ``λ² − (2 − (K h² + c h)/m_red) λ + (1 − c h/m_red)``.
    Spring and damper are pre-warped so that its roots are exactly
    ``exp((−ζ ± i sqrt(1 − ζ²)) ω h)``, the continuous mode sampled at the
    step: ``c = m_red (1 − e^{−2ζωh})/h``, ``K = m_red (2 − c h/m_red −
    2 e^{−ζωh} cos(ω_d h))/h²`` (→ the physical values as ``h → 0``). The
    static compliance is then ``1/K_model``, larger than ``1/K`` by 1.6 % on X
    and 4.6 % on Y of the paper's machine at 0.1 ms.
    """
    m_red = 1.0 / (1.0 / m_kg + r * r / J_rot)
    omega = math.sqrt(K / m_red)
    decay = math.exp(-zeta * omega * h)
    c_model = m_red * (1.0 - decay * decay) / h
    K_model = m_red * (2.0 - c_model * h / m_red - 2.0 * decay * math.cos(omega * math.sqrt(1.0 - zeta * zeta) * h)) / (h * h)
    return omega, K_model, c_model, m_red


def rotating_inertia_kg_m2(ax: AxisParams, name: str, m_unloaded_kg: float, r: float) -> float:
    """Rotor and screw inertia, kg m^2: as stated, or what an equivalent inertia at the motor leaves of itself."""
    if ax.equivalent_inertia_kg_m2 is None:
        return ax.rotor_inertia_kg_m2 + ax.screw_inertia_kg_m2
    J = ax.equivalent_inertia_kg_m2 - m_unloaded_kg * r * r
    if J <= 0.0:
        raise ParamsError(f"[{name}] equivalent_inertia_kg_m2 = {ax.equivalent_inertia_kg_m2!r} kg m^2 is less than the "
                          f"moving mass alone gives at the motor ({m_unloaded_kg * r * r:.4g} kg m^2); expected the "
                          f"whole axis' inertia at the motor")
    return J


def _pole(J: float, Kv: float, b: float, h: float) -> float:
    # One Euler step of the rigid axis: ω+ = ((1 − h Kv/J) ω + ...)/(1 + h b/J).
    return (1.0 - h * Kv / J) / (1.0 + h * b / J)


def _drive(ax: AxisParams, name: str, J_unl: float, h: float) -> tuple[DriveConstants, float, float, float, float]:
    """The drive's constants: (constants, k_u, K_v, b, K_i)."""
    Kt = ax.torque_constant_n_m_per_a
    given = ax.states_drive_constants
    b = ax.motor_damping_n_m_s_per_rad or 0.0
    mode = ax.drive_mode
    Kv = k_u = 0.0
    if not given:
        phi = math.exp(-h / ax.T_M)
        if mode == "current":
            b = J_unl * (1.0 / phi - 1.0) / h
        else:
            Kv = (J_unl - phi * (J_unl + h * b)) / h
            if Kv <= 0.0 and b == 0.0:
                raise ParamsError(
                    f"[{name}] T_M = {ax.T_M!r} s is too long for the physics step to resolve (one step of "
                    f"{h!r} s changes the speed by less than the rounding of a double); expected a drive time "
                    f"constant below {h * 1e12:g} s"
                )
            if Kv <= 0.0:
                raise ParamsError(
                    f"[{name}] T_M = {ax.T_M!r} s is longer than the motor damping alone gives "
                    f"(J/b = {J_unl / b:.4g} s with motor_damping_n_m_s_per_rad = {b!r}); expected the drive "
                    f"to add speed feedback: lower motor_damping_n_m_s_per_rad or T_M"
                )
        k_u = ax.K_M * (Kv + b)
    Ki = (ax.velocity_integral_gain_a_per_rad or 0.0) * Kt
    common = dict(drive_mode=mode, derived_from_K_M_T_M=not given, torque_constant_n_m_per_a=Kt,
                  peak_current_a=ax.peak_current_a, motor_damping_n_m_s_per_rad=b)
    if mode == "velocity":
        if given:
            Kv = ax.velocity_gain_a_s_per_rad * Kt
            k_u = Kv * ax.speed_scale_rad_s_per_v
        c = DriveConstants(**common, speed_scale_rad_s_per_v=k_u / Kv, velocity_gain_a_s_per_rad=Kv / Kt,
                           velocity_integral_gain_a_per_rad=ax.velocity_integral_gain_a_per_rad or 0.0)
    elif mode == "voltage":
        Ke = ax.back_emf_v_s_per_rad if ax.back_emf_v_s_per_rad is not None else Kt
        if given:
            R = ax.winding_resistance_ohm
            Kv, k_u = Kt * Ke / R, Kt * ax.amplifier_gain_v_per_v / R
        else:
            R = Kt * Ke / Kv
        c = DriveConstants(**common, amplifier_gain_v_per_v=k_u * R / Kt, winding_resistance_ohm=R,
                           back_emf_v_s_per_rad=Ke)
    else:
        if given:
            k_u = Kt * ax.amplifier_gain_a_per_v
        c = DriveConstants(**common, amplifier_gain_a_per_v=k_u / Kt)
    return c, k_u, Kv, b, Ki


def derive(x: AxisParams, y: AxisParams, coupling: CouplingParams, load: LoadParams,
           sim: SimParams) -> tuple[Derived, tuple[DriveConstants, DriveConstants]]:
    """Every derived constant of both axes, and the drives' constants, from the sections of a machine.

    d, (drive_x, drive_y) = derive(p.x, p.y, p.coupling, p.load, p.sim)

    Raises :class:`ParamsError` for a drive the physics step cannot realise
    (the step's resolution of every mode is :mod:`twin.machine.timestep`'s).

    Notes
    -----
    The coupling of eq. 16 (``k_wx_uy``: u_y into dω_x/dt, rad/s² per V, of
    the unloaded machine) is realised as a cross-feed of the other command
    into this drive: a torque ``k_c u_other`` on this rotor, inside the same
    current limit, with ``k_c = k J (1 + h b/J)(1 − φ) T_M/h`` on the unloaded
    inertia ``J`` (pre-warped like the drive: the zero-order hold of
    ``dω/dt = −ω/T_M + k u_other``, and ``k J`` as ``h → 0``). A payload then
    lowers the coupling acceleration as it lowers every other.
    """
    h = sim.timestep_s
    m_unl = moving_masses_kg(x, y)
    k_couple = (coupling.k_wx_uy, coupling.k_wy_ux)
    out: dict[str, AxisDerived] = {}
    drives = []
    for i, (name, ax) in enumerate((("x", x), ("y", y))):
        try:
            out[name], drive = _axis_derived(name, ax, m_unl[i], load.payload_kg, k_couple[i], h)
            wrong = _unphysical(out[name])
        except ArithmeticError as exc:  # a division by a vanished value, an overflow: no physics to derive
            wrong = f"no physics it can derive ({exc})"
        if wrong is not None:
            raise ParamsError(_refusal(name, wrong, x, y, load.payload_kg, k_couple[i], h))
        drives.append(drive)
    return Derived(x=out["x"], y=out["y"]), (drives[0], drives[1])


def _axis_derived(name: str, ax: AxisParams, m_unl: float, payload: float, k_couple: float,
                  h: float) -> tuple[AxisDerived, DriveConstants]:
    """One axis' derived constants and its drive's (:func:`derive`, which holds the notes), refused where the
    physics step cannot realise them."""
    r = ax.actual_m_per_rad
    J_rot = rotating_inertia_kg_m2(ax, name, m_unl, r)
    J_unl = J_rot + m_unl * r * r
    m = m_unl + payload
    J = J_rot + m * r * r
    drive, k_u, Kv, b, Ki = _drive(ax, name, J_unl, h)
    phi_unl = _pole(J_unl, Kv, b, h)
    phi = _pole(J, Kv, b, h)
    if phi >= 1.0 or phi_unl >= 1.0:  # the speed never decays: a drive too slow (or too weak) for a double
        raise ParamsError(
            f"[{name}] the drive is too slow for the physics step to resolve (one step multiplies the speed by "
            f"{max(phi, phi_unl)!r}: it never decays); expected drive constants and inertias whose time constant "
            f"one step of [sim] timestep_s = {h!r} s resolves"
        )
    if not 0.0 < phi < 1.0 or not 0.0 < phi_unl < 1.0:
        raise ParamsError(
            f"[{name}] the drive is faster than the physics step resolves (one step multiplies the speed by "
            f"{phi:.3g}); expected a time constant of at least [sim] timestep_s = {h!r} s: check the drive "
            f"constants, the inertias or shorten timestep_s"
        )
    T_unl, T_M = -h / math.log(phi_unl), -h / math.log(phi)
    k_c = k_couple * J_unl * (1.0 + h * b / J_unl) * (1.0 - phi_unl) * T_unl / h
    K = axial_stiffness_n_m(ax)
    omega, K_model, c_model, m_red = axial_spring(K, ax.axial_damping_ratio, m, J_rot, r, h)
    if ax.rigid_screw:  # no spring in the model: carriage and rotor are one body at the motor
        K_model = c_model = 0.0
    friction_v = 1.0 / k_u
    derived = AxisDerived(
        moving_mass_kg=m,
        rotating_inertia_kg_m2=J_rot,
        inertia_kg_m2=J,
        m_per_rad=r,
        torque_per_volt_n_m_v=k_u,
        velocity_feedback_n_m_s_rad=Kv,
        motor_damping_n_m_s_rad=b,
        integral_n_m_rad=Ki,
        speed_scale_rad_s_per_v=k_u / Kv if Kv > 0 else 0.0,
        torque_limit_n_m=ax.torque_constant_n_m_per_a * ax.peak_current_a,
        coupling_torque_per_volt_n_m_v=k_c,
        axial_stiffness_n_m=K,
        model_stiffness_n_m=K_model,
        axial_damping_n_s_m=2.0 * ax.axial_damping_ratio * math.sqrt(K * m_red),
        model_damping_n_s_m=c_model,
        axial_mode_hz=omega / (2.0 * math.pi),
        coulomb_n_m=ax.coulomb_n * r,
        nut_coulomb_n_m=ax.nut_drag_torque_n_m,
        viscous_n_m_s_rad=ax.viscous_n_s_m * r * r + ax.nut_viscous_n_m_s_per_rad,
        breakaway_v=(ax.nut_breakaway_n_m + ax.breakaway_n * r) * friction_v,
        coulomb_v=(ax.nut_drag_torque_n_m + 0.5 * (ax.coulomb_n + ax.coulomb_negative_n) * r) * friction_v,
        K_M=k_u / (Kv + b),
        T_M=T_M,
        coupling_rad_s2_v=k_c * h / (J * (1.0 + h * b / J) * (1.0 - phi) * T_M),
    )
    return derived, drive


_POSITIVE = ("moving_mass_kg", "rotating_inertia_kg_m2", "inertia_kg_m2", "m_per_rad", "torque_per_volt_n_m_v",
             "torque_limit_n_m", "axial_stiffness_n_m", "axial_mode_hz", "K_M", "T_M")
"""Derived constants that physics makes positive (the others are finite, of either sign or zero)."""


def _unphysical(ad: AxisDerived) -> str | None:
    """What is wrong with an axis' derived constants (None: every one finite, positive where physics says).

    Values at the edge of floating point (a K_M of 1e-308, a mass of 1e156) pass every range check one
    by one and still overflow or vanish in the physics: the machine is refused, not simulated.
    """
    for key, value in asdict(ad).items():
        if not math.isfinite(value):
            return f"a non-finite {key} ({value!r})"
        if key in _POSITIVE and not value > 0.0:
            return f"a {key} of {value!r}, not positive"
    return None


_Y_IN_X = ("carriage_mass_kg", "motor_mass_kg", "screw_mass_kg")
"""The keys of [y] that X's derivation uses (X carries the Y axis)."""


def _refusal(name: str, wrong: str, x: AxisParams, y: AxisParams, payload: float, k_couple: float, h: float) -> str:
    """The sentence refusing axis ``name``, naming the keys that cause ``wrong``: those changed from the paper's
    machine whose value put back alone derives the axis (all changed ones feeding it where no one alone does)."""
    defaults = {"x": AxisParams(), "y": default_y()}
    sections = {"x": x, "y": y}
    fields = [(name, f.name) for f in dataclasses.fields(AxisParams)]
    if name == "x":
        fields += [("y", k) for k in _Y_IN_X]
    changed = [(sec, k) for sec, k in fields if getattr(sections[sec], k) != getattr(defaults[sec], k)]

    def derives(sec: str, key: str) -> bool:
        trial = dict(sections, **{sec: dataclasses.replace(sections[sec], **{key: getattr(defaults[sec], key)})})
        i = "xy".index(name)
        try:
            ad, _ = _axis_derived(name, trial[name], moving_masses_kg(trial["x"], trial["y"])[i], payload, k_couple, h)
            return _unphysical(ad) is None
        except (ArithmeticError, ParamsError, TypeError):
            return False

    blamed = [c for c in changed if derives(*c)] or changed
    if not blamed or len(blamed) > 4:
        return (f"[{name}] these values give the axis {wrong}; expected physically sized values (check K_M, T_M, "
                f"the masses, inertias and drive constants)")
    keys = [f"{k} = {getattr(sections[sec], k)!r}" if sec == name else f"[{sec}] {k} = {getattr(sections[sec], k)!r}"
            for sec, k in blamed]
    said = keys[0] if len(keys) == 1 else ", ".join(keys[:-1]) + " and " + keys[-1]
    return (f"[{name}] {said} give{'s' if len(keys) == 1 else ''} the axis {wrong}; expected physically sized "
            f"values")


def coulomb_feedforward_v(d: Derived) -> tuple[float, float]:
    """Coulomb friction feed-forward per axis, V: nut drag and the mean guide Coulomb force over the torque per volt.

    fx, fy = coulomb_feedforward_v(params.derived())
    """
    return d.x.coulomb_v, d.y.coulomb_v


def friction_at_motor(d: Derived) -> dict[str, dict[str, float]]:
    """Each axis' friction in N m at the motor and as volts of command.

    Returns ``{axis: {nut_drag_n_m, guide_coulomb_n_m, total_coulomb_n_m,
    viscous_n_m_s_rad, breakaway_v, coulomb_v}}``: a guide force F is a
    torque F·r at the motor (r the actual lead/2π), a torque τ is τ/k_u volts.

    friction = friction_at_motor(params.derived())
    """
    out = {}
    for name in ("x", "y"):
        a = getattr(d, name)
        out[name] = {
            "nut_drag_n_m": a.nut_coulomb_n_m,
            "guide_coulomb_n_m": a.coulomb_n_m,
            "total_coulomb_n_m": a.friction_torque_n_m,
            "viscous_n_m_s_rad": a.viscous_n_m_s_rad,
            "breakaway_v": a.breakaway_v,
            "coulomb_v": a.coulomb_v,
        }
    return out
