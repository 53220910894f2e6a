"""Part programs on the twin: place a program on the table, plan it, run it in the closed loop.

plan = twin.gcode.plan_file("part.ngc", params, PlannerConfig(kind="scurve"), origin_xy_m=(0.0, 0.0))
run = twin.gcode.run_plan(params, designs.controller("pole-placement"), plan)
run.to_dict()["max_contour_error_mm"]

The contour error of a run is measured against the *programmed* geometry
(lines and arcs as written, not the planner's blends), within
:data:`twin.paths.geometry.CONTOUR_WINDOW_M` of arc length of where the reference
is, and attributed to the block whose geometry is nearest. The program's
max and RMS are over the feed moves (G1, G2, G3): a rapid does not cut.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from twin.errors import TwinError
from twin.gcode.parser import Program, parse_program, read_program
from twin.gcode.planner import Plan, PlannerConfig, plan_program, planner_dict
from twin.gcode.profile import KINDS
from twin.loop.results import EdgeResult, run_summary
from twin.machine.machine import Machine
from twin.paths.geometry import contour_error


def place(program: Program, origin_xy_m: Sequence[float]) -> Program:
    """The program moved so that its zero is at ``origin_xy_m`` on the table (m)."""
    o = np.asarray(origin_xy_m, dtype=float)
    moved = tuple(replace(b, start_m=b.start_m + o, end_m=b.end_m + o,
                          center_m=None if b.center_m is None else b.center_m + o) for b in program.blocks)
    return replace(program, blocks=moved, start_xy_m=program.start_xy_m + o)


def _check_origin(origin_xy_m) -> np.ndarray:
    o = np.asarray(origin_xy_m, dtype=float)
    if o.shape != (2,) or not np.all(np.isfinite(o)):
        raise TwinError(f"the program origin must be a finite pair (x, y) in mm; got {np.asarray(origin_xy_m).tolist()!r}")
    return o


def load_program(source, *, origin_xy_m: Sequence[float] = (0.0, 0.0), start_xy_m: Sequence[float] = (0.0, 0.0),
                 text: str | None = None, homes_xy_m=None) -> Program:
    """Read a program (a file, or ``text`` named ``source``) and place it on the table.

    program = load_program("part.ngc", origin_xy_m=(0.01, 0.0))

    Parameters
    ----------
    source : path-like or str
        The file (or, with ``text``, the name used in messages).
    origin_xy_m : (2,) array_like
        Where the program's zero is on the table, m (default the table's home).
    start_xy_m : (2,) array_like
        Where the carriage is when the program starts, table coordinates, m.
    text : str, optional
        The program itself instead of reading ``source``.
    homes_xy_m : mapping, optional
        ``{"G28": (x, y), "G30": (x, y)}``, table coordinates, m: where G28
        and G30 go (default the table's home, the origin).

    Returns
    -------
    Program
        Blocks in table coordinates, m.
    """
    o = _check_origin(origin_xy_m)
    start = np.asarray(start_xy_m, dtype=float) - o
    homes = {g: np.asarray((homes_xy_m or {}).get(g, (0.0, 0.0)), dtype=float) - o for g in ("G28", "G30")}
    prog = parse_program(text, source=str(source), start_xy_m=start, homes_xy_m=homes) if text is not None else \
        read_program(source, start_xy_m=start, homes_xy_m=homes)
    return place(prog, o)


def machine_homes(params) -> dict[str, np.ndarray]:
    """The machine file's G28 and G30 positions (``[machine] home_g28_mm``, ``home_g30_mm``), table coordinates, m."""
    m = params.machine
    return {"G28": np.asarray(m.home_g28_mm, dtype=float) * 1e-3, "G30": np.asarray(m.home_g30_mm, dtype=float) * 1e-3}


def plan_file(source, params, config: PlannerConfig | None = None, *, origin_xy_m: Sequence[float] = (0.0, 0.0),
              text: str | None = None) -> Plan:
    """Read, place and plan a program, refusing one that leaves the travel (see :func:`plan_program`)."""
    program = load_program(source, origin_xy_m=origin_xy_m, text=text, homes_xy_m=machine_homes(params))
    return plan_program(program, params, config)


# --- the closed loop ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BlockError:
    """Contour error of one block: ``line``, ``kind``, ``length_m``, ``max_contour_error_m`` (None: not reached)."""

    line: int
    kind: str
    length_m: float
    max_contour_error_m: float | None

    def to_dict(self) -> dict:
        e = self.max_contour_error_m
        return {"line": self.line, "kind": self.kind, "length_mm": self.length_m * 1e3,
                "max_contour_error_um": None if e is None else e * 1e6}


@dataclass(frozen=True, eq=False)
class ProgramRun(EdgeResult):
    """A part program run on the twin.

    Attributes
    ----------
    plan : Plan
    trajectory : Trajectory
        The closed-loop run.
    contour_error_m : (N,) ndarray
        Distance of the tool to the programmed geometry at each tick, m.
    block_of_sample : (N,) ndarray of int
        Index of the program block each tick's contour error is attributed to.
    blocks : tuple of BlockError
    max_contour_error_m, rms_contour_error_m : float
        Over the feed moves (G1/G2/G3), m.
    summary : dict
        The run's closed-loop metrics at the edge (:func:`twin.loop.results.run_summary`).
    """

    plan: Plan
    trajectory: Any = field(repr=False)
    contour_error_m: np.ndarray = field(repr=False)
    block_of_sample: np.ndarray = field(repr=False)
    blocks: tuple
    max_contour_error_m: float
    rms_contour_error_m: float
    summary: dict = field(repr=False)

    @property
    def worst_block(self) -> BlockError | None:
        """The feed block with the largest contour error."""
        feed = [b for b in self.blocks if b.kind in ("G1", "G2", "G3") and b.max_contour_error_m is not None]
        return max(feed, key=lambda b: b.max_contour_error_m) if feed else None

    def to_dict(self) -> dict:
        xy = self.trajectory.xy_m[-1]
        out = dict(self.summary)
        out.update({
            "program": self.plan.program.source,
            "cycle_time_s": self.plan.cycle_time_s,
            "path_length_mm": self.plan.path_length_m * 1e3,
            "end_position_mm": {"x": float(xy[0] * 1e3), "y": float(xy[1] * 1e3)},
            "max_contour_error_mm": self.max_contour_error_m * 1e3,
            "rms_contour_error_mm": self.rms_contour_error_m * 1e3,
            "planner": planner_dict(self.plan.config, self.plan.limits),
            "clamped_feeds": self.plan.to_dict()["clamped_feeds"],
            "worst_block": None if self.worst_block is None else self.worst_block.to_dict(),
            "blocks": [b.to_dict() for b in self.blocks],
        })
        return out

    def text(self) -> str:
        """What ``twin run --gcode`` prints about the run (the CLI adds its files)."""
        d = self.to_dict()
        fit = d.get("fit_percent", {})
        pct = lambda v: "n/a" if v is None else f"{v:.2f} %"  # noqa: E731
        lines = program_text(d, f"{d.get('controller', 'the controller')} on {self.plan.program.source} "
                                f"({self.plan.reference.duration_s:.2f} s simulated)")
        lines.append(f"fit X {pct(fit.get('x'))}, fit Y {pct(fit.get('y'))}; peak command {d['max_command_v']:.2f} V")
        return "\n".join(lines + ([d["warning"]] if d.get("warning") else []))

    def table_rows(self) -> list[dict]:
        """One row per block: its line, kind, length and contour error on the twin."""
        return [b.to_dict() for b in self.blocks]


def program_errors(plan: Plan, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple, float, float]:
    """Contour errors of tool positions on the plan's time grid against the programmed geometry.

    ce, block_of_sample, blocks, max_m, rms_m = program_errors(plan, trajectory.xy_m)
    """
    ref = plan.reference
    geometry = ref.geometry
    near = contour_error(geometry, xy_m, s_ref_m=ref.s_m)
    # Geometry segment -> program block (blocks without geometry, dwells and null moves, have none).
    seg_block = np.array([k for k, b in enumerate(plan.program.blocks) if b.segment is not None])
    block_of_sample = seg_block[near.segment]
    moving = (ref.t_s >= ref.move_start_s) & (ref.t_s <= ref.move_end_s)
    kinds = np.array([b.kind for b in plan.program.blocks])
    feed = moving & np.isin(kinds[block_of_sample], ("G1", "G2", "G3"))
    per = np.full(len(plan.program.blocks), -np.inf)
    np.maximum.at(per, block_of_sample[moving], near.distance_m[moving])
    blocks = tuple(BlockError(b.line, b.kind, b.length_m, None if per[k] == -np.inf else float(per[k]))
                   for k, b in enumerate(plan.program.blocks))
    e = near.distance_m[feed] if np.any(feed) else near.distance_m[moving]
    return near.distance_m, block_of_sample, blocks, float(e.max()), float(math.sqrt(np.mean(e**2)))


def program_run(plan: Plan, trajectory, summary: dict) -> ProgramRun:
    """A :class:`ProgramRun` from a closed-loop trajectory on ``plan.reference`` and its summary."""
    ce, blk, blocks, mx, rms = program_errors(plan, trajectory.xy_m)
    return ProgramRun(plan=plan, trajectory=trajectory, contour_error_m=ce, block_of_sample=blk, blocks=blocks,
                      max_contour_error_m=mx, rms_contour_error_m=rms, summary=summary)


def run_plan(params, controller, plan: Plan, *, seed: int = 0, friction_comp: bool = False, twin=None) -> ProgramRun:
    """Run a planned program in the closed loop with ``controller``.

    run = run_plan(params, designs.controller("pole-placement"), plan, seed=0)

    ``controller`` is a :class:`twin.loop.registry.Controller` or a controller
    file; the loop is refused if it is unstable on the twin.
    """
    from twin.loop.run import run

    result = run(Machine(params), controller, plan.reference, seed=seed,
                 friction_comp=friction_comp, twin=twin)
    return program_run(plan, result.trajectory, run_summary(plan.reference, result.trajectory, result.metrics))


@dataclass(frozen=True, eq=False)
class PlanReport(EdgeResult):
    """A plan and how far its reference strays from the programmed path (no physics).

    ``blocks`` holds the planner's own contour error per block (its blends
    within G64 P, merges within Q), ``max/rms_contour_error_m`` over the feed moves.
    """

    plan: Plan
    blocks: tuple
    max_contour_error_m: float
    rms_contour_error_m: float

    def to_dict(self) -> dict:
        out = self.plan.to_dict()
        out.update({"max_contour_error_mm": self.max_contour_error_m * 1e3,
                    "rms_contour_error_mm": self.rms_contour_error_m * 1e3,
                    "blocks": [b.to_dict() for b in self.blocks]})
        return out

    def text(self) -> str:
        """What ``twin plan`` prints."""
        return "\n".join(program_text(self.to_dict(), f"{self.plan.program.source} planned (no physics; contour error "
                                                        f"of the planned reference against the program)"))

    def table_rows(self) -> list[dict]:
        """One row per block: its line, kind, length and contour error."""
        return [b.to_dict() for b in self.blocks]


def program_text(d: dict, title: str) -> list[str]:
    """The lines ``twin plan`` and ``twin run --gcode`` print about a program, from its ``to_dict()``."""
    pl = d["planner"]
    worst = max((b for b in d["blocks"] if b["kind"] in ("G1", "G2", "G3") and b["max_contour_error_um"] is not None),
                key=lambda b: b["max_contour_error_um"], default=None)
    out = [
        title,
        f"planner {pl['kind']}: {pl['accel_mm_s2']:g} mm/s^2, {pl['jerk_mm_s3']:g} mm/s^3, tolerance "
        f"{pl['tolerance_mm']:g} mm, look-ahead {pl['lookahead']}; top speed X {pl['max_feed_mm_s']['x']:.1f}, "
        f"Y {pl['max_feed_mm_s']['y']:.1f} mm/s",
        f"cycle time {d['cycle_time_s']:.3f} s, path {d['path_length_mm']:.1f} mm, {len(d['blocks'])} blocks, "
        f"end at ({d['end_position_mm']['x']:.3f}, {d['end_position_mm']['y']:.3f}) mm",
        f"contour error max {d['max_contour_error_mm'] * 1e3:.1f} um, RMS {d['rms_contour_error_mm'] * 1e3:.1f} um"
        + (f"; worst block line {worst['line']} ({worst['kind']}, {worst['max_contour_error_um']:.1f} um)" if worst else ""),
    ]
    for c in d.get("clamped_feeds", []):
        out.append(f"line {c['line']}: feed {c['feed_mm_s']:g} mm/s clamped to the machine's {c['clamped_to_mm_s']:.1f} mm/s")
    return out


def plan_report(plan: Plan) -> PlanReport:
    """The plan's reference measured against its programmed geometry."""
    _, _, blocks, mx, rms = program_errors(plan, plan.reference.xy_m)
    return PlanReport(plan=plan, blocks=blocks, max_contour_error_m=mx, rms_contour_error_m=rms)


# --- a program as a path of the sweep ---------------------------------------------------------

SWEEP_PREFIX = "gcode:"


def sweep_path_name(file, planner: str = "trapezoid") -> str:
    """The sweep's name of a program path: ``gcode:<planner>:<file>`` (a grid value like "circle")."""

    if planner not in KINDS:
        raise TwinError(f"unknown planner {planner!r}; expected one of {', '.join(KINDS)}")
    return f"{SWEEP_PREFIX}{planner}:{file}"


def is_sweep_program(name: str) -> bool:
    return isinstance(name, str) and name.startswith(SWEEP_PREFIX)


def sweep_program_files(names) -> list[tuple[str, str]]:
    """The part programs among a study's path names, as ``("program", file)`` pairs (for its id, by content)."""
    return [("program", n[len(SWEEP_PREFIX):].partition(":")[2]) for n in names if is_sweep_program(n)]


def sweep_program_path(name: str, params, accel_mm_s2: float):
    """The planned reference of a sweep's program path (read, planned at ``accel_mm_s2``, travel checked)."""
    rest = name[len(SWEEP_PREFIX):]
    planner, sep, file = rest.partition(":")
    if not sep or not file:
        raise TwinError(f"a program path is written gcode:<planner>:<file>; got {name!r}")
    sweep_path_name(file, planner)  # checks the planner
    return plan_file(file, params, PlannerConfig(kind=planner, accel_m_s2=accel_mm_s2 * 1e-3)).reference
