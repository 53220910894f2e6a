"""What every command shares: the argument parser class, argument types, the design model and defaults."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from twin.errors import TwinError
from twin.io import OutputError, new_run_folder, parse_number, split_list
from twin.loop.registry import own_model
from twin.machine.machine import LinearModel

EXIT_BAD_INPUT = 2


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2 (no usage dump), the twin's strict numbers and no flag twice.

    ``type=float`` and ``type=int`` are read as :func:`number` and :func:`whole`
    (Python's own accept ``1_000``, ``１０``, ``nan``); an option that takes a
    value, given twice, is refused instead of keeping the last (``action="append"``
    options are meant to repeat).
    """

    def add_argument(self, *args, **kwargs):
        kwargs["type"] = {float: number, int: whole}.get(kwargs.get("type"), kwargs.get("type"))
        if kwargs["type"] is None:
            del kwargs["type"]
        return super().add_argument(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        if args is not None:
            check_no_repeats(self, list(args))
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> None:  # pragma: no cover - exercised through main()
        raise TwinError(f"{message} (see '{self.prog} --help')")


def check_no_repeats(parser: argparse.ArgumentParser, argv: list[str]) -> None:
    """Refuse an option that stores one value given twice (``--free a --free b`` would keep ``b`` silently)."""
    single = {s: a for a in parser._actions if isinstance(a, argparse._StoreAction) for s in a.option_strings}
    seen: dict[str, str] = {}
    for word in argv:
        if word == "--":
            break
        flag = word.split("=", 1)[0]
        action = single.get(flag)
        if action is None:
            continue
        if action.dest in seen:
            also = f" (also as {seen[action.dest]})" if seen[action.dest] != flag else ""
            raise TwinError(f"{flag} is given twice{also}; give it once"
                            + (" (a comma-separated list where it takes several)" if action.type in (floats, names)
                               else "") + f" (see '{parser.prog} --help')")
        seen[action.dest] = flag


def number(text: str) -> float:
    """A flag's finite number (:func:`twin.io.parse_number`: ASCII decimal, no ``1_000``, ``１０``, ``nan``)."""
    try:
        return parse_number(text, where="")
    except TwinError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def whole(text: str) -> int:
    """A flag's whole number (ASCII digits and a sign only)."""
    try:
        return parse_number(text, where="", whole=True)
    except TwinError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def floats(text: str) -> list[float]:
    """Comma-separated finite numbers; an empty item (``1,,2``) refused, naming it."""
    try:
        return [parse_number(v, where=f"item {k + 1} of {text!r}")
                for k, v in enumerate(split_list(text, where=""))]
    except TwinError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


MAX_SEED = 2**63 - 1
"""Largest seed: the sweep table stores seeds as 64-bit integers."""


def seed(text: str) -> int:
    try:
        seed = parse_number(text, where="", whole=True)
    except TwinError:
        seed = -1
    if not 0 <= seed <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a whole number from 0 to 2**63 - 1; got {text!r}")
    return seed


def add_max_sim_hours(p: argparse.ArgumentParser) -> None:
    """``--max-sim-hours H``: the cap on a command's total simulated machine time (twin.loop.budget)."""
    from twin.loop.budget import DEFAULT_MAX_SIM_HOURS

    p.add_argument("--max-sim-hours", dest="max_sim_hours", type=float, metavar="H",
                   help=f"run even if the job simulates more than {DEFAULT_MAX_SIM_HOURS:g} h of machine time in "
                        f"total, up to H hours (the estimate is checked before any run)")


def matrix(M: np.ndarray) -> list:
    return np.round(np.asarray(M, float), 12).tolist()


def load_design_model(args: argparse.Namespace, params=None):
    """The model to design from: ``--model FILE`` (identification output), else the machine's own first-order model
    (:func:`twin.loop.registry.own_model`: the paper's eq. 17 for the paper's machine)."""
    if getattr(args, "model", None):
        return LinearModel.from_file(args.model)
    if params is None:
        return LinearModel.paper()
    A, B, C, source = own_model(params)
    if source == "paper":
        return LinearModel.paper()
    return LinearModel(A, B, C, np.zeros((2, 2)), source=f"the first-order model of {args.params or 'the machine'}")


def square(values: list[float] | None, n: int, name: str):
    if values is None:
        return None
    if len(values) == n:
        return np.diag(values)
    if len(values) == n * n:
        return np.array(values).reshape(n, n)
    raise TwinError(f"--{name} takes {n} diagonal entries or {n * n} entries row by row; got {len(values)}")


def check_pole_half_plane(poles: list[float], allow_unstable: bool) -> None:
    """Refuse requested poles outside the open left half-plane unless the user forces them."""
    bad = [p for p in poles if p >= 0.0]
    if bad and not allow_unstable:
        raise TwinError(f"--poles: {', '.join(f'{p:g}' for p in bad)} rad/s is not in the left half-plane (Re < 0), "
                        f"so the closed loop would be unstable; pass --allow-unstable to design it anyway")


LOG_FOLDER = Path("logs")
"""Where the commands' default outputs go: ``logs/<command>/<time>/`` (a new folder each run), and the
resumable stores (``logs/sweep.parquet``, ``logs/sensitivity.parquet``)."""


def run_folder(args: argparse.Namespace) -> Path:
    """This run's own new folder for the command's default outputs, ``logs/<command>/<time>/``, made at the first
    call (:func:`twin.io.new_run_folder`: unique, ``logs/<command>/latest`` pointing at it; call after every input
    check, so that a refused input leaves no folder behind)."""
    folder = getattr(args, "run_folder_", None)
    if folder is None:
        folder = new_run_folder(LOG_FOLDER / args.command)
        args.run_folder_ = folder
    return folder


def default_rrd(args: argparse.Namespace, name: str) -> Path:
    """``logs/<command>/<time>/<name>``: a default output of this run, in its own new folder (:func:`run_folder`)."""

    return run_folder(args) / name


def planned_default(args: argparse.Namespace, name: str) -> Path:
    """Where :func:`default_rrd` will put ``name``, for :func:`twin.io.check_distinct` before the folder is made."""
    return LOG_FOLDER / args.command / "<this run>" / name


def distinct_names(names: Sequence[str]) -> list[str]:
    """``names`` with a repeated one numbered (``compare_log.rrd``, ``compare_log-2.rrd``): default outputs of one
    run never share a file."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen[n] = seen.get(n, 0) + 1
        stem, dot, ext = n.rpartition(".")
        out.append(n if k == 1 else (f"{stem}-{k}.{ext}" if dot else f"{n}-{k}"))
    return out


def names(text: str) -> list[str]:
    """Comma-separated names, each once; an empty item (``a,,b``) or a name twice refused, naming it."""
    try:
        return split_list(text, where="", unique=True)
    except TwinError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def note(text: str) -> None:
    """A ``twin: note:`` line on stderr (a long command's news, such as a resumed sweep)."""
    print(f"twin: note: {text}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def resumable(what: str, rows: str, out) -> Iterator[None]:
    """Inside, any sequence of Ctrl-C or SIGTERM stops a resumable command once, cleanly, saying where its rows are.

    with resumable("sweep", "points", args.out or DEFAULT_OUT): ...
    """

    from twin.sweep import interrupts

    try:
        with interrupts():
            yield
    except KeyboardInterrupt:
        print(f"twin: {what} interrupted; the finished {rows} are saved in {str(out)!r} and its database "
              f"(run the same command again to finish it)", file=sys.stderr)
        # The process is ending: later signals must not kill it while the interpreter shuts down (Python
        # restores the default handlers then, but keeps SIG_IGN), so its exit code stays 130 or 143.
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_IGN)
        raise


def _silence_stdout() -> None:
    # The interpreter flushes stdout again at exit; pointed at /dev/null that flush cannot fail a second time.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # pragma: no cover - stdout without a file descriptor
        pass


def write_stdout(text: str) -> bool:
    """Write ``text`` to standard output and flush it.

    Returns False when the reader went away (a closed pipe, e.g. ``| head``),
    which is not an error. A full device (``> /dev/full``) or another write
    error raises one :class:`OutputError` sentence; either way nothing is left
    for the interpreter's own flush at exit to fail on.
    """
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
        return False
    except OSError as exc:
        _silence_stdout()
        raise OutputError(f"cannot write the result to standard output: {exc.strerror or exc}") from None
    return True
