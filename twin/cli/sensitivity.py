"""``twin sensitivity``: Sobol' and Morris studies of the twin on the sweep engine (resumable)."""

from __future__ import annotations

import argparse
from typing import Any

from twin.cli.common import (
    add_max_sim_hours,
    load_design_model,
    names,
    note,
    resumable,
    seed,
)
from twin.gcode.program import sweep_path_name
from twin.gsa import DEFAULTS as D
from twin.gsa import KPIS, sensitivity, study_from_sources
from twin.gsa.twin_study import DEFAULT_OUT
from twin.machine.params import load_params


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from twin import sweep as sw

    overrides = {k: getattr(args, k) for k in ("method", "n", "num_levels", "controller", "friction_comp", "path",
                                                "size_mm", "feed_mm_s", "accel_mm_s2", "kpi", "seed",
                                                "ff_smooth_rad_s", "resamples", "ci_width", "screen")}
    overrides["second_order"] = True if args.second_order else None
    overrides["dummy"] = False if args.no_dummy else None
    if args.gcode:
        overrides["path"] = sweep_path_name(args.gcode, args.planner)
    with resumable("sensitivity study", "runs", args.out or DEFAULT_OUT):
        params = load_params(args.params)
        study = study_from_sources(args.config, overrides, params=args.param or ())
        result = sensitivity(params, study, args.out, model=load_design_model(args, params), plots=not args.no_plots,
                             rrd=False if args.no_rrd else (args.rrd or True), workers=args.workers,
                             scheduler=args.scheduler, force=args.force,
                             progress=sw.Progress(enabled=not args.quiet, label="twin sensitivity"), notify=note,
                             max_sim_hours=args.max_sim_hours)
    return result.to_dict(), result.text()


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    p = sub.add_parser("sensitivity", parents=[common],
                       help=help,
                       description="Varies machine parameters over ranges (--param NAME=LO:HI, or LO:HI:log for "
                       "log-uniform; an axis key sets both axes, x.<key> or y.<key> one axis), runs every sample "
                       "as a closed-loop point of the sweep engine (resumable), and reports Sobol' indices or Morris "
                       "mu*/sigma per KPI and controller with bootstrap intervals. Flags override --config.")
    p.add_argument("--config", metavar="FILE", help="study file (TOML: [study] and [param], see "
                   "examples/sensitivity.toml)")
    p.add_argument("--param", action="append", metavar="NAME=LO:HI", help="a parameter and its range (repeat); "
                   "e.g. coulomb_n=0:30, x.backlash_m=0:2e-5, payload_kg=0:10, nut_stiffness_n_m=5e7:5e8:log")
    p.add_argument("--method", choices=("sobol", "morris"), help=f"default {D['method']}")
    p.add_argument("--n", type=int, metavar="N", help=f"Sobol' base samples (a power of 2) or Morris trajectories "
                   f"(default {D['n']})")
    p.add_argument("--second-order", action="store_true", help="Sobol' second-order indices too")
    p.add_argument("--num-levels", dest="num_levels", type=int, help=f"Morris grid levels (default {D['num_levels']})")
    p.add_argument("--controller", type=names, metavar="LIST",
                   help=f"controllers (default {','.join(D['controller'])})")
    p.add_argument("--friction-comp", dest="friction_comp", type=names, metavar="off|on|off,on",
                   help="Coulomb feed-forward off, on, or both (each analysed on its own; default off)")
    p.add_argument("--path", choices=("circle", "square"), help="the path (default circle)")
    p.add_argument("--size-mm", dest="size_mm", type=float, help=f"circle radius or square side, mm (default "
                   f"{D['size_mm']:g})")
    p.add_argument("--feed-mm-s", dest="feed_mm_s", type=float, help=f"feed, mm/s (default {D['feed_mm_s']:g})")
    p.add_argument("--accel-mm-s2", dest="accel_mm_s2", type=float,
                   help=f"acceleration limit, mm/s^2 (default {D['accel_mm_s2']:g})")
    p.add_argument("--gcode", metavar="FILE", help="a part program as the path (instead of --path)")
    p.add_argument("--planner", default="trapezoid", choices=("trapezoid", "scurve"), help="the program's planner")
    p.add_argument("--kpi", type=names, metavar="LIST", help=f"KPIs (default every one the path has: "
                   f"{', '.join(KPIS)})")
    p.add_argument("--seed", type=seed, help="seed of the sampling and of every run's encoder noise (default 0)")
    p.add_argument("--ff-smooth-rad-s", dest="ff_smooth_rad_s", type=float, help="feed-forward smoothing, rad/s")
    p.add_argument("--no-dummy", action="store_true", help="leave out the dummy parameter (the honesty check)")
    p.add_argument("--resamples", type=int, help=f"bootstrap resamples (default {D['resamples']})")
    p.add_argument("--ci-width", dest="ci_width", type=float,
                   help=f"widest interval before the study warns that N is too small (default {D['ci_width']:g})")
    p.add_argument("--screen", type=float, help=f"least total index (Morris: share of the largest mu*) an interval "
                   f"must pass for a parameter to be called influential (default {D['screen']:g})")
    p.add_argument("--model", metavar="FILE", help="design from this identified model file instead of the paper's")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per CPU; 0: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler, tcp://HOST:PORT")
    p.add_argument("--out", metavar="FILE", help="table of runs, .parquet or .csv (default logs/sensitivity.parquet); "
                   "the indices go to <stem>_indices, the plots to <stem>_<kpi>.png; the same study is resumed")
    p.add_argument("--force", action="store_true", help="start over (the finished runs are kept aside) and overwrite "
                   "the plots, indices and recording")
    p.add_argument("--no-plots", action="store_true", help="write no bar charts")
    p.add_argument("--rrd", metavar="PATH", help="the recording (default <out>.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="write no recording")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_max_sim_hours(p)
    p.set_defaults(func=cmd)
