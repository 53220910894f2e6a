"""``twin compare``: the twin on a measured log's own reference, with the machine's controller, against the log."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from twin import api as twin
from twin.cli.common import (
    add_max_sim_hours,
    default_rrd,
    distinct_names,
    planned_default,
    seed,
)
from twin.errors import TwinError, arg
from twin.io import Planned, check_distinct, check_output_path, parse_number, shown
from twin.loop.budget import check_sim_time, how_many
from twin.loop.registry import check_controller
from twin.measured import (
    POSITIONS,
    compare,
    load_controller_file,
    parse_columns,
    read_log,
)
from twin.measured.compare import DEFAULT_MAX_OFFSET_S


def window(text: str) -> tuple[float, float]:
    """``T0:T1`` in s (the log's own time) as a pair."""
    a, sep, b = text.partition(":")
    try:
        lo, hi = parse_number(a, where=""), parse_number(b, where="")
    except TwinError:
        lo = hi = float("nan")
    if not sep or not (lo < hi):
        raise argparse.ArgumentTypeError(f"expected T0:T1 in s with T0 < T1 (finite); got {text!r}")
    return lo, hi


def controllers_for(args: argparse.Namespace, n_logs: int) -> list:
    """The controllers the logs were made with: ``--controller-file`` once for all or once per log, or ``--controller``."""
    files = args.controller_file or []
    if files and args.controller:
        raise TwinError("give --controller-file (the machine's own controller) or --controller NAME, not both")
    if files:
        if len(files) not in (1, n_logs):
            raise TwinError(f"give --controller-file once (for every log) or once per log; got {len(files)} for "
                            f"{n_logs} logs")
        loaded = [load_controller_file(f) for f in files]
        return loaded * n_logs if len(loaded) == 1 else loaded
    if args.controller:
        return [check_controller(args.controller)] * n_logs
    raise TwinError("expected --controller-file FILE (the machine's own controller) or --controller NAME")


def read_logs(paths: list[str], columns: str | None) -> list:
    """Every ``--log``, read with the one column map."""
    cols = parse_columns(columns)
    return [read_log(p, columns=cols) for p in paths]


def add_log_arguments(p: argparse.ArgumentParser) -> None:
    """The options ``compare`` and ``calibrate`` share: the log, the controller, the run."""

    p.add_argument("--log", required=True, action="append", metavar="FILE",
                   help="a closed-loop log (CSV, or MATLAB .mat: a dSPACE capture, a struct or variables); once or more")
    p.add_argument("--columns", metavar="MAP", help="the logs' names for the columns, e.g. time_s=output.time,"
                   "x_mm=output.CH1out,... (a CSV column, a .mat variable, var[j], STRUCT.FIELD or part of a dSPACE "
                   "signal's name)")
    p.add_argument("--controller-file", action="append", metavar="FILE",
                   help="the machine's controller (TOML, docs/measured-machine.md): once for every log, or once per log")
    p.add_argument("--controller", help="instead of a file: one of the twin's controllers, designed for the machine")
    p.add_argument("--position", default="feedback", choices=POSITIONS,
                   help="which twin position stands for the measured one (default feedback: the encoder reading)")
    p.add_argument("--seed", type=seed, default=0, help="encoder-noise seed of the twin (default 0)")


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    machine = twin.Machine.from_toml(args.params)
    logs = read_logs(args.log, args.columns)
    controllers = controllers_for(args, len(logs))
    if len(logs) > 1 and (args.rrd or args.png):
        raise TwinError("--rrd and --png name one file; with several --log each comparison writes its own "
                        "default (logs/compare/<time>/compare_<log>.rrd, .png)")
    rrd = check_output_path(args.rrd, force=args.force, what="recording") if args.rrd and not args.no_rrd else None
    png = check_output_path(args.png, force=args.force, what="plot") if args.png and not args.no_png else None
    rrd_names = distinct_names([f"compare_{Path(p).stem}.rrd" for p in args.log])
    png_names = distinct_names([f"compare_{Path(p).stem}.png" for p in args.log])
    planned = []
    for log, rn, pn in zip(args.log, rrd_names, png_names):
        if not args.no_rrd:
            planned.append(Planned(rrd, "recording", arg("rrd"), given=True) if rrd is not None else
                           Planned(planned_default(args, rn), "default recording", f"--log {shown(log)}"))
        if not args.no_png:
            planned.append(Planned(png, "plot", arg("png"), given=True) if png is not None else
                           Planned(planned_default(args, pn), "default plot", f"--log {shown(log)}"))
    check_distinct(planned)
    total = sum(log.duration_s for log in logs)
    check_sim_time(total, how_many(len(logs), "log", total / len(logs)), max_sim_hours=args.max_sim_hours)
    results, texts = [], []
    for log, controller, rn, pn in zip(logs, controllers, rrd_names, png_names):
        cmp = compare(machine, controller, log, align=args.align, max_offset_s=args.max_offset_s,
                      window_s=args.window, position=args.position, seed=args.seed, allow_unstable=args.allow_unstable,
                      max_sim_hours=args.max_sim_hours)
        # After the work: the default creates logs/, which a refused input must not leave behind.
        r = cmp.save_rrd(rrd or default_rrd(args, rn), force=True) if not args.no_rrd else None
        g = cmp.save_png(png or default_rrd(args, pn), force=True) if not args.no_png else None
        out = cmp.to_dict()
        out.update(rrd=None if r is None else str(r), png=None if g is None else str(g))
        results.append(out)
        files = [f"{k}: {v}" for k, v in (("recording", r), ("plot", g)) if v is not None]
        texts.append("\n".join([cmp.text(), *files]))
    return (results[0] if len(results) == 1 else {"comparisons": results}), "\n\n".join(texts)


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    p = sub.add_parser("compare", parents=[common], help=help)
    add_log_arguments(p)
    p.add_argument("--align", action="store_true",
                   help="also find the measured positions' time offset and report the fit with it, labelled aligned "
                        "(no shift enters the reported fits)")
    p.add_argument("--max-offset-s", type=float, default=DEFAULT_MAX_OFFSET_S,
                   help=f"widest time offset --align searches, s (default {DEFAULT_MAX_OFFSET_S:g})")
    p.add_argument("--window", type=window, metavar="T0:T1", help="compare only this span of the log's time_s, s")
    p.add_argument("--allow-unstable", action="store_true", help="run a controller unstable on the twin's model")
    p.add_argument("--rrd", metavar="PATH", help="recording path (default logs/compare/<time>/compare_<log>.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="write no recording")
    p.add_argument("--png", metavar="PATH", help="plot path (default logs/compare/<time>/compare_<log>.png)")
    p.add_argument("--no-png", action="store_true", help="write no plot")
    p.add_argument("--force", action="store_true", help="overwrite an existing --rrd or --png file")
    add_max_sim_hours(p)
    p.set_defaults(func=cmd)
