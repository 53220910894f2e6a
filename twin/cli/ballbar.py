"""``twin ballbar``: an ISO 230-4 ballbar test (CW and CCW) on the twin, or a measured trace, with the diagnosis."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from twin.cli.common import add_max_sim_hours, floats, run_folder, seed
from twin.errors import TwinError
from twin.iso230.outputs import ballbar_outputs
from twin.iso230.run import (
    ballbar_from_trace,
    ballbar_test,
    build_motions,
    leads_of,
    summary_text,
)
from twin.iso230.trace import read_trace_csv
from twin.loop.registry import ALL_CONTROLLERS as CONTROLLERS
from twin.loop.registry import check_controller
from twin.machine.params import load_params
from twin.paths.ballbar import DEFAULT_FEED_IN_MM, DEFAULT_OVERSHOOT_DEG


def _pair(text: str) -> tuple[float, float]:
    vals = floats(text)
    if len(vals) != 2:
        raise argparse.ArgumentTypeError(f"expected two comma-separated numbers X,Y; got {text!r}")
    return vals[0], vals[1]


def _positive(flag: str, value: float, unit: str) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise TwinError(f"{flag} must be a positive number of {unit}; got {value:g}")
    return value


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    params = load_params(args.params)
    radius = _positive("--radius-mm", args.radius_mm, "mm") * 1e-3
    center = tuple(v * 1e-3 for v in args.center_mm)
    feeds = [_positive("--feed-mm-s", f, "mm/s") * 1e-3 for f in args.feed_mm_s] if args.feed_mm_s else None
    stem, test_feeds, run = (_trace_test if args.data else _twin_test)(args, params, radius, center, feeds)
    outputs = ballbar_outputs(stem, test_feeds, plots=False if args.no_plots else args.plots,
                              rrd=False if args.no_rrd else args.rrd, force=args.force,
                              run_folder=lambda: run_folder(args))  # before the work
    result = run()
    plots, rrd = outputs.write(result)
    out = result.to_dict()
    out.update(plots=[str(p) for p in plots], rrd=None if rrd is None else str(rrd))
    text = summary_text(result) + (f"\n\nplots: {', '.join(out['plots'])}" if plots else "")
    return out, text + (f"\nrecording: {rrd}" if rrd is not None else "")


def _trace_test(args, params, radius: float, center, feeds):
    """A measured trace (``--data``): its stem, its feed and the diagnosis to run."""

    for flag, given in (("--controller", args.controller), ("--friction-comp", args.friction_comp or None)):
        if given is not None:
            raise TwinError(f"{flag} applies to a test on the twin; it does not apply to --data (a measured trace)")
    if feeds is not None and len(feeds) > 1:
        raise TwinError(f"--data takes at most one --feed-mm-s (the trace's feed); got {len(feeds)}")
    lead = leads_of(params) if args.lead_mm is None else tuple(_positive("--lead-mm", v, "mm") * 1e-3
                                                                for v in args.lead_mm)
    trace = read_trace_csv(args.data, radius_m=radius, center_xy_m=center, feed_m_s=feeds[0] if feeds else None,
                           start_angle_rad=math.radians(args.start_angle_deg))
    return f"ballbar_{Path(args.data).stem}", [trace.feed_m_s], lambda: ballbar_from_trace(trace, lead_m=lead)


def _twin_test(args, params, radius: float, center, feeds):
    """A test on the twin: its stem, its feeds and the closed-loop runs to make."""

    if args.lead_mm is not None or args.start_angle_deg != 0.0:
        raise TwinError("--lead-mm and --start-angle-deg apply to --data; on the twin they come from --params")
    controller = check_controller(args.controller or "pole-placement")
    motions = build_motions(params, radius, feeds or [10e-3], center_xy_m=center,
                            accel_m_s2=_positive("--accel-mm-s2", args.accel_mm_s2, "mm/s^2") * 1e-3,
                            overshoot_deg=args.overshoot_deg,
                            feed_in_m=_positive("--feed-in-mm", args.feed_in_mm, "mm") * 1e-3,
                            max_sim_hours=args.max_sim_hours)
    return (f"ballbar_{controller}_{args.radius_mm:g}mm", [m.feed_m_s for m in motions],
            lambda: ballbar_test(params, controller=controller, motions=motions, friction_comp=args.friction_comp,
                                 seed=args.seed))


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    from twin.api import DEFAULT_ACCEL_MM_S2

    p = sub.add_parser("ballbar", parents=[common],
                       help=help)
    p.add_argument("--radius-mm", type=float, default=50.0, help="test radius (the ballbar's length), mm (default 50)")
    p.add_argument("--center-mm", type=_pair, default=(0.0, 0.0), metavar="X,Y",
                   help="centre of the circle, mm (default the table's home 0,0)")
    p.add_argument("--feed-mm-s", type=floats, default=None, metavar="F[,F...]",
                   help="feed(s), mm/s, one test each (default 10); with --data, the trace's feed")
    p.add_argument("--accel-mm-s2", type=float, default=DEFAULT_ACCEL_MM_S2,
                   help=f"tangential acceleration limit, mm/s^2 (default {DEFAULT_ACCEL_MM_S2:g})")
    p.add_argument("--controller", default=None, help=f"one of {', '.join(CONTROLLERS)} (default pole-placement)")
    p.add_argument("--plane", default="xy", choices=("xy",), help="the plane of the test (the table has X and Y: xy)")
    p.add_argument("--overshoot-deg", type=float, default=DEFAULT_OVERSHOOT_DEG,
                   help=f"overshoot arc before and after the 360 deg of data, deg (default {DEFAULT_OVERSHOOT_DEG:g})")
    p.add_argument("--feed-in-mm", type=float, default=DEFAULT_FEED_IN_MM,
                   help=f"depth of the feed-in and feed-out arcs, mm (default {DEFAULT_FEED_IN_MM:g})")
    p.add_argument("--friction-comp", action="store_true", help="add the model-based Coulomb feed-forward")
    p.add_argument("--seed", type=seed, default=0, help="encoder-noise seed (default 0)")
    p.add_argument("--data", metavar="CSV", help="diagnose a measured trace instead (format: docs/ballbar.md)")
    p.add_argument("--start-angle-deg", type=float, default=0.0,
                   help="with --data and only time_s: the angle of each direction's first sample, deg (default 0)")
    p.add_argument("--lead-mm", type=_pair, default=None, metavar="X,Y",
                   help="with --data: the screw leads, the cyclic error's period, mm (default: the --params machine's)")
    p.add_argument("--plots", metavar="PREFIX", help="PNG prefix (default logs/ballbar/<time>/ballbar_<controller>_<R>mm)")
    p.add_argument("--no-plots", action="store_true", help="write no PNG")
    p.add_argument("--rrd", metavar="PATH", help="recording path (default logs/ballbar/<time>/ballbar_<controller>_<R>mm.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="write no recording")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    add_max_sim_hours(p)
    p.set_defaults(func=cmd)
