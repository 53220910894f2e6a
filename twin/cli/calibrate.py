"""``twin calibrate``: a seeded global search then least squares of chosen parameters on measured logs' tracking errors."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from twin import api as twin
from twin.cli.common import add_max_sim_hours, default_rrd, names, planned_default
from twin.cli.compare import add_log_arguments, controllers_for, read_logs, window
from twin.errors import arg
from twin.io import Planned, check_distinct, check_output_path
from twin.measured import calibrate, free_parameters
from twin.measured.cases import TARGETS


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    machine = twin.Machine.from_toml(args.params)
    logs = read_logs(args.log, args.columns)
    controllers = controllers_for(args, len(logs))
    validate = []
    if args.validate_log:
        vlogs = read_logs(args.validate_log, args.columns)
        vctrl = (controllers_for(argparse.Namespace(controller_file=args.validate_controller_file, controller=None),
                                 len(vlogs)) if args.validate_controller_file else [controllers[0]] * len(vlogs))
        validate = list(zip(vlogs, vctrl))
    free_parameters(args.free, machine.params)  # refused before the output is looked at and any run made
    out = check_output_path(args.out, force=args.force, what="calibrated parameter file")
    png = check_output_path(args.png, force=args.force, what="plot") if args.png and not args.no_png else None
    rrd = check_output_path(args.rrd, force=args.force, what="recording") if args.rrd else None
    png_name = f"calibrate_{Path(args.out).stem}.png"
    check_distinct([Planned(out, "calibrated parameter file", arg("out"), given=True)]
                   + ([] if args.no_png else [Planned(png, "plot", arg("png"), given=True) if png is not None
                                              else Planned(planned_default(args, png_name), "default plot")])
                   + ([Planned(rrd, "recording", arg("rrd"), given=True)] if rrd is not None else []))

    def progress(text: str) -> None:
        if not args.quiet:
            print(f"twin: calibrate: {text}", file=sys.stderr, flush=True)

    cal = calibrate(machine, controllers, logs, args.free, fit_window_s=args.fit_window,
                    validate_window_s=args.validate_window, validate_logs=validate, global_search=not args.no_global,
                    seed=args.seed, workers=args.workers, max_evaluations=args.max_evaluations, progress=progress,
                    target=args.target, max_sim_hours=args.max_sim_hours)
    path = cal.write(out, force=args.force)
    png = cal.save_png(png or default_rrd(args, png_name), force=True) if not args.no_png else None
    rrd = cal.save_rrd(rrd, force=True) if rrd is not None else None
    result = cal.to_dict()
    result.update(out=str(path), png=None if png is None else str(png), rrd=None if rrd is None else str(rrd))
    files = [f"{k}: {v}" for k, v in (("calibrated parameter file", path), ("plot", png), ("recording", rrd)) if v]
    return result, "\n".join([cal.text(), *files])


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    p = sub.add_parser("calibrate", parents=[common], help=help)
    add_log_arguments(p)
    p.add_argument("--free", required=True, type=names, metavar="KEYS",
                   help="the parameters to fit, e.g. x.coulomb_n,x.equivalent_inertia_kg_m2,x.command_delay_s")
    p.add_argument("--fit-window", type=window, metavar="T0:T1", help="the span fitted in every log, s of its time_s "
                   "(default: the whole log)")
    p.add_argument("--validate-window", type=window, metavar="T0:T1",
                   help="a span of every log the fit never sees, on which it is validated, s")
    p.add_argument("--validate-log", action="append", metavar="FILE",
                   help="a log the fit never sees, run with the calibrated machine (once or more)")
    p.add_argument("--validate-controller-file", action="append", metavar="FILE",
                   help="the controller of the --validate-log (once for all, or once per log; default the first "
                        "--controller-file)")
    p.add_argument("--no-global", action="store_true", help="skip the global search (the least squares alone)")
    p.add_argument("--target", choices=TARGETS, default="tracking",
                   help="what is fitted: the closed loop's tracking error (default), the open-loop replay of the logged "
                        "command (speed against the log's), or both")
    p.add_argument("--workers", type=int, default=None, help="processes for the closed-loop runs (default: the cores)")
    p.add_argument("--max-evaluations", type=int, default=2000,
                   help="most closed-loop runs the least squares may make (default 2000)")
    p.add_argument("--out", required=True, metavar="FILE", help="the calibrated parameter file to write (TOML)")
    p.add_argument("--png", metavar="PATH", help="the residual plot (default logs/calibrate/<time>/calibrate_<out>.png)")
    p.add_argument("--no-png", action="store_true", help="write no plot")
    p.add_argument("--rrd", metavar="PATH", help="also write a Rerun recording of the residuals")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    add_max_sim_hours(p)
    p.set_defaults(func=cmd)
