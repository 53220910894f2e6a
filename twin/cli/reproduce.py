"""``twin reproduce``: the main job: identify, design, Table I on the twin."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from twin.cli.common import run_folder, seed
from twin.errors import arg
from twin.io import Planned, check_distinct, check_output_dir, check_output_path


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from twin import api as twin
    from twin.paper.table1 import check_paths, output_names

    machine = twin.Machine.from_toml(args.params)
    check_paths(machine, args.feed_mm_s, args.accel_mm_s2)  # before any work, and before any new folder
    interps = None
    if args.interpretations is not None or args.calibrate_feed or args.cross_validate:
        from twin.paper.report import select

        interps = select(args.interpretations, args.feed_mm_s, args.accel_mm_s2)  # unknown names refused here
    if not args.no_rrd:
        from twin.recording.core import check_recording_enabled

        check_recording_enabled()
    names = output_names(identify=not args.no_identify, record=not args.no_rrd)
    if args.out is not None:  # a folder the user names: every file checked before any work, kept unless --force
        out = check_output_dir(Path(args.out), what="output folder")
        for name in names:
            check_output_path(out / name, force=args.force, what="output file")
        check_distinct([Planned(out / name, "output file", arg("out")) for name in names])
    else:  # the default: a new folder of this run, logs/reproduce/<time>/ (logs/reproduce/latest points at it)
        out = run_folder(args)

    def progress(text: str) -> None:
        if not args.quiet:
            print(f"twin: {text}", file=sys.stderr, flush=True)

    rep = twin.reproduce(machine, seed=args.seed, feed_mm_s=args.feed_mm_s, accel_mm_s2=args.accel_mm_s2,
                         identify=not args.no_identify, record_dir=None if args.no_rrd else out, progress=progress)
    files = rep.write(out)
    result, text = {**rep.to_dict(), **files}, rep.text() + f"\nTables: {files['table_json']}, {files['table_csv']}"
    if interps is not None:
        from twin.paper.report import reproduce_interpretations

        part, part_text = reproduce_interpretations(machine.params, interps, seed=args.seed,
                                                    calibrate=args.calibrate_feed,
                                                    cross_validate=args.cross_validate, progress=progress)
        result.update(part)
        text += "\n\n" + part_text
    return result, text


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    p = sub.add_parser("reproduce", parents=[common], help=help)
    p.add_argument("--out", metavar="DIR", help="folder for table1.json/csv, the model and recordings (default: a new "
                   "folder each run, logs/reproduce/<time>/, with logs/reproduce/latest pointing at the newest)")
    p.add_argument("--seed", type=seed, default=0, help="seed of every noisy experiment (default 0)")
    p.add_argument("--feed-mm-s", type=float, default=None,
                   help="SPEED of the moves, mm/s (default: the main reading's; with --interpretations, 30)")
    p.add_argument("--accel-mm-s2", type=float, default=None, help="ACCEL = DECEL, mm/s^2 (default 500)")
    p.add_argument("--no-identify", action="store_true", help="design from the paper's model instead of identifying")
    p.add_argument("--no-rrd", action="store_true", help="write no recordings")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--force", action="store_true", help="overwrite the tables, model and recordings the --out folder holds")
    p.add_argument("--interpretations", nargs="?", const="all", default=None, metavar="NAMES",
                   help="also run Table I under each interpretation of the paper's experiment "
                        "(all 18, or comma-separated names; see docs/closed-loop.md)")
    p.add_argument("--calibrate-feed", action="store_true",
                   help="with --interpretations: fit each one's feed on the circles and predict the squares, "
                        "and the other way round (minutes)")
    p.add_argument("--cross-validate", action="store_true",
                   help="with --interpretations: leave each path out, choose the reading, machine and feed on the "
                        "other three, predict it; beside two baselines (about ten minutes)")
    p.set_defaults(func=cmd)
