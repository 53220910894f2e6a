"""``twin view``: open a recording in Rerun's viewer."""

from __future__ import annotations

import argparse
import sys
from typing import Any


def cmd(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from twin.recording import viewer

    def say(text: str) -> None:  # the address goes to stderr with --json, whose stdout is the result alone
        print(text, file=sys.stderr if args.json else sys.stdout, flush=True)

    result = viewer.view(args.file, web=args.web, port=args.port, no_browser=args.no_browser, timeout_s=args.timeout,
                         say=say)
    if result["viewer"] == "native":
        return result, f"Opened {result['rrd']} in Rerun's native viewer (process {result['pid']})."
    return result, f"Stopped serving {result['rrd']}."


def add_parser(sub, common: argparse.ArgumentParser, help: str) -> None:
    p = sub.add_parser("view", parents=[common], help=help,
                       description="Opens Rerun's native viewer when a display is available; otherwise (or with "
                       "--web) serves the file with Rerun's bundled web viewer on localhost and prints the address.")
    p.add_argument("file", metavar="FILE", help="a recording written by 'twin run' or 'twin reproduce' (logs/<command>/<time>/*.rrd)")
    p.add_argument("--web", action="store_true", help="use the web viewer even when a display is available")
    p.add_argument("--port", type=int, help="port of the web viewer's page (default: a free port)")
    p.add_argument("--no-browser", action="store_true", help="with --web: print the address, open no browser")
    p.add_argument("--timeout", type=float, metavar="SECONDS", help="stop serving after this long (default: at Ctrl-C)")
    p.set_defaults(func=cmd)
