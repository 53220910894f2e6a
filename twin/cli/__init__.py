"""The ``twin`` command line: parse, call the library, print.

Every command takes ``--json`` (the machine-readable result alone on stdout)
and ``--params FILE``. Bad input is one line on stderr and exit code 2. Each
command lives in its own module of this package, with ``add_parser(sub,
common)`` and ``cmd(args) -> (result, text)``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import warnings
from typing import Any, Callable

# The command line never renders with MuJoCo (its viewer is Rerun's, in a browser). Unless the user chose a GL
# backend, MuJoCo's is left out: at import it looks for libglfw (30 ms a process, and in every worker process a
# sweep or study spawns, which inherit this).
os.environ.setdefault("MUJOCO_GL", "disable")

from twin.cli.common import EXIT_BAD_INPUT, Parser, write_stdout  # noqa: E402
from twin.errors import TwinError
from twin.loop.errors import USER_ERRORS
from twin.machine.params import ParamsWarning

COMMANDS = {
    "model": "linearise the twin at rest (friction off): A, B, C, D, the physical model, the drive train",
    "identify": "excite the twin (or read --data CSV) and identify the model",
    "design": "pole placement, energy and modified LQR, servo gains",
    "run": "one closed-loop run on the twin",
    "plan": "a G-code part program through the look-ahead planner (no physics)",
    "compare": "the twin on a measured log's reference, against the log",
    "calibrate": "fit parameters of the twin to a measured log (tracking-error mismatch)",
    "reproduce": "the main job: identify, design, Table I on the twin",
    "sweep": "friction-sensitivity grid of closed-loop runs (resumable)",
    "sensitivity": "global sensitivity study (Sobol' or Morris) of parameters on closed-loop KPIs",
    "ballbar": "ISO 230-4 ballbar test (CW and CCW) on the twin or a measured trace, with the diagnosis",
    "tune": "tune a controller's gains on a task (ballbar, part program, log) under margin constraints (resumable)",
    "export": "write a controller's gains for LinuxCNC (INI + HAL) or a Trio MC206X (TrioBASIC)",
    "view": "open a recording (.rrd) in Rerun's viewer",
}
"""Every command with its line of help, in the order ``twin --help`` lists them; each lives in ``twin/cli/<name>.py``."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command (``command=None``), or of one with the others listed by name and help (``""``: none).

    A command's module (and the library it calls) is imported only when that command is parsed, so that
    ``twin --help`` and each command load no more than they use.
    """
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="print the machine-readable result alone on stdout")
    common.add_argument("--params", metavar="FILE", help="parameter file (TOML); default: the paper's machine")

    parser = Parser(prog="twin", description="Digital twin of a ball-screw XY CNC table (Sabau & Dobra 2018).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for name, help in COMMANDS.items():
        if command in (None, name):
            importlib.import_module(f"twin.cli.{name}").add_parser(sub, common, help)
        else:
            sub.add_parser(name, help=help)
    return parser


def _command(argv: list[str]) -> str | None:
    """The command ``argv`` names (its first word), or None (``twin --help``, a typo)."""
    return argv[0] if argv and argv[0] in COMMANDS else None


def _emit(args: argparse.Namespace, result: dict[str, Any], text: str) -> None:
    write_stdout(json.dumps(result, indent=2) + "\n" if args.json else text.rstrip("\n") + "\n")


def _quiet_mujoco() -> None:
    """MuJoCo prints its warnings on stdout, which would break --json; the twin
    reads MuJoCo's warning counters after every servo tick and reports them
    as errors itself."""
    from twin.machine.sim import (
        quiet_mujoco_warnings,  # loads MuJoCo: only once a command runs
    )

    quiet_mujoco_warnings()


def _one_line_warnings() -> None:
    """The twin's own warnings (implausible parameters) as one line on stderr, like its errors."""

    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, ParamsWarning):
            print(f"twin: warning: {message}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def _message(exc: Exception) -> str:
    """An error's sentence as the command line says it (flags, not the library's keywords)."""
    return exc.cli_message() if isinstance(exc, TwinError) else str(exc)


def main(argv: list[str] | None = None) -> int:
    """Run the ``twin`` command line; return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser(_command(argv) or "")  # no command: every one listed, none loaded
    except USER_ERRORS as exc:  # pragma: no cover - a command module refusing at import
        print(f"twin: error: {_message(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    _quiet_mujoco()
    _one_line_warnings()
    try:
        args = parser.parse_args(argv)
        func: Callable[[argparse.Namespace], tuple[dict[str, Any], str]] = args.func
        result, text = func(args)
        _emit(args, result, text)
        return 0
    except USER_ERRORS as exc:
        print(f"twin: error: {_message(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:  # a sweep's SIGTERM arrives as one too (exit_code 143)
        print("twin: interrupted", file=sys.stderr)
        return getattr(exc, "exit_code", 130)
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
