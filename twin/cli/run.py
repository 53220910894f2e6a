"""``twin run``: one closed-loop run on the twin, on a named path or a part program (``--gcode``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from twin.cli.common import (
    add_max_sim_hours,
    default_rrd,
    floats,
    load_design_model,
    seed,
)
from twin.cli.plan import add_planner_arguments, load_plan
from twin.errors import TwinError, arg
from twin.gcode import program_run
from twin.gcode.program import program_text
from twin.io import Planned, check_distinct, check_output_path
from twin.loop.registry import ALL_CONTROLLERS as CONTROLLERS
from twin.loop.registry import check_controller
from twin.loop.results import run_summary
from twin.measured import load_controller_file, read_reference


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from twin import api as twin

    machine = twin.Machine.from_toml(args.params)
    check_controller(args.controller)
    if args.controller_file and (args.poles or args.model):
        raise TwinError("--poles and --model design the twin's own controllers; they do not apply to --controller-file")
    if args.poles and args.controller != "pole-placement":
        raise TwinError(f"--poles sets the pole-placement design; it does not apply to --controller {args.controller}")
    plan, reference = _reference(args, machine)
    model = load_design_model(args, machine.params)
    rrd = _check_rrd(args, plan, reference)
    design = twin.design(model, machine=machine, poles=args.poles, allow_unstable=args.allow_unstable, seed=args.seed)
    controller = design.controller(args.controller)
    if args.controller_file:  # the machine's own controller instead of a named one

        controller = load_controller_file(args.controller_file)
    result = twin.run(machine, controller, reference, seed=args.seed,
                      friction_comp=args.friction_comp, allow_unstable=args.allow_unstable,
                      max_sim_hours=args.max_sim_hours)
    if plan is not None:
        return _program(args, machine, plan, result, rrd, model.source)
    if not args.no_rrd:  # after the run: the default creates logs/, which a refused input must not leave behind
        rrd = result.save_rrd(rrd or default_rrd(args, result.default_rrd_name()), force=True)
    summary = result.to_dict()
    fc = summary.pop("friction_compensation")
    summary.update(rrd=None if rrd is None else str(rrd), model_source=model.source, friction_compensation=fc)
    return summary, result.text() + (f"\nrecording: {rrd}" if rrd else "")


def _reference(args, machine):
    """The run's path: a part program's plan (``--gcode``), a logged reference, or a named path."""
    if args.gcode and args.reference:
        raise TwinError("give --gcode or --reference, not both: each is the path of the run")
    if args.gcode:  # a part program: its planned reference is the path (twin/cli/plan.py)

        plan = load_plan(args, machine.params)
        return plan, plan.reference
    if args.reference:  # a logged reference (docs/measured-machine.md)

        return None, read_reference(args.reference, machine.params)
    from twin.api import path_spec

    return None, path_spec(args.path, args.size_mm, args.feed_mm_s, args.accel_mm_s2).build(machine.params)


def _check_rrd(args, plan, reference) -> Path | None:
    """The recording checked before the run: a given path (folder, an existing file without --force, a live
    store's file: :func:`twin.io.check_distinct`); None for the default, which goes to a new run folder
    (``logs/run/<time>/``, made after the run)."""
    if args.no_rrd:
        return None
    from twin.recording.core import check_recording_enabled

    check_recording_enabled()
    if args.rrd:
        rrd = check_output_path(args.rrd, force=args.force, what="recording")
        check_distinct([Planned(rrd, "recording", arg("rrd"), given=True)])
        return rrd
    return None


def _program(args, machine, plan, result, rrd, model_source: str) -> tuple[dict[str, Any], str]:
    """A part program's run: contour errors per block against the programmed geometry, its own recording."""
    from twin.gcode.recording import write_program_recording

    run = program_run(plan, result.trajectory, run_summary(result.reference, result.trajectory, result.metrics))
    summary = run.to_dict()
    summary.pop("warning", None)
    summary["stability"] = result.stability.to_dict()
    if result.warning is not None:
        summary["warning"] = result.warning
    if not args.no_rrd:
        rrd = rrd or default_rrd(args, f"run_{args.controller}_{Path(args.gcode).stem}.rrd")
        write_program_recording(rrd, run, title=f"{args.controller} on {args.gcode}", params=machine.params)
    summary.update(rrd=None if rrd is None else str(rrd), model_source=model_source,
                   friction_compensation=bool(args.friction_comp))
    fit = result.metrics.fit_percent
    pct = lambda v: "n/a" if v is None else f"{v:.2f} %"  # noqa: E731
    lines = program_text(summary, f"{args.controller} on {args.gcode} ({result.reference.duration_s:.2f} s simulated)")
    lines.append(f"fit X {pct(fit.x)}, fit Y {pct(fit.y)}; peak command {result.metrics.max_command_v:.2f} V")
    return summary, "\n".join(lines + ([summary["warning"]] if "warning" in summary else [])
                              + ([f"recording: {rrd}"] if rrd else []))


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    from twin.api import DEFAULT_ACCEL_MM_S2, DEFAULT_FEED_MM_S

    p = sub.add_parser("run", parents=[common], help=help)
    p.add_argument("--controller", default="pole-placement", help=f"one of {', '.join(CONTROLLERS)} (default pole-placement)")
    p.add_argument("--path", default="circle", help="step, circle or square (default circle)")
    p.add_argument("--size-mm", type=float, default=10.0, help="step size, circle radius or square side, mm (default 10)")
    p.add_argument("--feed-mm-s", type=float, default=DEFAULT_FEED_MM_S, help=f"feed, mm/s (default {DEFAULT_FEED_MM_S:g})")
    p.add_argument("--accel-mm-s2", type=float, default=DEFAULT_ACCEL_MM_S2, help=f"acceleration limit, mm/s^2 (default {DEFAULT_ACCEL_MM_S2:g})")
    p.add_argument("--model", metavar="FILE", help="design from this identified model file instead of the paper's")
    p.add_argument("--poles", type=floats, help="pole-placement poles, rad/s; write --poles=-80,-80,-120,-120 (the default)")
    p.add_argument("--allow-unstable", action="store_true",
                   help="run a design that is unstable on the twin (refused otherwise); the result reports its poles")
    p.add_argument("--seed", type=seed, default=0, help="encoder-noise seed (default 0)")
    p.add_argument("--friction-comp", action="store_true", help="add model-based Coulomb feed-forward")
    p.add_argument("--rrd", metavar="PATH", help="recording path (default logs/run/<time>/run_<controller>_<path>_<size>mm.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="write no recording")
    p.add_argument("--force", action="store_true", help="overwrite an existing --rrd file")
    p.add_argument("--gcode", metavar="FILE", help="run this part program (through the look-ahead planner) instead of --path")
    p.add_argument("--reference", metavar="FILE", help="follow this logged reference (CSV time_s,x_ref_mm,y_ref_mm) "
                   "instead of --path")
    p.add_argument("--controller-file", metavar="FILE", help="run this controller instead of --controller (TOML: a "
                   "transfer function, PID or lead-lag per axis, a pid-ff, ccc or zpetc; a LinuxCNC .ini; a TrioBASIC "
                   ".bas)")
    add_planner_arguments(p)
    add_max_sim_hours(p)
    p.set_defaults(func=cmd)
