"""A machine's own controller from a file (``--controller-file``): a transfer function per axis, a contouring law, or
a LinuxCNC or MC206X configuration.

ctrl = load_controller_file("examples/controllers/lab_lead_lag.toml")
result = twin.run(machine, ctrl, reference)        # a Controller-like object: .name, .runtime(params)

The file (docs/measured-machine.md, section 2; examples in ``examples/controllers/``)::

    [controller]
    kind = "transfer-function"   # or "pid", "lead-lag-integral"
    sample_time_s = 1e-4         # the controller's own period (= the machine's [sim] servo_period_s)
    error_unit = "mm"            # "m", "mm" or "rad" (motor angle); command in V
    discretise = "tustin"        # or "zoh": for continuous num/den and the shorthands
    name = "lab lead-lag"        # optional (default: the file's name)
    [controller.x]
    num = [1.0, 2.0]             # s-domain, highest power first
    den = [1.0, 0.0]             # (or num_z / den_z: discrete, in powers of z^-1)
    [controller.y]
    ...

Per axis of ``kind = "pid"``: ``kp`` (V per unit), ``ki`` (V per unit s),
``kd`` (V s per unit), ``derivative_filter_s`` (the filter of the
derivative, s); of ``kind = "lead-lag-integral"``: ``gain`` (V per unit),
``zero_hz``, ``pole_hz``, ``integral_hz`` (0 or absent: none)
(:mod:`controllers.transfer_design`). Continuous laws are discretised at
``sample_time_s`` by python-control when the file is read; the runtime loop is
:class:`controllers.transfer.TransferLoop`. Every refusal is one
:class:`ControllerFileError` naming the file and the key.

The contouring kinds (``pid-ff``, ``ccc``, ``zpetc``) are read by
:mod:`controllers.contouring.files`, a LinuxCNC INI (``.ini``, with its HAL
file) and a TrioBASIC block (``.bas``) by :mod:`controllers.export`; each
becomes a :class:`twin.loop.contouring.ContouringController` (docs/contouring.md).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from controllers.contouring.files import CONTOURING_KINDS, ZpetcSpec, law_from_table
from controllers.contouring.laws import ZpetcLaw
from controllers.design import design
from controllers.errors import ControllerError
from controllers.export.linuxcnc import parse_ini, read_linuxcnc
from controllers.export.trio import read_trio
from controllers.transfer import DiscreteTF, TransferLoop
from controllers.transfer_design import (
    DISCRETISATIONS,
    discretise,
    lead_lag_integral_tf,
    pid_tf,
)
from twin.errors import PATH, Kind, TwinError, accepts, instance, optional
from twin.io import read_input_text, read_toml
from twin.loop.contouring import ContouringController, law_controller
from twin.loop.registry import ALL_CONTROLLERS, Controller, Design, check_controller
from twin.machine.linear import paper_model
from twin.machine.machine import MACHINE

__all__ = ["CONTROLLER_KINDS", "ERROR_UNITS", "AxisLaw", "ControllerFile", "ControllerFileError",
           "controller_from_dict", "load_controller_file", "resolve_controller"]

CONTROLLER_KINDS = ("transfer-function", "pid", "lead-lag-integral", *CONTOURING_KINDS)
"""What ``[controller] kind`` may be (the last three: :mod:`controllers.contouring.files`)."""
STATE_FEEDBACK_NAMES = ("pole-placement", "lqr-energy", "lqr-modified")
"""The twin's state-feedback designs a zpetc file may name as its base."""
CONTROLLER_FILE_SUFFIXES = (".toml", ".ini", ".bas")
"""What a controller file may be: the twin's TOML, a LinuxCNC INI, a TrioBASIC block."""
ERROR_UNITS = ("m", "mm", "rad")
"""The units of the position error a controller file's law acts on."""

_TOP_KEYS = ("kind", "sample_time_s", "error_unit", "discretise", "name", "x", "y")
_AXIS_KEYS = {
    "transfer-function": ("num", "den", "num_z", "den_z"),
    "pid": ("kp", "ki", "kd", "derivative_filter_s"),
    "lead-lag-integral": ("gain", "zero_hz", "pole_hz", "integral_hz"),
}
_MAX_ORDER = 12  # a controller of more states is a typo, and a badly conditioned difference equation


class ControllerFileError(TwinError):
    """A controller file is missing, malformed or asks for a law that cannot run."""


@dataclass(frozen=True)
class AxisLaw:
    """One axis' law: the continuous transfer function (if the file gave one) and the discrete one it runs.

    Attributes
    ----------
    num_s, den_s : tuple of float or None
        Continuous ``num(s)/den(s)``, highest power first, V per error unit; None for a discrete file.
    num_z, den_z : tuple of float
        The discrete law in powers of ``z^-1`` (``den_z[0] = 1``), what runs.
    gains : tuple of (name, value)
        A shorthand's gains as the file states them (empty for a transfer function).
    """

    num_s: tuple | None
    den_s: tuple | None
    num_z: tuple
    den_z: tuple
    gains: tuple = ()

    @property
    def discrete(self) -> DiscreteTF:
        return DiscreteTF(self.num_z, self.den_z)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.gains)
        if self.num_s is not None:
            out.update(num=list(self.num_s), den=list(self.den_s))
        out.update(num_z=list(self.num_z), den_z=list(self.den_z))
        return out


@dataclass(frozen=True)
class ControllerFile:
    """A controller read from a file: what :func:`twin.run` runs like one of its own controllers.

    Attributes
    ----------
    name : str
    kind : {"transfer-function", "pid", "lead-lag-integral"}
    sample_time_s : float
        The period the discrete laws hold for, s (the machine's servo period must equal it).
    error_unit : {"m", "mm", "rad"}
        Unit of the position error the laws act on (rad: motor angle); the command is in V.
    discretise : {"tustin", "zoh"} or None
        How the continuous laws were sampled (None: the file gave discrete laws).
    x, y : AxisLaw
    source : str
        The file.
    """

    name: str
    kind: str
    sample_time_s: float
    error_unit: str
    discretise: str | None
    x: AxisLaw
    y: AxisLaw | None
    source: str = field(default="<controller>", compare=False)

    @property
    def axes(self) -> tuple[str, ...]:
        """The axes the file has a law for: ``("x", "y")``, or ``("x",)`` (a table of one axis)."""
        return ("x",) if self.y is None else ("x", "y")

    def error_scale(self, params) -> tuple[float, float]:
        """The error unit per motor radian of each axis: 1 (rad), lead/2π (m), 1000 lead/2π (mm), nominal lead."""
        per = {"rad": (1.0, 1.0), "m": (params.x.m_per_rad, params.y.m_per_rad),
               "mm": (1e3 * params.x.m_per_rad, 1e3 * params.y.m_per_rad)}
        return per[self.error_unit]

    def runtime(self, params, *, friction_ff_v=(0.0, 0.0), ff_smooth_rad_s: float = 1.0) -> TransferLoop:
        """The runtime loop for ``params``' machine (its lead, command limit and servo period)."""
        T = params.sim.servo_period_s
        if abs(T - self.sample_time_s) > 1e-9 * T:
            raise ControllerFileError(
                f"controller file {self.source!r}: [controller] sample_time_s = {self.sample_time_s:g} s but the "
                f"machine's servo period [sim] servo_period_s is {T:g} s; expected them equal (state the "
                f"controller's period as [sim] servo_period_s in the parameter file)")
        if self.y is None and "y" in params.axes:
            raise ControllerFileError(f"controller file {self.source!r} has no [controller.y] law but the machine has "
                                      f"a Y axis; expected one (or [machine] axes = [\"x\"] in the parameter file)")
        y = self.y.discrete if self.y is not None else DiscreteTF([0.0], [1.0])  # no Y: no command
        try:
            return TransferLoop(self.x.discrete, y, error_scale=self.error_scale(params),
                                servo_period_s=T, u_limit_v=params.drive.command_limit_v,
                                friction_ff_v=friction_ff_v, ff_smooth_rad_s=ff_smooth_rad_s)
        except ControllerError as exc:
            raise ControllerFileError(f"controller file {self.source!r}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        out = {"name": self.name, "kind": self.kind, "sample_time_s": self.sample_time_s,
               "error_unit": self.error_unit, "source": self.source}
        if self.discretise is not None:
            out["discretise"] = self.discretise
        out["x"] = self.x.to_dict()
        if self.y is not None:
            out["y"] = self.y.to_dict()
        return out

    def text(self) -> str:
        """The laws in a few lines for the terminal."""
        lines = [f"controller {self.name!r} ({self.kind}, error in {self.error_unit}, command in V, "
                 f"T = {self.sample_time_s:g} s{', ' + self.discretise if self.discretise else ''}) from {self.source}"]
        for ax, law in (("X", self.x), ("Y", self.y)):
            if law is None:
                continue
            if law.gains:
                lines.append(f"  {ax}: " + ", ".join(f"{k} = {v:g}" for k, v in law.gains))
            if law.num_s is not None:
                lines.append(f"  {ax}: C(s) = {_poly(law.num_s, 's')} / {_poly(law.den_s, 's')}")
            lines.append(f"  {ax}: C(z) = {_poly(law.num_z, 'z^-1', ascending=True)} / "
                         f"{_poly(law.den_z, 'z^-1', ascending=True)}")
        return "\n".join(lines)


def _poly(c, var: str, ascending: bool = False) -> str:
    n = len(c) - 1
    terms = []
    for i, v in enumerate(c):
        p = i if ascending else n - i
        if v == 0.0 and len(c) > 1:
            continue
        terms.append(f"{v:.6g}" + ("" if p == 0 else (f" {var}" if p == 1 else f" {var}^{p}" if not ascending
                                                       else f" z^-{p}")))
    return "(" + " + ".join(terms).replace("+ -", "- ") + ")"


def _where(source: str, key: str) -> str:
    return f"controller file {source!r}: {key}"


def _number(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ControllerFileError(f"{_where(source, key)} must be a finite number; got {value!r}")
    return float(value)


def _numbers(source: str, key: str, value: Any) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise ControllerFileError(f"{_where(source, key)} must be a non-empty list of numbers; got {value!r}")
    out = np.array([_number(source, f"{key}[{i}]", v) for i, v in enumerate(value)])
    if len(out) > _MAX_ORDER + 1:
        raise ControllerFileError(f"{_where(source, key)} has {len(out)} coefficients; expected at most "
                                  f"{_MAX_ORDER + 1} (a law of order {_MAX_ORDER} at most)")
    return out


def _choice(source: str, key: str, value: Any, choices) -> str:
    if value not in choices:
        raise ControllerFileError(f"{_where(source, key)} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


def _axis(source: str, table: Any, ax: str, kind: str, T: float, method: str | None) -> AxisLaw:
    sec = f"[controller.{ax}]"
    if not isinstance(table, Mapping):
        raise ControllerFileError(f"{_where(source, sec)} is missing; expected a table with the {ax.upper()} axis' "
                                  f"law ({', '.join(_AXIS_KEYS[kind])})")
    unknown = sorted(set(table) - set(_AXIS_KEYS[kind]))
    if unknown:
        raise ControllerFileError(f"{_where(source, f'{sec} {unknown[0]}')} is not a key of kind {kind!r}; expected "
                                  f"some of {', '.join(_AXIS_KEYS[kind])}")

    def need_method(what: str) -> str:
        if method is None:
            raise ControllerFileError(f"{_where(source, '[controller] discretise')} is needed for {what} (a continuous "
                                      f"law); expected one of {', '.join(map(repr, DISCRETISATIONS))}")
        return method

    gains: tuple = ()
    try:
        if kind == "transfer-function":
            cont = [k for k in ("num", "den") if k in table]
            disc = [k for k in ("num_z", "den_z") if k in table]
            if cont and disc:
                raise ControllerFileError(f"{_where(source, sec)} gives both num/den (continuous) and num_z/den_z "
                                          f"(discrete); expected one of the two")
            pair = ("num", "den") if cont or not disc else ("num_z", "den_z")
            missing = [k for k in pair if k not in table]
            if missing:
                raise ControllerFileError(f"{_where(source, f'{sec} {missing[0]}')} is missing; expected "
                                          f"{pair[0]} and {pair[1]} (or num_z and den_z in powers of z^-1)")
            num, den = (_numbers(source, f"{sec} {k}", table[k]) for k in pair)
            if pair[0] == "num_z":
                if den[0] == 0.0:
                    raise ControllerFileError(f"{_where(source, f'{sec} den_z')}[0] (the coefficient of z^0) must "
                                              f"not be 0; got {den.tolist()!r}")
                tf = DiscreteTF(num, den)
                return AxisLaw(None, None, tuple(tf.num_z.tolist()), tuple(tf.den_z.tolist()))
            if not np.any(den):
                raise ControllerFileError(f"{_where(source, f'{sec} den')} must not be all zeros")
            if not np.any(num):
                raise ControllerFileError(f"{_where(source, f'{sec} num')} must not be all zeros")
            m = need_method(f"{sec} num/den")
        elif kind == "pid":
            vals = {k: _number(source, f"{sec} {k}", table[k]) for k in _AXIS_KEYS[kind] if k in table}
            if "kp" not in vals:
                raise ControllerFileError(f"{_where(source, f'{sec} kp')} is missing; expected kp (V per "
                                          f"error unit), and optionally ki, kd, derivative_filter_s")
            num, den = pid_tf(vals["kp"], vals.get("ki", 0.0), vals.get("kd", 0.0), vals.get("derivative_filter_s"))
            gains = tuple(vals.items())
            m = need_method(f"kind = {kind!r}")
        else:
            vals = {k: _number(source, f"{sec} {k}", table[k]) for k in _AXIS_KEYS[kind] if k in table}
            for k in ("gain", "zero_hz", "pole_hz"):
                if k not in vals:
                    raise ControllerFileError(f"{_where(source, f'{sec} {k}')} is missing; expected gain (V per error "
                                              f"unit), zero_hz, pole_hz and optionally integral_hz")
            for k in ("zero_hz", "pole_hz", "integral_hz"):
                if vals.get(k, 0.0) >= 0.5 / T:
                    raise ControllerFileError(f"{_where(source, f'{sec} {k}')} = {vals[k]:g} Hz is not below the "
                                              f"Nyquist frequency {0.5 / T:g} Hz of sample_time_s = {T:g} s")
            num, den = lead_lag_integral_tf(vals["gain"], vals["zero_hz"], vals["pole_hz"], vals.get("integral_hz", 0.0))
            gains = tuple(vals.items())
            m = need_method(f"kind = {kind!r}")
        tf = discretise(num, den, T, m)
    except ControllerError as exc:
        raise ControllerFileError(f"{_where(source, sec)}: {exc}") from None
    return AxisLaw(tuple(np.asarray(num, float).tolist()), tuple(np.asarray(den, float).tolist()),
                   tuple(tf.num_z.tolist()), tuple(tf.den_z.tolist()), gains)


def controller_from_dict(data: Mapping[str, Any], source: str = "<controller>"):
    """A :class:`ControllerFile` (a contouring kind: a ContouringController) from a parsed TOML mapping
    (``{"controller": {...}}``); ``source`` names it in messages."""
    if set(data) != {"controller"}:
        extra = sorted(set(data) - {"controller"})
        what = f"has the section [{extra[0]}]" if extra else "has no [controller] section"
        raise ControllerFileError(f"controller file {source!r} {what}; expected one [controller] section with "
                                  f"[controller.x] and [controller.y]")
    c = data["controller"]
    if not isinstance(c, Mapping):
        raise ControllerFileError(f"{_where(source, '[controller]')} must be a table")
    if c.get("kind") in CONTOURING_KINDS:
        return _contouring(c, source)
    unknown = sorted(set(c) - set(_TOP_KEYS))
    if unknown:
        raise ControllerFileError(f"{_where(source, f'[controller] {unknown[0]}')} is not a key of the controller file; "
                                  f"expected some of {', '.join(_TOP_KEYS)}")
    for key in ("kind", "sample_time_s", "error_unit"):
        if key not in c:
            raise ControllerFileError(f"{_where(source, f'[controller] {key}')} is missing; expected kind, "
                                      f"sample_time_s and error_unit")
    kind = _choice(source, "[controller] kind", c["kind"], CONTROLLER_KINDS)
    T = _number(source, "[controller] sample_time_s", c["sample_time_s"])
    if not 1e-6 <= T <= 1.0:
        raise ControllerFileError(f"{_where(source, '[controller] sample_time_s')} must be between 1e-06 and 1 s; got {T!r}")
    unit = _choice(source, "[controller] error_unit", c["error_unit"], ERROR_UNITS)
    method = None
    if "discretise" in c:
        method = _choice(source, "[controller] discretise", c["discretise"], DISCRETISATIONS)
    name = _name(c, source)
    x = _axis(source, c.get("x"), "x", kind, T, method)
    y = _axis(source, c["y"], "y", kind, T, method) if "y" in c else None  # a table of one axis has no Y law
    uses_continuous = x.num_s is not None or (y is not None and y.num_s is not None)
    return ControllerFile(name=name, kind=kind, sample_time_s=T, error_unit=unit,
                          discretise=method if uses_continuous else None, x=x, y=y, source=source)


def _name(c: Mapping[str, Any], source: str) -> str:
    name = c.get("name", Path(source).stem)
    if not isinstance(name, str) or not name.strip() or len(name) > 80:
        raise ControllerFileError(f"{_where(source, '[controller] name')} must be a text of 1 to 80 characters; got {name!r}")
    return name


def _zpetc_law(spec: ZpetcSpec, source: str) -> ZpetcLaw:
    """The base loop of a ``zpetc`` file: a state-feedback design of the paper's model, or a file's ``[design] K, N``."""
    if spec.base in STATE_FEEDBACK_NAMES:
        A, B, C, _ = paper_model()
        d = design(A, B, C, servo_period_s=spec.sample_time_s).state_feedback(spec.base)
        return ZpetcLaw(spec.base, d.K_d, d.N_d, spec.sample_time_s, spec.preview_steps)
    path = Path(source).parent / spec.base
    data = read_toml(path, what="state-feedback design file", error=ControllerFileError)
    table = data.get("design")
    if not isinstance(table, Mapping) or "K" not in table or "N" not in table:
        raise ControllerFileError(f"{_where(source, '[controller] base')} = {spec.base!r}: expected one of "
                                  f"{', '.join(STATE_FEEDBACK_NAMES)} or a file with [design] K (2x4) and N (2x2), "
                                  f"discrete at sample_time_s")
    return ZpetcLaw(str(path), table["K"], table["N"], spec.sample_time_s, spec.preview_steps)


def _contouring(c: Mapping[str, Any], source: str):
    """A controller file of a contouring kind (``pid-ff``, ``ccc``, ``zpetc``): its law by name."""
    name = _name(c, source)
    try:
        law = law_from_table(c, f"controller file {source!r}:")
        if isinstance(law, ZpetcSpec):
            law = _zpetc_law(law, source)
    except ControllerError as exc:
        raise ControllerFileError(str(exc)) from None
    return law_controller(name, law, source=source)


def _linuxcnc(path: Path):
    """A LinuxCNC INI (and the HAL file its [HAL] HALFILE names, when it is beside it): its pid loops."""
    text = read_input_text(path, what="LinuxCNC INI file", expected="[EMCMOT] and [JOINT_n] sections",
                           error=ControllerFileError)
    try:
        ini = parse_ini(text, str(path))
        hal_name = ini.get("HAL", {}).get("HALFILE", [None])[0]
        hal_path = path.parent / hal_name if hal_name else None
        hal = (read_input_text(hal_path, what="HAL file", expected="HAL commands", error=ControllerFileError)
               if hal_path is not None and hal_path.is_file() else None)
        cfg = read_linuxcnc(text, hal, source=str(path), hal_source=str(hal_path))
        name = ini.get("EMC", {}).get("MACHINE", [path.stem])[0]
    except ControllerError as exc:
        raise ControllerFileError(f"LinuxCNC file {str(path)!r}: {exc}") from None
    return law_controller(name, cfg.law, max_output_v=cfg.max_output_v, source=str(path))


def _trio(path: Path):
    """A TrioBASIC block setting the MC206X's servo loops."""
    text = read_input_text(path, what="TrioBASIC file", expected="SERVO_PERIOD, BASE(n) and the axis gains",
                           error=ControllerFileError)
    try:
        law = read_trio(text, source=str(path))
    except ControllerError as exc:
        raise ControllerFileError(f"TrioBASIC file {str(path)!r}: {exc}") from None
    return law_controller(path.stem, law, source=str(path))


CONTROLLER = Kind(f"a twin.Controller, a controller file (read, or its .toml, .ini or .bas path) or a controller's "
                  f"name ({', '.join(ALL_CONTROLLERS)})",
                  lambda v: isinstance(v, (Controller, ControllerFile, ContouringController, str, os.PathLike)))
"""The kind of a ``controller=`` argument: the forms :func:`resolve_controller` takes (a name is checked there)."""
DESIGN = optional(instance(Design, what="a twin.Design (twin.design(model, machine=machine) makes one)"))
"""The kind of a ``design=`` argument."""


@accepts(path=PATH)
def load_controller_file(path: str | Path):
    """Read a controller file: TOML (module docstring), a LinuxCNC INI (``.ini``) or a TrioBASIC block (``.bas``).

    ctrl = load_controller_file("examples/controllers/lab_lead_lag.toml")

    A TOML of kind transfer-function, pid or lead-lag-integral gives a
    :class:`ControllerFile`; one of kind pid-ff, ccc or zpetc, an INI or a
    TrioBASIC block gives a :class:`twin.loop.contouring.ContouringController`
    (:mod:`controllers.export` reads the last two). Every refusal is one
    :class:`ControllerFileError`.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".ini":
        return _linuxcnc(p)
    if suffix == ".bas":
        return _trio(p)
    data = read_toml(path, what="controller file", error=ControllerFileError)
    return controller_from_dict(data, source=str(path))


@accepts(controller=CONTROLLER, machine=MACHINE, design=DESIGN)
def resolve_controller(controller: Any, machine, design=None):
    """A controller from any of the forms the API takes: a :class:`Controller`, a controller file (read or a path
    to one), or a registry name (designed from ``design``, else from the machine's own model)."""
    if isinstance(controller, (Controller, ControllerFile, ContouringController)):
        return controller
    if isinstance(controller, str) and controller in ALL_CONTROLLERS:
        return (design or Design.of(None, machine.params)).controller(controller)
    if isinstance(controller, (str, Path)) and Path(controller).suffix.lower() in CONTROLLER_FILE_SUFFIXES:
        return load_controller_file(controller)
    if isinstance(controller, str):
        check_controller(controller)  # an unknown name: the registry's own sentence
    raise TwinError(f"controller must be a twin.Controller, a controller file (read, or a .toml, .ini or .bas path) "
                    f"or one of {', '.join(ALL_CONTROLLERS)}; got {type(controller).__name__} {controller!r:.60}")
