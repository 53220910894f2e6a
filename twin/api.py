"""The twin's Python API: a machine, a model, a design, a run, a result.

>>> import twin
>>> machine = twin.Machine.from_toml(None)             # the paper's machine (or a TOML file)
>>> design = twin.design(machine.requested_model(), machine=machine)
>>> result = twin.run(machine, design.controller("pole-placement"), twin.circle(radius_mm=10, feed_mm_s=30))
>>> round(result.metrics.fit_percent.x) > 90
True

Lengths are mm at this edge (path sizes, feeds, ``trajectory.xy_mm``) and SI
inside (``params``, ``Reference``, ``metrics``); commands are volts. Each
name lives on its floor (``twin.machine``, ``twin.paths``, ``twin.loop``,
the features); this module gathers them with the few calls that join floors:
identification, design, ballbar tests and part programs.
"""

from __future__ import annotations

import cmath
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from controllers.errors import ControllerError
from twin.errors import (
    FLAG,
    PATH,
    SEED,
    TEXT,
    Kind,
    TwinError,
    accepts,
    choice,
    instance,
    is_real,
    number,
    optional,
    sequence,
    whole,
)
from twin.gcode import Plan, PlannerConfig, plan_file, run_plan
from twin.gcode.profile import KINDS as PLANNERS
from twin.gsa import SensitivityResult, Study, sensitivity
from twin.identification import IdentificationResult, identify_machine
from twin.identification.excitation import KINDS as EXCITATION_KINDS
from twin.iso230 import ballbar_test
from twin.loop.registry import (
    CONTROLLERS,
    Controller,
    Design,
    LoopStability,
)
from twin.loop.results import XY, RunMetrics
from twin.loop.run import RunResult, default_run_rrd_name
from twin.loop.run import run as _run
from twin.machine.machine import MACHINE, MODEL, LinearModel, Machine
from twin.machine.params import GantryParams
from twin.measured import (
    calibrate,
    compare,
    load_controller_file,
    read_log,
)
from twin.measured.controller_file import CONTROLLER, DESIGN, resolve_controller
from twin.paper.table1 import Reproduction, reproduce
from twin.paths import Reference
from twin.paths.spec import (
    DEFAULT_ACCEL_MM_S2,
    DEFAULT_FEED_MM_S,
    MAX_PATH_S,
    PathSpec,
    build_path,
    circle,
    path_spec,
    square,
    step,
)
from twin.sweep import friction_sweep

_MACHINE_OPT = optional(MACHINE)
_MM_POS = number(positive=True, unit="mm")
_XY_MM = sequence(number(unit="mm"), n=2, what="a pair of finite numbers (x, y) in mm")
_POLE = Kind("a real or complex number (rad/s)", lambda v: is_real(v) or (isinstance(v, complex) and cmath.isfinite(v)))
_MATRIX = Kind("a square matrix of finite numbers", lambda v: not isinstance(v, (str, bytes)) and _square(v))
_TWIN = optional(Kind("a twin.Twin (its physics, to reuse)", lambda v: hasattr(v, "tick") and hasattr(v, "reset")))
_PATH = Kind("a path (twin.circle, twin.square, twin.step) or a twin.Reference sampled for this machine",
             lambda v: isinstance(v, (PathSpec, Reference)))


def _square(v: Any) -> bool:
    a = np.asarray(v, dtype=float)
    return a.ndim == 2 and a.shape[0] == a.shape[1] and bool(np.all(np.isfinite(a)))


# ------------------------------------------------------------------ model and design


@accepts(machine=MACHINE, seed=SEED, kind=choice(*EXCITATION_KINDS), duration_s=number(unit="s"))
def identify(machine: Machine, *, seed: int = 0, kind: str = "prbs", duration_s: float = 10.0):
    """Identify the coupled model on the twin (excitation, least squares and output error, fresh validation).

    ident = identify(machine, seed=0)

    Returns an :class:`twin.identification.IdentificationResult`: ``.A``, ``.B``,
    ``.C`` (a model :func:`design` takes), ``.K_M``, ``.T_M`` and ``.coupling``
    per axis, ``.fit_percent``, ``.to_dict()`` (the ``twin identify --json`` keys).
    """
    return identify_machine(machine.params, seed=seed, kind=kind, duration_s=duration_s)


@accepts(_closed=True, model=MODEL, machine=_MACHINE_OPT, poles=optional(sequence(_POLE, n=4)), allow_unstable=FLAG,
         seed=SEED, position_weight=optional(number(nonnegative=True)), Q=optional(_MATRIX), R=optional(_MATRIX),
         servo_period_s=optional(number(positive=True)),
         model_source=optional(TEXT))
def design(model=None, *, machine: Machine | None = None, poles: Sequence[complex] | None = None,
           allow_unstable: bool = False, seed: int = 0, **kwargs: Any) -> Design:
    """Every controller of the paper, designed from ``model`` (default: the machine's own, or eq. 17 without one).

    d = design(model, machine=machine)

    ``model`` is anything with ``A``, ``B``, ``C`` (a :class:`LinearModel`,
    an identification result). With ``machine``, the discrete designs are
    made for its servo period and ``servo-baseline`` is tuned on it when
    first used. ``poles`` replaces the pole-placement poles (rad/s), refused
    in the right half-plane unless ``allow_unstable``; further
    keywords (``position_weight``, ``Q``, ``R``) go to
    :func:`controllers.design.design`. Returns a :class:`twin.loop.registry.Design`:
    ``.pole_placement``, ``.lqr_energy``, ``.lqr_modified``, ``.servo``,
    ``.controller(name)``.
    """
    params = machine.params if machine is not None else None
    try:
        return Design.of(model, params, poles=poles, allow_unstable=allow_unstable, seed=seed, **kwargs)
    except ControllerError as exc:  # the designs' own refusals (Q without R, a singular model)
        raise TwinError(f"twin.design: {exc}") from None


@accepts(machine=MACHINE, controller=CONTROLLER, path=_PATH, design=DESIGN, seed=SEED, friction_comp=FLAG,
         allow_unstable=FLAG, twin=_TWIN)
def run(machine: Machine, controller: Any, path, *, design: Design | None = None, seed: int = 0,
        friction_comp: bool = False, allow_unstable: bool = False, twin=None,
        max_sim_hours: float | None = None) -> RunResult:
    """One closed-loop run of ``controller`` on ``machine`` along ``path`` (:func:`twin.loop.run.run`).

    result = run(machine, "pole-placement", circle(radius_mm=10))

    ``controller`` is a :class:`Controller`, a controller file (or its path), or
    a registry name (then designed from ``design``, else from the machine's own
    model); ``path`` a :func:`circle`, :func:`square`, :func:`step` (mm at the
    edge) or a :class:`twin.paths.Reference` sampled for this machine.
    """
    return _run(machine, resolve_controller(controller, machine, design), path, design=design, seed=seed,
                friction_comp=friction_comp, allow_unstable=allow_unstable, twin=twin, max_sim_hours=max_sim_hours)


# ------------------------------------------------------------------ the machine shop


@accepts(machine=MACHINE, controller=CONTROLLER, radius_mm=_MM_POS,
         feeds_mm_s=sequence(number(positive=True, unit="mm/s"), unique=True), center_mm=_XY_MM, friction_comp=FLAG,
         seed=SEED, design=DESIGN)
def ballbar(machine: Machine, controller: Any = "pole-placement", *, radius_mm: float = 50.0,
            feeds_mm_s: Sequence[float] = (10.0,), center_mm: Sequence[float] = (0.0, 0.0),
            friction_comp: bool = False, seed: int = 0, design: Design | None = None,
            max_sim_hours: float | None = None):
    """ISO 230-4 circular tests (CCW and CW with feed-in and overshoot arcs), one per feed, with the diagnosis.

    result = ballbar(machine, "servo-designed", radius_mm=50, feeds_mm_s=(10, 30))

    ``controller`` as for :func:`run`. Returns a :class:`twin.iso230.BallbarResult`:
    ``.tests[i].iso`` (G, G(b), H, F), ``.tests[i].diagnosis`` (backlash,
    spikes, servo mismatch, squareness, scale, cyclic error), ``.to_dict()``
    as ``twin ballbar --json``.
    """
    ctrl = resolve_controller(controller, machine, design)
    return ballbar_test(machine.params, controller=ctrl, radius_m=float(radius_mm) * 1e-3,
                        feeds_m_s=tuple(float(f) * 1e-3 for f in feeds_mm_s),
                        center_xy_m=tuple(float(c) * 1e-3 for c in center_mm),
                        friction_comp=friction_comp, seed=seed, designs=design, max_sim_hours=max_sim_hours)


@accepts(machine=MACHINE, program=PATH, planner=choice(*PLANNERS), origin_mm=_XY_MM,
         accel_mm_s2=optional(number(positive=True, unit="mm/s^2")), jerk_mm_s3=optional(number(positive=True, unit="mm/s^3")),
         tolerance_mm=optional(_MM_POS), lookahead=optional(whole(1, what="pieces")),
         rapid_mm_s=optional(number(positive=True, unit="mm/s")))
def plan(machine: Machine, program: str | Path, *, planner: str = "trapezoid", origin_mm: Sequence[float] = (0.0, 0.0),
         accel_mm_s2: float | None = None, jerk_mm_s3: float | None = None, tolerance_mm: float | None = None,
         lookahead: int | None = None, rapid_mm_s: float | None = None):
    """A G-code part program read, placed at ``origin_mm`` on the table and planned at the servo rate (no physics).

    p = plan(machine, "examples/gcode/pocket.ngc", planner="scurve", accel_mm_s2=2000)

    The planner's limits at the edge, as ``twin plan`` takes them (default the
    planner's: :class:`twin.gcode.PlannerConfig`). Returns a
    :class:`twin.gcode.Plan`; ``.reference`` is what :func:`twin.run` follows,
    ``twin.gcode.plan_report(p)`` its contour error against the program.
    """
    config = {k: float(v) * 1e-3 for k, v in (("accel_mm_s2", accel_mm_s2), ("jerk_mm_s3", jerk_mm_s3),
                                                 ("tolerance_mm", tolerance_mm), ("rapid_mm_s", rapid_mm_s))
              if v is not None}
    si = {"accel_mm_s2": "accel_m_s2", "jerk_mm_s3": "jerk_m_s3", "tolerance_mm": "tolerance_m", "rapid_mm_s": "rapid_m_s"}
    config = {si[k]: v for k, v in config.items()}
    if lookahead is not None:
        config["lookahead"] = int(lookahead)
    return plan_file(program, machine.params, PlannerConfig(kind=planner, **config),
                     origin_xy_m=tuple(float(o) * 1e-3 for o in origin_mm))


@accepts(machine=MACHINE, controller=CONTROLLER, program_plan=instance(Plan, what="a twin.gcode.Plan (twin.plan(machine, "
         "program) makes one)"), design=DESIGN, seed=SEED, friction_comp=FLAG)
def run_program(machine: Machine, controller: Any, program_plan, *, design: Design | None = None, seed: int = 0,
                friction_comp: bool = False):
    """A planned part program in the closed loop, with the contour error of every block against the programmed geometry.

    run = run_program(machine, "pole-placement", plan(machine, "examples/gcode/contour.ngc"))

    ``controller`` as for :func:`run`. Returns a :class:`twin.gcode.ProgramRun`
    (``.blocks``, ``.max_contour_error_mm``, ``.to_dict()`` as ``twin run --gcode --json``).
    """
    ctrl = resolve_controller(controller, machine, design)
    return run_plan(machine.params, ctrl, program_plan, seed=seed, friction_comp=friction_comp)


__all__ = [
    "CONTROLLERS",
    "GantryParams",
    "IdentificationResult",
    "Reproduction",
    "SensitivityResult",
    "Study",
    "calibrate",
    "compare",
    "friction_sweep",
    "load_controller_file",
    "read_log",
    "reproduce",
    "sensitivity",
    "DEFAULT_ACCEL_MM_S2",
    "DEFAULT_FEED_MM_S",
    "MAX_PATH_S",
    "Controller",
    "Design",
    "LinearModel",
    "LoopStability",
    "Machine",
    "PathSpec",
    "RunMetrics",
    "RunResult",
    "XY",
    "ballbar",
    "build_path",
    "circle",
    "default_run_rrd_name",
    "design",
    "identify",
    "path_spec",
    "plan",
    "resolve_controller",
    "run",
    "run_program",
    "square",
    "step",
]
