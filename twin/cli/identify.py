"""``twin identify``: identification of the coupled model from the twin or a logged CSV."""

from __future__ import annotations

import argparse
from typing import Any

from twin import api as twin
from twin.cli.common import seed
from twin.cli.compare import read_logs
from twin.errors import TwinError, arg
from twin.identification import identify_log
from twin.identification.axis import identify_axis
from twin.io import (
    Planned,
    check_distinct,
    check_output_path,
    parse_number,
    split_list,
    write_json_atomic,
)


def _counts(text: str | None) -> int | list[int] | None:
    """``--counts-per-rev N`` or ``N,N``."""
    if text is None:
        return None
    vals = [parse_number(c, where=f"--counts-per-rev: item {k + 1} of {text!r}", whole=True)
            for k, c in enumerate(split_list(text, where="--counts-per-rev"))]
    if len(vals) not in (1, 2) or min(vals) <= 0:
        raise TwinError(f"--counts-per-rev takes one positive whole number or two (x,y); got {text!r}")
    return vals[0] if len(vals) == 1 else vals


def _from_logs(args: argparse.Namespace, machine) -> tuple[dict[str, Any], str]:
    """``--log``: one axis identified from closed-loop logs with their command (twin.identification.axis)."""
    if args.data or args.kind is not None or args.duration_s is not None or args.validation_data:
        raise TwinError("--log identifies from closed-loop logs; --data, --validation-data, --kind and --duration-s "
                        "do not apply with it")
    logs = read_logs(args.log, args.columns)
    vlogs = read_logs(args.validation_log, args.columns) if args.validation_log else []
    result = identify_axis(logs, machine.params, validation=vlogs, axis=args.axis)
    return result.to_dict(), result.text()


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    machine = twin.Machine.from_toml(args.params)
    if args.log:
        if args.out:
            raise TwinError("--out writes the two-axis model file; an axis identified from --log has none")
        return _from_logs(args, machine)
    if args.validation_log:
        raise TwinError("--validation-log applies to --log only")
    counts = _counts(args.counts_per_rev)
    if args.data and (args.kind is not None or args.duration_s is not None):
        raise TwinError("--kind and --duration-s describe a twin experiment; they do not apply with --data")
    if not args.data and (args.validation_data or counts is not None):
        raise TwinError("--validation-data and --counts-per-rev apply to --data only")
    out = check_output_path(args.out, force=args.force, what="model file") if args.out else None
    if out is not None:
        check_distinct([Planned(out, "model file", arg("out"), given=True)])
    if args.data:
        result = identify_log(args.data, counts_per_rev=counts, validation_path=args.validation_data,
                              params=machine.params if args.params else None)
    else:
        result = twin.identify(machine, seed=args.seed, kind=args.kind or "prbs",
                               duration_s=10.0 if args.duration_s is None else args.duration_s)
    if out is not None:
        write_json_atomic(out, result.to_dict())
    return result.to_dict(), result.text() + (f"\nmodel file: {out}" if out is not None else "")


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    p = sub.add_parser("identify", parents=[common], help=help)
    p.add_argument("--kind", choices=("prbs", "multisine", "max_speed_path"), help="excitation of the twin (default prbs)")
    p.add_argument("--duration-s", type=float, help="length of each twin record, s (default 10)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the excitation and encoder noise (default 0)")
    p.add_argument("--data", metavar="CSV", help="identify from logged data (columns: docs/identification.md)")
    p.add_argument("--validation-data", metavar="CSV", help="fresh record for validation (default: the last third of --data)")
    p.add_argument("--counts-per-rev", metavar="N[,N]", help="encoder counts per rev for angles logged in counts")
    p.add_argument("--log", action="append", metavar="FILE",
                   help="instead: a closed-loop log with its command (u_x_v), once or more: one axis identified from "
                        "command and position, beside the model the --params constants give")
    p.add_argument("--validation-log", action="append", metavar="FILE", help="a log --log identification never sees")
    p.add_argument("--columns", metavar="MAP", help="the logs' names for the columns (as twin compare)")
    p.add_argument("--axis", choices=("x", "y"), default="x", help="the axis --log identifies (default x)")
    p.add_argument("--out", metavar="FILE", help="write the model file (JSON, the --json keys) for 'twin design --model'")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.set_defaults(func=cmd)
