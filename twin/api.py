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

import functools
import inspect
import math
from pathlib import Path
from typing import Any, Sequence

from twin.errors import TwinError
from twin.gcode import PlannerConfig, plan_file, run_plan
from twin.gsa import SensitivityResult, Study, sensitivity
from twin.identification import IdentificationResult, identify_machine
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
from twin.machine.machine import LinearModel, Machine
from twin.machine.params import GantryParams
from twin.measured import (
    calibrate,
    compare,
    load_controller_file,
    read_log,
)
from twin.measured.controller_file import resolve_controller
from twin.paper.table1 import Reproduction, reproduce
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

MAX_SEED = 2**63 - 1


def _checked(func):
    """A public function that refuses a wrong keyword, or a value of a common kind, in one :class:`TwinError`.

    The binding of the call is checked against the signature (an unknown or
    missing keyword names the accepted ones); ``machine`` must be a
    :class:`Machine`, ``seed`` a whole number from 0 to 2**63 - 1, and the
    flags (``friction_comp``, ``allow_unstable``) booleans.
    """
    sig = inspect.signature(func)

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            bound = sig.bind(*args, **kwargs)
        except TypeError as exc:
            accepted = ", ".join(n for n in sig.parameters)
            raise TwinError(f"twin.{func.__name__}: {exc}; it accepts {accepted}") from None
        a = bound.arguments
        if "machine" in a and not isinstance(a["machine"], Machine):
            raise TwinError(f"twin.{func.__name__}: machine must be a twin.Machine (twin.Machine.from_toml(path)); got "
                            f"{type(a['machine']).__name__}")
        if "seed" in a and not (type(a["seed"]) is int and 0 <= a["seed"] <= MAX_SEED):
            raise TwinError(f"twin.{func.__name__}: seed must be a whole number from 0 to 2**63 - 1; got {a['seed']!r}")
        for flag in ("friction_comp", "allow_unstable"):
            if flag in a and not isinstance(a[flag], bool):
                raise TwinError(f"twin.{func.__name__}: {flag} must be True or False; got {a[flag]!r}")
        return func(*args, **kwargs)

    return wrapper


# ------------------------------------------------------------------ model and design


@_checked
def identify(machine: Machine, *, seed: int = 0, kind: str = "prbs", duration_s: float = 10.0):
    """Identify the coupled model on the twin (excitation, least squares and output error, fresh validation).

    ident = identify(machine, seed=0)

    Returns an :class:`twin.identification.IdentificationResult`: ``.A``, ``.B``,
    ``.C`` (a model :func:`design` takes), ``.K_M``, ``.T_M`` and ``.coupling``
    per axis, ``.fit_percent``, ``.to_dict()`` (the ``twin identify --json`` keys).
    """
    return identify_machine(machine.params, seed=seed, kind=kind, duration_s=duration_s)


@_checked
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
    if poles is not None and (isinstance(poles, (str, bytes)) or not all(
            isinstance(p, (int, float, complex)) and not isinstance(p, bool) for p in poles)):
        raise TwinError(f"twin.design: poles must be a sequence of numbers (rad/s); got {poles!r:.60}")
    params = machine.params if machine is not None else None
    return Design.of(model, params, poles=poles, allow_unstable=allow_unstable, seed=seed, **kwargs)


@_checked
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


@_checked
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
    return ballbar_test(machine.params, controller=ctrl, radius_m=_mm(radius_mm, "radius_mm") * 1e-3,
                        feeds_m_s=tuple(_mm(f, "feeds_mm_s") * 1e-3 for f in _seq(feeds_mm_s, "feeds_mm_s")),
                        center_xy_m=tuple(_mm(c, "center_mm", positive=False) * 1e-3 for c in
                                          _seq(center_mm, "center_mm", 2)),
                        friction_comp=friction_comp, seed=seed, designs=design, max_sim_hours=max_sim_hours)


@_checked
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
    config = {k: _mm(v, k) * 1e-3 for k, v in (("accel_mm_s2", accel_mm_s2), ("jerk_mm_s3", jerk_mm_s3),
                                                 ("tolerance_mm", tolerance_mm), ("rapid_mm_s", rapid_mm_s))
              if v is not None}
    si = {"accel_mm_s2": "accel_m_s2", "jerk_mm_s3": "jerk_m_s3", "tolerance_mm": "tolerance_m", "rapid_mm_s": "rapid_m_s"}
    config = {si[k]: v for k, v in config.items()}
    if lookahead is not None:
        if type(lookahead) is not int:
            raise TwinError(f"twin.plan: lookahead must be a whole number of pieces; got {lookahead!r}")
        config["lookahead"] = lookahead
    return plan_file(program, machine.params, PlannerConfig(kind=planner, **config),
                     origin_xy_m=tuple(_mm(o, "origin_mm", positive=False) * 1e-3 for o in _seq(origin_mm, "origin_mm", 2)))


@_checked
def run_program(machine: Machine, controller: Any, program_plan, *, design: Design | None = None, seed: int = 0,
                friction_comp: bool = False):
    """A planned part program in the closed loop, with the contour error of every block against the programmed geometry.

    run = run_program(machine, "pole-placement", plan(machine, "examples/gcode/contour.ngc"))

    ``controller`` as for :func:`run`. Returns a :class:`twin.gcode.ProgramRun`
    (``.blocks``, ``.max_contour_error_mm``, ``.to_dict()`` as ``twin run --gcode --json``).
    """
    ctrl = resolve_controller(controller, machine, design)
    return run_plan(machine.params, ctrl, program_plan, seed=seed, friction_comp=friction_comp)


def _seq(value: Any, name: str, n: int | None = None) -> tuple:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TwinError(f"{name} must be a sequence of numbers; got {value!r:.60}")
    if n is not None and len(value) != n:
        raise TwinError(f"{name} must hold {n} numbers (x, y); got {len(value)}")
    return tuple(value)


def _mm(value: Any, name: str, *, positive: bool = True) -> float:
    """A number at the edge: a real int or float (no bool, no text), finite, positive where it must be."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
            positive and value <= 0):
        kind = "a positive finite number" if positive else "a finite number"
        raise TwinError(f"{name} must be {kind}; got {value!r:.60}")
    return float(value)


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
