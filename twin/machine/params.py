"""Parameters of the twin: the machine part by part, TOML in and out.

The parameter file is TOML in SI units with drive commands in volts (its
keys below; examples in ``examples/params/``, each value's source in
``twin model --json``)::

    [x]                      # per axis (twin.machine.axis_params.AxisParams)
    K_M = 25.80              # rad/s per V  (1054 / 40.85, eq. 12) of the unloaded axis
    T_M = 0.02448            # s            (1 / 40.85)
    drive_mode = "velocity"  # or "voltage", "current"
    lead_m = 0.005           # m per screw revolution
    backlash_m = 0.0
    ...
    [y]
    ...
    [coupling]
    k_wx_uy = 26.65          # rad/s^2 per V (eq. 16)
    k_wy_ux = 24.46
    [drive]
    command_limit_v = 10.0
    [geometry]
    squareness_rad = 0.0     # Y axis tilted from 90 deg to X; positive leans Y toward +X
    [load]
    payload_kg = 0.0         # on the Y table, carried by X too
    [sim]
    timestep_s = 1e-4        # optional: left out, the twin chooses it (twin.machine.timestep)
    servo_period_s = 1e-3

Every key is optional and defaults to the paper's machine. A file states
either K_M and T_M of the unloaded axis (the drive's constants are derived
from them for that file's own masses) or the drive's constants themselves;
a payload always comes on top. The derivation is :mod:`twin.machine.drivetrain`.

Friction (guides at the carriage in N, the nut at the screw in N m) is a
disturbance on top of the linear model, which is defined with friction off.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import tomli_w

from twin.errors import ParamsError
from twin.io import brief, read_toml
from twin.machine import linear
from twin.machine.axis_params import (
    DRIVE_PAIRS,
    FRICTION_KEYS,
    AxisParams,
    FrictionProfile,
    default_y,
)
from twin.machine.drivetrain import AxisDerived, Derived, derive
from twin.machine.sections import (
    DEFAULT_TIMESTEP_S,
    CouplingParams,
    DriveParams,
    GeometryParams,
    LoadParams,
    MachineParams,
    SimParams,
)
from twin.machine.timestep import TimestepChoice, check_timestep, choose_timestep, modes

__all__ = [
    "AxisParams",
    "CouplingParams",
    "DriveParams",
    "GeometryParams",
    "LoadParams",
    "SimParams",
    "GantryParams",
    "AxisDerived",
    "Derived",
    "load_params",
    "params_from_dict",
    "params_to_dict",
    "dump_params",
    "implausible",
    "ParamsWarning",
    "DEFAULT_TIMESTEP_S",
]


@dataclass(frozen=True, kw_only=True)
class GantryParams:
    """The whole machine: two axes, the coupling, drive limit, geometry, load and simulation.

    Construct with keywords; all default to the paper's machine::

        p = GantryParams()
        p2 = p.replace_axis("x", coulomb_n=0.0)
        heavy = dataclasses.replace(p, load=LoadParams(payload_kg=10.0))
    """

    machine: MachineParams = field(default_factory=MachineParams)
    x: AxisParams = field(default_factory=AxisParams)
    y: AxisParams = field(default_factory=default_y)
    coupling: CouplingParams = field(default_factory=CouplingParams)
    drive: DriveParams = field(default_factory=DriveParams)
    geometry: GeometryParams = field(default_factory=GeometryParams)
    load: LoadParams = field(default_factory=LoadParams)
    sim: SimParams = field(default_factory=SimParams)
    stated: frozenset = field(default=frozenset(), compare=False, repr=False)

    def __post_init__(self) -> None:
        self.machine.validate()
        self.x.validate("x")
        self.y.validate("y")
        self.coupling.validate()
        self.drive.validate()
        self.geometry.validate()
        self.load.validate()
        self.sim.validate()
        if self.machine.single_axis and (self.coupling.k_wx_uy or self.coupling.k_wy_ux):
            raise ParamsError("[coupling] must be 0 on a table of one axis ([machine] axes = [\"x\"]); got "
                              f"k_wx_uy = {self.coupling.k_wx_uy!r}, k_wy_ux = {self.coupling.k_wy_ux!r}")
        # The physics step: chosen from the machine's modes when the file states none, else checked against them.
        all_modes = modes(self.x, self.y, self.load)
        if self.sim.timestep_stated:
            choice = check_timestep(all_modes, self.sim.timestep_s, self.sim.servo_period_s)
        else:
            loops = tuple(a.velocity_loop_period_s for a in (self.x, self.y) if a.velocity_loop_period_s is not None)
            choice = choose_timestep(all_modes, self.sim.servo_period_s, loops)
            object.__setattr__(self, "sim", self.sim.with_chosen_timestep(choice.timestep_s))
        object.__setattr__(self, "_timestep", choice)
        # Derived once here (frozen, so it stays valid): refuses what the physics cannot realise.
        derived, drives = derive(self.x, self.y, self.coupling, self.load, self.sim)
        object.__setattr__(self, "_derived", derived)
        object.__setattr__(self, "_drives", drives)
        for name, ax in (("x", self.x), ("y", self.y)):
            self._check_loop_period(name, ax)

    def _check_loop_period(self, name: str, ax: AxisParams) -> None:
        """A velocity loop's period on the physics grid."""
        h = self.sim.timestep_s
        if ax.velocity_loop_period_s is not None:
            n = ax.velocity_loop_period_s / h
            if abs(n - round(n)) > 1e-9 * n or round(n) < 1:
                raise ParamsError(f"[{name}] velocity_loop_period_s must be a whole number of physics steps "
                                  f"([sim] timestep_s = {h!r} s); got {ax.velocity_loop_period_s!r} s")

    def timestep(self) -> TimestepChoice:
        """The physics step, stated or chosen, and why (:mod:`twin.machine.timestep`)."""
        return self._timestep

    @property
    def axes(self) -> tuple[str, ...]:
        """The machine's axes: ``("x", "y")``, or ``("x",)`` for a table of one axis."""
        return tuple(self.machine.axes)

    def sources(self) -> dict[str, str]:
        """Every key, ``"file"`` where the parameter file stated it and ``"default"`` where it did not."""
        keys = {f"{s}.{k}" for d in (params_to_dict(GantryParams()), params_to_dict(self)) for s, t in d.items() for k in t}
        return {k: "file" if k in self.stated else "default" for k in sorted(keys)}

    def axis(self, name: str) -> AxisParams:
        if name not in ("x", "y"):
            raise ParamsError(f"axis must be 'x' or 'y'; got {name!r}")
        return self.x if name == "x" else self.y

    def replace_axis(self, name: str, **changes: Any) -> "GantryParams":
        """A copy with some keys of one axis changed (validated).

        Stating a drive mode's constants (e.g. ``speed_scale_rad_s_per_v`` and
        ``velocity_gain_a_s_per_rad``) drops the axis' K_M and T_M unless they
        are given too.
        """
        ax = self.axis(name)
        mode = changes.get("drive_mode", ax.drive_mode)
        if "K_M" not in changes and "T_M" not in changes and any(k in changes for k in DRIVE_PAIRS[mode]):
            changes = {"K_M": None, "T_M": None, **changes}
        return dataclasses.replace(self, **{name: dataclasses.replace(ax, **changes)})

    def without_friction(self) -> "GantryParams":
        """A copy with every friction term (guides and nut: Coulomb, Stribeck, viscous) set to zero."""
        off = dict(coulomb_n=0.0, coulomb_neg_n=None, static_n=None, viscous_n_s_m=0.0,
                   nut_drag_torque_n_m=0.0, nut_static_torque_n_m=None, nut_viscous_n_m_s_per_rad=0.0,
                   friction_model="static", presliding_stiffness_n_m=0.0, presliding_damping_n_s_m=0.0,
                   friction_profile=None)
        return dataclasses.replace(
            self, x=dataclasses.replace(self.x, **off), y=dataclasses.replace(self.y, **off)
        )

    def without_noise(self) -> "GantryParams":
        """A copy with the encoder noise set to zero (quantisation stays)."""
        return dataclasses.replace(
            self,
            x=dataclasses.replace(self.x, encoder_noise_counts=0.0),
            y=dataclasses.replace(self.y, encoder_noise_counts=0.0),
        )

    def without_backlash(self) -> "GantryParams":
        """A copy with both nuts in contact (backlash 0): the machine as linearised."""
        return dataclasses.replace(
            self, x=dataclasses.replace(self.x, backlash_m=0.0), y=dataclasses.replace(self.y, backlash_m=0.0)
        )

    def linear_model(self):
        """The first-order model this machine realises with friction off (A, B, C, D), eqs. 8–11.

        For a file that states K_M and T_M and carries no payload this is the
        model it states; otherwise the one its drives, masses and payload give
        (:attr:`Derived` ``.K_M``, ``.T_M``, ``.coupling_rad_s2_v``).
        """
        d = self.derived()
        return linear.state_space(d.x.K_M, d.x.T_M, d.y.K_M, d.y.T_M, d.x.coupling_rad_s2_v, d.y.coupling_rad_s2_v)

    def derived(self) -> "Derived":
        """The physical constants of both axes (:func:`twin.machine.drivetrain.derive`)."""
        return self._derived

    def drive_constants(self, axis: str):
        """The servo amplifier and motor of one axis (:class:`twin.machine.drivetrain.DriveConstants`)."""
        return self._drives[0 if self.axis(axis) is self.x else 1]


# ---------------------------------------------------------------- TOML in/out

_SECTIONS: dict[str, type] = {
    "x": AxisParams,
    "y": AxisParams,
    "coupling": CouplingParams,
    "drive": DriveParams,
    "geometry": GeometryParams,
    "load": LoadParams,
    "sim": SimParams,
    "machine": MachineParams,
}
_INT_KEYS = {"encoder_counts_per_rev", "noslip_iterations"}
_STR_KEYS = {"drive_mode", "feedback", "friction_model", "speed_estimator"}
_BOOL_KEYS = {"rigid_screw"}
_LIST_KEYS = {"axes": str, "home_g28_mm": float, "home_g30_mm": float}
_PROFILE_KEYS = ("position_m", "coulomb_n", "coulomb_neg_n")


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(f"{where} must be a number; got {type(value).__name__} {brief(value)}")
    try:
        value = float(value)
    except OverflowError:  # a 400-digit integer
        raise ParamsError(f"{where} must be a finite number; got an integer of {len(str(value))} digits") from None
    if not math.isfinite(value):
        raise ParamsError(f"{where} must be finite; got {value!r}")
    return value


def _coerce(section: str, key: str, value: Any) -> Any:
    where = f"[{section}] {key}"
    if key in _STR_KEYS:
        if not isinstance(value, str):
            raise ParamsError(f"{where} must be a string; got {type(value).__name__} {brief(value)}")
        return value
    if key in _BOOL_KEYS:
        if not isinstance(value, bool):
            raise ParamsError(f"{where} must be true or false; got {type(value).__name__} {brief(value)}")
        return value
    if key in _INT_KEYS:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamsError(f"{where} must be an integer; got {type(value).__name__} {brief(value)}")
        return value
    if key in _LIST_KEYS:
        if not isinstance(value, list):
            raise ParamsError(f"{where} must be a list; got {type(value).__name__} {brief(value)}")
        if _LIST_KEYS[key] is str:
            if not all(isinstance(v, str) for v in value):
                raise ParamsError(f"{where} must be a list of strings; got {brief(value)}")
            return tuple(value)
        return tuple(_number(f"{where}[{i}]", v) for i, v in enumerate(value))
    if key == "friction_profile":
        return _profile(section, value)
    return _number(where, value)


def _profile(section: str, table: Any) -> FrictionProfile:
    where = f"[{section}.friction_profile]"
    if not isinstance(table, Mapping):
        raise ParamsError(f"{where} must be a table of position_m and coulomb_n; got {type(table).__name__}")
    for key in table:
        if key not in _PROFILE_KEYS:
            raise ParamsError(f"unknown key {brief(key)} in {where}; expected one of {', '.join(_PROFILE_KEYS)}")
    for key in ("position_m", "coulomb_n"):
        if key not in table:
            raise ParamsError(f"{where} needs {key} (a list of numbers)")
    lists = {}
    for key, value in table.items():
        if not isinstance(value, list):
            raise ParamsError(f"{where} {key} must be a list of numbers; got {type(value).__name__} {brief(value)}")
        lists[key] = tuple(_number(f"{where} {key}[{i}]", v) for i, v in enumerate(value))
    return FrictionProfile(**lists)


def _defaults(section: str, data: Mapping[str, Any]):
    """The section's defaults: the paper's machine, except for a file that states its drive constants."""
    base = default_y() if section == "y" else _SECTIONS[section]()
    if section in ("x", "y") and _states_drive(data.get(section, {})):
        base = dataclasses.replace(base, **FRICTION_KEYS)  # another machine: none of the paper's friction
    one_axis = isinstance(data.get("machine"), Mapping) and data["machine"].get("axes") == ["x"]
    if section == "coupling" and (one_axis or any(_states_drive(data.get(a, {})) for a in ("x", "y"))):
        base = CouplingParams(k_wx_uy=0.0, k_wy_ux=0.0)  # nor its coupling (nor has a table of one axis any)
    return base


def _states_drive(table: Any) -> bool:
    if not isinstance(table, Mapping):
        return False
    mode = table.get("drive_mode", "velocity")
    return isinstance(mode, str) and any(k in table for k in DRIVE_PAIRS.get(mode, ()))


def params_from_dict(data: Mapping[str, Any]) -> GantryParams:
    """Build validated :class:`GantryParams` from a parsed TOML mapping.

    Unknown sections or keys, wrong types and non-physical values raise
    :class:`ParamsError` naming the key and what is expected. Every key is
    optional and defaults to the paper's machine, except that a file stating
    an axis' drive constants (``drive_mode`` with that mode's constants)
    describes another machine: its friction keys and the coupling default
    to 0 there. :meth:`GantryParams.sources` says which values the file gave.
    """
    kwargs: dict[str, Any] = {}
    stated: set[str] = set()
    for section in data:
        if section not in _SECTIONS:
            raise ParamsError(
                f"unknown section [{section}] in the parameter file; expected one of {', '.join(_SECTIONS)}"
            )
    for section in _SECTIONS:
        table = data.get(section)
        if table is None and section not in ("coupling", "x", "y"):
            continue
        table = {} if table is None else table
        if not isinstance(table, Mapping):
            raise ParamsError(f"[{section}] must be a table of keys; got {type(table).__name__}")
        cls = _SECTIONS[section]
        names = {f.name for f in dataclasses.fields(cls)}
        values: dict[str, Any] = {}
        for key, value in table.items():
            if key not in names:
                raise ParamsError(
                    f"unknown key {brief(key)} in [{section}]; expected one of {', '.join(sorted(names))}"
                )
            values[key] = _coerce(section, key, value)
            stated.add(f"{section}.{key}")
        if cls is SimParams and "timestep_s" not in values:
            values["timestep_s"] = None  # the twin chooses the physics step from the machine's modes
        if cls is AxisParams:
            values = _axis_values(section, values)
        kwargs[section] = dataclasses.replace(_defaults(section, data), **values)
    return GantryParams(**kwargs, stated=frozenset(stated))


def _axis_values(section: str, values: dict[str, Any]) -> dict[str, Any]:
    if "K_M" not in values and "T_M" not in values and _states_drive(values):
        values = {"K_M": None, "T_M": None, **values}  # the drive is stated: no K_M/T_M defaults
    if "equivalent_inertia_kg_m2" in values and "rotor_inertia_kg_m2" in values:
        raise ParamsError(f"[{section}] states rotor_inertia_kg_m2 and equivalent_inertia_kg_m2; expected one of "
                          f"the two (the equivalent inertia sets the rotor's)")
    return values


def load_params(path: str | Path | None) -> GantryParams:
    """Read a TOML parameter file; ``None`` gives the paper's machine."""
    if path is None:
        return GantryParams()

    data = read_toml(path, what="parameter file", error=ParamsError)
    params = params_from_dict(data)
    for text in implausible(params):
        warnings.warn(f"parameter file {str(path)!r}: {text}", ParamsWarning, stacklevel=2)
    return params


PLAUSIBLE_ENCODER_NOISE_COUNTS = 10.0
"""Encoder noise above this (counts, 1 sigma) is accepted with a warning: a real encoder's is below a count."""


class ParamsWarning(UserWarning):
    """A parameter that is valid but implausible for a real machine (the run goes on)."""


def implausible(params: GantryParams) -> list[str]:
    """Valid values no real machine of this kind has, one sentence each (they are warned about, not refused)."""
    out = []
    for ax in ("x", "y"):
        a = params.axis(ax)
        if a.encoder_noise_counts > PLAUSIBLE_ENCODER_NOISE_COUNTS:
            out.append(f"[{ax}] encoder_noise_counts = {a.encoder_noise_counts:g} counts is implausible (a real "
                       f"encoder's noise is below a count; above {PLAUSIBLE_ENCODER_NOISE_COUNTS:g} it swamps every "
                       f"measurement)")
    return out


def params_to_dict(params: GantryParams) -> dict[str, dict[str, Any]]:
    """The parameters as a TOML-ready mapping (keys that are unset, ``None``, left out; lists for tuples)."""
    def plain(v: Any) -> Any:
        if isinstance(v, (tuple, list)):
            return [plain(e) for e in v]
        if isinstance(v, dict):
            return {k: plain(e) for k, e in v.items() if e is not None}
        return v

    out: dict[str, dict[str, Any]] = {}
    for section in _SECTIONS:
        obj = getattr(params, section)
        out[section] = {k: plain(v) for k, v in dataclasses.asdict(obj).items() if v is not None}
        if section == "sim" and not obj.timestep_stated:
            out[section].pop("timestep_s")  # chosen by the twin: a file read back chooses it again
        if out[section].get("equivalent_inertia_kg_m2") is not None:
            out[section].pop("rotor_inertia_kg_m2", None)  # the equivalent inertia sets the rotor's: one of the two
    return out


def dump_params(params: GantryParams) -> str:
    """The parameters as TOML text that :func:`load_params` reads back."""

    return tomli_w.dumps(params_to_dict(params))
