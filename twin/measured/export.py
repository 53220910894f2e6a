"""``twin export``: a controller of the twin written for the controller that runs the machine (LinuxCNC, MC206X).

result = export_controller(controller, params, "linuxcnc", "machine.ini")   # machine.ini and machine.hal
result = export_controller(controller, params, "mc206x", "axes.bas")

The laws and the files are :mod:`controllers.export`'s; here the twin's
controllers become laws (:func:`law_of`), the machine its facts
(:func:`machine_facts`: leads, encoders, the drives' top speeds, the
planner's acceleration, travel), and the files are written once every check
has passed. ``--controller-file`` reads both formats back
(:func:`twin.measured.load_controller_file`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers.contouring.laws import PidFFLaw
from controllers.contouring.pidff import AxisPidFF
from controllers.errors import ControllerError
from controllers.export import (
    FORMATS,
    AxisFacts,
    MachineFacts,
    linuxcnc_law,
    mc206x_gains,
)
from controllers.export.linuxcnc import write_linuxcnc
from controllers.export.trio import write_trio
from twin.errors import FLAG, PATH, TEXT, TwinError, accepts, arg, choice, instance
from twin.gcode.limits import DEFAULT_ACCEL_M_S2, drive_limits
from twin.io import Planned, check_distinct, check_output_path, write_text_atomic
from twin.loop.contouring import ContouringController
from twin.machine.params import GantryParams

__all__ = ["ExportRefused", "ExportResult", "export_controller", "law_of", "machine_facts"]


class ExportRefused(TwinError):
    """A controller the target cannot hold, or an export that cannot be written."""


def machine_facts(params, *, accel_m_s2: float = DEFAULT_ACCEL_M_S2, source: str = "the twin") -> MachineFacts:
    """The machine as a controller's configuration states it (:class:`controllers.export.MachineFacts`)."""
    speed, drive_accel = drive_limits(params)
    axes = []
    for i, ax in enumerate(params.axes):
        a = params.axis(ax)
        axes.append(AxisFacts(m_per_rad=a.m_per_rad, counts_per_rev=a.encoder_counts_per_rev,
                              max_velocity_m_s=speed[i], max_accel_m_s2=min(accel_m_s2, drive_accel[i]),
                              travel_m=(a.travel_min_m, a.travel_max_m)))
    return MachineFacts(x=axes[0], y=axes[1] if len(axes) > 1 else None, servo_period_s=params.sim.servo_period_s,
                        command_limit_v=params.drive.command_limit_v, source=source)


def law_of(controller) -> Any:
    """The law an export writes of ``controller`` (a registry controller, a contouring one, a controller file)."""
    if isinstance(controller, ContouringController):
        return controller.law
    if getattr(controller, "servo", None) is not None:
        return controller.servo
    if getattr(controller, "state_feedback", None) is not None:
        return controller.state_feedback
    kind = getattr(controller, "kind", None)
    if kind == "pid":  # a controller file's PID: kp, ki, kd and its derivative filter, per axis
        axes = [AxisPidFF(**dict(law.gains)) if law is not None else AxisPidFF() for law in (controller.x, controller.y)]
        return PidFFLaw(axes[0], axes[1], controller.error_unit, controller.sample_time_s)
    raise ExportRefused(f"{getattr(controller, 'name', controller)!r} ({kind or type(controller).__name__}) cannot be "
                        f"exported: LinuxCNC's pid and the MC206X hold a PID per axis; lost: the whole law (export a "
                        f"pid, pid-ff or servo loop)")


@dataclass(frozen=True)
class ExportResult:
    """The files ``twin export`` wrote and what the target does not hold.

    Attributes
    ----------
    format : {"linuxcnc", "mc206x"}
    controller : str
    files : tuple of Path
        The INI and the HAL file, or the TrioBASIC block.
    not_held : tuple of str
        What of the law the target cannot hold (also comment lines of the files).
    """

    format: str
    controller: str
    files: tuple
    not_held: tuple = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {"format": self.format, "controller": self.controller, "files": [str(f) for f in self.files],
                "not_held": list(self.not_held)}

    def text(self) -> str:
        lines = [f"{self.controller} exported for {self.format}: " + ", ".join(str(f) for f in self.files)]
        lines += [f"not held: {n}" for n in self.not_held]
        return "\n".join(lines)


@accepts(params=instance(GantryParams, what="a twin.GantryParams (machine.params)"), fmt=choice(*FORMATS), out=PATH,
         force=FLAG, source=TEXT)
def export_controller(controller, params, fmt: str, out: str | Path, *, force: bool = False,
                      source: str = "the twin") -> ExportResult:
    """Write ``controller`` for the target ``fmt`` at ``out`` (refused in one sentence before any file is written).

    result = export_controller(design.controller("pid-ff"), params, "linuxcnc", "machine.ini")
    """
    if fmt not in FORMATS:
        raise ExportRefused(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    name = getattr(controller, "name", "controller")
    facts = machine_facts(params, source=source)
    law = law_of(controller)
    out = Path(out)
    try:
        if fmt == "linuxcnc":
            pid, notes = linuxcnc_law(law, facts)
            if abs(pid.sample_time_s - facts.servo_period_s) > 1e-9 * facts.servo_period_s:
                raise ExportRefused(f"{name} holds at {pid.sample_time_s:g} s; the machine's servo period is "
                                    f"{facts.servo_period_s:g} s")
            hal = out.with_suffix(".hal")
            ini_text, hal_text = write_linuxcnc(pid, facts, name=name, hal_file=hal.name, notes=notes)
            texts = {out: ini_text, hal: hal_text}
        else:
            gains, notes = mc206x_gains(law, facts)
            texts = {out: write_trio(gains, facts, name=name, notes=notes)}
    except ControllerError as exc:
        raise ExportRefused(str(exc)) from None
    paths = [check_output_path(p, force=force, what=f"{fmt} file") for p in texts]
    check_distinct([Planned(p, f"{fmt} {p.suffix.lstrip('.').upper()} file", arg("out"), given=(p == out))
                    for p in paths])
    for p, text in zip(paths, texts.values()):
        write_text_atomic(p, text)
    return ExportResult(format=fmt, controller=name, files=tuple(paths), not_held=tuple(notes))
