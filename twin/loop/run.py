"""One closed-loop run of a controller on a machine along a path, and its result.

result = run(machine, design.controller("pole-placement"), circle(radius_mm=10))
result.metrics.fit_percent.x, result.to_dict(), result.text()
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twin.errors import SimulationError, TwinError, arg
from twin.io import check_output_path
from twin.loop.budget import check_sim_time, how_many
from twin.loop.closedloop import run_closed_loop
from twin.loop.recording import write_recording
from twin.loop.registry import (
    Controller,
    Design,
    LoopStability,
    check_controller,
    friction_ff_v,
    loop_stability,
)
from twin.loop.results import EdgeResult, RunMetrics, run_summary
from twin.machine.machine import Machine
from twin.paths.spec import PathSpec

__all__ = ["RunResult", "default_run_rrd_name", "run"]


@dataclass(frozen=True, eq=False)
class RunResult(EdgeResult):
    """One closed-loop run on the twin: the trajectory, its metrics and the loop's stability.

    Attributes
    ----------
    trajectory : twin.loop.closedloop.Trajectory
        Everything sampled at the servo ticks (SI; ``xy_mm`` for the edge).
    metrics : RunMetrics
        Fit %, tracking and contour errors, circle test or step metrics.
    stability : LoopStability
        The closed-loop poles of the loop on the twin's linear model.
    machine : Machine
    friction_compensation : bool
    """

    trajectory: Any
    metrics: RunMetrics
    stability: LoopStability
    machine: Machine = field(repr=False)
    friction_compensation: bool = False

    @property
    def reference(self):
        """The sampled reference (:class:`twin.paths.Reference`)."""
        return self.trajectory.path

    @property
    def warning(self) -> str | None:
        """What makes this run's numbers suspect (an unstable loop, a saturated command), or None."""
        notes = [] if self.stability.stable else [self.stability.text()]
        if self.metrics.warning is not None:
            notes.append(self.metrics.warning)
        return "; ".join(notes) or None

    def to_dict(self) -> dict[str, Any]:
        """The run as ``twin run --json`` prints it (mm at the edge)."""
        out = run_summary(self.reference, self.trajectory, self.metrics)
        out.pop("warning", None)
        if self.warning is not None:
            out["warning"] = self.warning
        out["stability"] = self.stability.to_dict()
        out["friction_compensation"] = self.friction_compensation
        return out

    def save_rrd(self, path: str | Path, *, force: bool = False) -> Path:
        """Write the run to a Rerun recording (refused if ``path`` exists, unless ``force``)."""

        out = check_output_path(path, force=force, what="recording")
        ref = self.reference
        return write_recording(out, [self.trajectory], title=f"{self.trajectory.controller} on a {ref.kind} of "
                               f"{ref.size_m * 1e3:g} mm", params=self.machine.params,
                               metrics={self.trajectory.controller: self.to_dict()})

    def text(self) -> str:
        """The run in a few lines for the terminal (``twin run``)."""
        ref, m = self.reference, self.metrics

        def pct(v):
            return "n/a" if v is None else f"{v:.2f} %"

        rms_um = m.rms_error_m.scaled(1e6)
        # A carriage left at its start is "on" the path: its contour error is withheld, not printed as 0.
        contour = ("contour error withheld (does not follow)" if m.follows is False else
                   f"max contour error {m.max_contour_error_m * 1e6:.1f} um")
        lines = [
            f"{self.trajectory.controller} on a {'logged reference' if ref.kind == 'logged' else ref.kind} of "
            f"{ref.size_m * 1e3:g} mm at {ref.feed_m_s * 1e3:g} mm/s "
            f"({ref.duration_s:.2f} s simulated)",
            f"fit X {pct(m.fit_percent.x)}, fit Y {pct(m.fit_percent.y)}",
            f"RMS error X {rms_um.x:.1f} um, Y {rms_um.y:.1f} um; {contour}; peak command {m.max_command_v:.2f} V",
        ]
        return "\n".join(lines + ([self.warning] if self.warning else []))

    def table_rows(self) -> list[dict[str, Any]]:
        """One row per servo tick (edge units): time, reference and tool positions, tracking errors, commands."""
        tr = self.trajectory
        ref, xy, u = tr.ref_xy_m * 1e3, tr.xy_m * 1e3, tr.u_v
        err = (tr.xy_m - tr.ref_xy_m) * 1e6
        return [{"t_s": float(t), "ref_x_mm": float(r[0]), "ref_y_mm": float(r[1]), "x_mm": float(p[0]),
                 "y_mm": float(p[1]), "error_x_um": float(e[0]), "error_y_um": float(e[1]), "u_x_v": float(c[0]),
                 "u_y_v": float(c[1])} for t, r, p, e, c in zip(tr.t_s, ref, xy, err, u)]

    def default_rrd_name(self) -> str:
        """The recording's default file name, ``run_<controller>_<path>_<size>mm.rrd``."""
        return default_run_rrd_name(self.trajectory.controller, self.reference.kind, self.reference.size_m * 1e3)


def default_run_rrd_name(controller: str, kind: str, size_mm: float) -> str:
    """Default recording name of a run (``twin run`` writes it into ``logs/``)."""
    return f"run_{controller}_{kind}_{size_mm:g}mm.rrd"


def run(machine: Machine, controller: Controller | str, path, *, design: Design | None = None,
        seed: int = 0, friction_comp: bool = False, allow_unstable: bool = False,
        twin=None, max_sim_hours: float | None = None) -> RunResult:
    """One closed-loop run of ``controller`` on ``machine`` along ``path``.

    result = run(machine, design.controller("pole-placement"), circle(radius_mm=10))

    Parameters
    ----------
    machine : Machine
    controller : Controller or str
        A controller of a :class:`twin.loop.registry.Design`, or a name (then
        designed from the paper's model for this machine, or from ``design``).
    path : PathSpec or twin.paths.Reference
        :func:`circle`, :func:`square`, :func:`step` (mm at the edge), or a
        reference already sampled for this machine.
    seed : int
        Encoder-noise seed (same seed, same run, bit for bit).
    friction_comp : bool
        Add the model-based Coulomb feed-forward.
    allow_unstable : bool
        Run a loop that is unstable on the twin instead of refusing it (the
        result's ``stability`` and ``warning`` report it).
    twin : twin.machine.sim.Twin, optional
        A twin of the same machine to reuse.
    max_sim_hours : float, optional
        The cap on the run's simulated time, h (:func:`twin.loop.budget.check_sim_time`).

    Raises
    ------
    TwinError
        For a path outside the travel, an unknown controller, an unstable
        loop (without ``allow_unstable``); :class:`twin.errors.SimulationError`
        when the simulation diverges.
    """
    if isinstance(controller, str):
        check_controller(controller)
        controller = (design or Design.of(None, machine.params)).controller(controller)
    params = machine.params
    reference = path.build(params) if isinstance(path, PathSpec) else path
    check_sim_time(reference.duration_s, how_many(1, "run", reference.duration_s), max_sim_hours=max_sim_hours)
    stability = loop_stability(params, controller)
    if not stability.stable and not allow_unstable:
        raise TwinError(stability.text() + f"; pass {arg('allow_unstable=True', '--allow-unstable')} to run it anyway")
    ff = friction_ff_v(params) if friction_comp else (0.0, 0.0)
    try:
        traj = run_closed_loop(params, controller.runtime(params, friction_ff_v=ff), reference, name=controller.name,
                               seed=seed, twin=twin)
    except SimulationError as exc:
        if stability.stable:
            raise
        raise SimulationError(f"{exc} ({stability.text()})") from None
    return RunResult(trajectory=traj, metrics=RunMetrics.of(reference, traj), stability=stability, machine=machine,
                     friction_compensation=friction_comp)
