"""``twin sweep``: friction-sensitivity grids of closed-loop runs (resumable)."""

from __future__ import annotations

import argparse
from typing import Any

from twin.cli.common import (
    add_max_sim_hours,
    floats,
    load_design_model,
    names,
    note,
    resumable,
    seed,
)
from twin.machine.params import load_params


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from twin import sweep as sw

    friction = {(f"{ax}.{k}" if ax else k): getattr(args, f"{ax}_{k}" if ax else k)
                for k in sw.FRICTION_KEYS for ax in ("", "x", "y")}
    with resumable("sweep", "points", args.out or sw.DEFAULT_OUT):
        params = load_params(args.params)
        spec = sw.spec_from_sources(args.config, {k: getattr(args, k) for k in sw.GRID_KEYS}, friction,
                                    gcode=(args.gcode, args.planner) if args.gcode else None)
        outcome = sw.friction_sweep(
            spec, params, args.out, model=load_design_model(args, params), plots=not args.no_plots,
            rrd=False if args.no_rrd else (args.rrd or True), workers=args.workers, scheduler=args.scheduler,
            force=args.force, progress=sw.Progress(enabled=not args.quiet), notify=note, max_sim_hours=args.max_sim_hours)
    return outcome.to_dict(), outcome.text()


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    from twin.sweep import DEFAULTS as SW
    from twin.sweep import FRICTION_KEYS
    p = sub.add_parser("sweep", parents=[common], help=help,
                       description="A grid over friction x controllers x paths; each point a closed-loop run. "
                       "Friction flags without an axis set both axes; --x-... / --y-... set one axis. "
                       "Lists are comma-separated. Flags override the --config file's entries.")
    p.add_argument("--config", metavar="FILE", help="experiment file (TOML, see examples/sweep.toml)")
    for key, (unit, _) in FRICTION_KEYS.items():
        flag = key.replace("_", "-")
        p.add_argument(f"--{flag}", dest=key, type=floats, metavar="LIST", help=f"{key} values, {unit} (both axes)")
        for ax in ("x", "y"):
            p.add_argument(f"--{ax}-{flag}", dest=f"{ax}_{key}", type=floats, metavar="LIST", help=f"{key} values for {ax.upper()} only")
    p.add_argument("--controller", type=names, metavar="LIST", help=f"controllers (default {','.join(SW['controller'])})")
    p.add_argument("--path", type=names, metavar="LIST", help="path kinds: step, circle, square (default circle)")
    p.add_argument("--size-mm", dest="size_mm", type=floats, metavar="LIST", help="path sizes, mm (default 10)")
    p.add_argument("--gcode", metavar="FILE", help="a part program as a path of the grid (with --path: beside those)")
    p.add_argument("--planner", default="trapezoid", choices=("trapezoid", "scurve"), help="the program's planner")
    p.add_argument("--feed-mm-s", dest="feed_mm_s", type=float, help=f"feed, mm/s (default {SW['feed_mm_s']:g})")
    p.add_argument("--accel-mm-s2", dest="accel_mm_s2", type=float, help=f"acceleration limit, mm/s^2 (default {SW['accel_mm_s2']:g})")
    p.add_argument("--friction-comp", dest="friction_comp", type=names, metavar="off|on|off,on",
                   help="Coulomb feed-forward off, on, or both as a grid dimension (default off)")
    p.add_argument("--ff-smooth-rad-s", dest="ff_smooth_rad_s", type=float, help="feed-forward smoothing speed, rad/s (default 1)")
    p.add_argument("--seed", type=seed, help="encoder-noise seed of every point (default 0)")
    p.add_argument("--model", metavar="FILE", help="design from this identified model file instead of the paper's")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per CPU; 0: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler, tcp://HOST:PORT (needs the cluster extra)")
    p.add_argument("--out", metavar="FILE", help="result table, .parquet or .csv (default logs/sweep.parquet); an existing "
                   "table of the same sweep is resumed")
    p.add_argument("--force", action="store_true", help="start over: the finished rows --out holds (of any sweep) are "
                   "kept aside in <out>.kept-<id>-<time>.sqlite; existing plots and recording are overwritten")
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots (default: <out>_fit.png, <out>_spike.png)")
    p.add_argument("--rrd", metavar="PATH", help="Rerun recording of the sweep (default <out>.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="write no Rerun recording")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_max_sim_hours(p)
    p.set_defaults(func=cmd)
