"""``twin tune``: tune a controller family's gains on a task (ballbar, part program, log) under margin constraints."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from twin.cli.common import add_max_sim_hours, floats, names, resumable, seed
from twin.errors import TwinError


def _ranges(items) -> dict[str, tuple[float, float]]:
    from twin.tune.spec import parse_range

    out = {}
    for text in items or ():
        key, lo, hi = parse_range(text)
        out[key] = (lo, hi)
    return out


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from twin.tune import tune

    if args.payload_kg is not None and (len(args.payload_kg) != 2 or not 0 <= args.payload_kg[0] < args.payload_kg[1]):
        raise TwinError(f"--payload-kg must be LO,HI with 0 <= LO < HI kg; got {args.payload_kg}")
    if args.payload_kg is not None and args.robust is None:
        raise TwinError("--payload-kg sets the payload range of --robust; give --robust check or --robust worst")

    def progress(text: str) -> None:
        if not args.quiet:
            print(f"twin: tune: {text}", file=sys.stderr, flush=True)

    with resumable("tune", "evaluations", args.out):
        result = tune(args.params, family=args.controller, keys=args.tune, task=args.task, out=args.out,
                      constraints=args.constraint or (), ranges=_ranges(args.range), start=args.start, seed=args.seed,
                      n_global=args.global_points, max_polish=args.polish, workers=args.workers,
                      friction_comp=args.friction_comp, robust=args.robust, payload_kg=args.payload_kg,
                      force=args.force, progress=progress, max_sim_hours=args.max_sim_hours)
    return result.to_dict(), result.text()


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    p = sub.add_parser("tune", parents=[common], help=help)
    p.add_argument("--controller", required=True, help="the family to tune: pid-ff or ccc")
    p.add_argument("--tune", required=True, type=names, metavar="KEYS",
                   help="keys to tune, e.g. x.kp,x.kd,x.ff1,y.kp or contour_gain,contour_kp")
    p.add_argument("--task", required=True, help="ballbar:R,F[,X,Y] (mm, mm/s, centre mm), gcode:FILE or log:FILE")
    p.add_argument("--constraint", action="append", metavar="NAME>=VALUE",
                   help="gain_margin_db>=6, phase_margin_deg>=45, overshoot_percent<=5, saturation_fraction<=0 "
                        "(the defaults), noise_gain_v_per_count<=V; repeat for several")
    p.add_argument("--range", action="append", metavar="KEY=LO:HI", help="a key's search range (default around its start)")
    p.add_argument("--start", metavar="FILE", help="start from this controller file of the family (default its design)")
    p.add_argument("--out", required=True, metavar="CTRL.toml", help="the tuned controller file to write")
    p.add_argument("--friction-comp", action="store_true", help="run the task with the model-based Coulomb feed-forward")
    p.add_argument("--robust", nargs="?", const="check", choices=("check", "worst"),
                   help="re-check on the calibration's +-1 standard error and a payload range (check), or tune for the "
                        "worst of them (worst)")
    p.add_argument("--payload-kg", type=floats, metavar="LO,HI", help="the robust payload range, kg (default the file's "
                   "payload to 1 kg more)")
    p.add_argument("--global-points", type=int, default=16, help="points of the global sample besides the start (16)")
    p.add_argument("--polish", type=int, default=40, help="evaluations of the local polish (40)")
    p.add_argument("--workers", type=int, help="local processes (default: the CPUs this process may use)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the global sample and the encoder noise (0)")
    p.add_argument("--force", action="store_true", help="overwrite the controller file and start the evaluations over")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_max_sim_hours(p)
    p.set_defaults(func=cmd)
