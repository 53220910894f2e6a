"""The outputs of one command: all its paths planned and checked together, and a new folder for each run.

Every command collects all the paths it will write before it writes any (:class:`Planned`: tables,
recordings, plots, a store and the files the store keeps beside it) and hands them to
:func:`check_distinct`, which refuses two of them that are one file (resolved: ``./a``, ``a`` and a
symbolic link to ``a`` are one) or one that is a live store's database or side file, in one sentence
naming both. Default outputs go to a new folder of their own each run (:func:`new_run_folder`:
``logs/<command>/<time>/``, ``latest`` pointing at the newest).
"""

from __future__ import annotations

import fnmatch
import os
import stat
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from twin.io.files import OutputError, _stat, check_output_dir, shown, write_text_atomic

# ------------------------------------------------------------------ the outputs of one command


@dataclass(frozen=True)
class Planned:
    """A file a command will write, as :func:`check_distinct` names it.

    Parameters
    ----------
    path : path-like
        The file (with ``pattern``: a glob of the names the work may make there, such as ``s.csv.kept-*``).
    what : str
        What the file is ("recording", "indices table", "sweep database's write-ahead log").
    by : str, optional
        The argument that names the file or that it is derived from (``arg("rrd")``), for the message.
    given : bool
        ``by`` names this very path (``--rrd F``), rather than a path made from it (``<out stem>.rrd``).
    store : bool
        One of a store's own files (its database may exist: it is resumed).
    """

    path: Path
    what: str
    by: str | None = None
    given: bool = False
    pattern: bool = False
    store: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))

    def subject(self) -> str:
        if self.given and self.by:
            return f"{self.by} {shown(self.path)}"
        return f"the {self.what} {shown(self.path)}" + (f" written by {self.by}" if self.by else "")

    def object(self, subject: "Planned") -> str:
        """This output named after ``subject``, its path shown where it is written otherwise."""
        if self.pattern:
            return f"one of the {self.what} {shown(self.path)}" + (f" written by {self.by}" if self.by else "")
        path = f" {shown(self.path)}" if str(self.path) != str(subject.path) or not self.by else ""
        if self.given and self.by:
            return f"the {self.what} of {self.by}{path}"
        return f"the {self.what}{path}" + (f" written by {self.by}" if self.by else "")


def resolved(path: str | Path) -> str:
    """The one name of a file however it is written: absolute, symbolic links followed (dangling ones too)."""
    return os.path.normcase(os.path.realpath(os.path.abspath(path)))


def _identity(path: str) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return (st.st_dev, st.st_ino) if stat.S_ISREG(st.st_mode) else None


SQLITE_SIDE_FILES = {"-wal": "write-ahead log", "-shm": "shared memory", "-journal": "rollback journal",
                     ".lock": "writer lock"}
"""The files SQLite (and the twin's store) keeps beside a database ``<db>``: ``<db><suffix>``."""


def _is_sqlite(path: str) -> bool:
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # never open a FIFO: it would block
            return False
        with open(path, "rb") as fh:
            return fh.read(16) == b"SQLite format 3\x00"
    except OSError:
        return False


def _live_database(path: str) -> tuple[str, str] | None:
    """(database, what) when ``path`` is an existing SQLite database or one of the files beside one."""
    if _is_sqlite(path):
        return path, "database"
    for suffix, what in SQLITE_SIDE_FILES.items():
        if path.endswith(suffix) and _is_sqlite(path[: -len(suffix)]):
            return path[: -len(suffix)], what
    return None


def check_distinct(planned: Iterable[Planned]) -> list[Planned]:
    """Refuse, before any work, two planned outputs that are one file, or one onto a live store's files.

    check_distinct([Planned("s.csv", "sweep table", arg("out"), given=True),
                    Planned("s.rrd", "recording", arg("rrd"), given=True)])

    Paths are compared resolved (:func:`resolved`: ``./a``, ``a`` and a
    symbolic link to ``a`` are one file; two hard links to one existing file
    too); a ``pattern`` entry collides with any other path its glob matches in
    its folder. An output that is not one of a store's files may not be an
    existing SQLite database or the write-ahead log, shared memory, journal or
    lock beside one (it would corrupt a store some command keeps there). The
    refusal is one :class:`OutputError` naming both paths; returns the list.
    """
    items = list(planned)
    seen: list[tuple[Planned, str, tuple[int, int] | None]] = []
    for o in items:
        key = resolved(o.path)
        ident = None if o.pattern else _identity(key)
        for p, pkey, pident in seen:
            if o.pattern and p.pattern:
                continue
            if o.pattern or p.pattern:
                pat, okey = (o, pkey) if o.pattern else (p, key)
                hit = (os.path.dirname(okey) == resolved(pat.path.parent)
                       and fnmatch.fnmatchcase(os.path.basename(okey), os.path.normcase(pat.path.name)))
            else:
                hit = key == pkey or (ident is not None and ident == pident)
            if hit:
                if o.pattern or p.pattern:
                    subject, obj = (p, o) if o.pattern else (o, p)
                else:
                    subject, obj = (o, p) if o.given or not p.given else (p, o)
                raise OutputError(f"{subject.subject()} is also {obj.object(subject)}; give each output its own path")
        if not o.store and not o.pattern:
            live = _live_database(key)
            if live is not None:
                db, part = live
                text = str(o.path)
                suffix = key[len(db):]
                db_shown = shown(text[: -len(suffix)] if suffix and text.endswith(suffix) else db)
                thing = ("an existing SQLite database" if part == "database"
                         else f"the {part} of the SQLite database {db_shown}")
                raise OutputError(f"{o.subject()} is {thing} (a store's file: writing it would corrupt the store); "
                                  f"give each output its own path")
        seen.append((o, key, ident))
    return items


# ------------------------------------------------------------------ a new folder for each run's default outputs

LATEST = "latest"
"""The name, in a command's folder of runs, of the link (or text file) naming the newest run."""


def run_stamp() -> str:
    """A run folder's name: the UTC time to the second (``20250131T120000Z``)."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())


def new_run_folder(base: str | Path) -> Path:
    """Make a new folder ``<base>/<time>/`` for one run's default outputs; point ``<base>/latest`` at it.

    folder = new_run_folder("logs/reproduce")   # logs/reproduce/20250131T120000Z/, then ...Z-2/ in the same second

    The folder is made with an exclusive ``mkdir`` (two runs in the same
    second get ``-2``, ``-3``, ...), so no run ever writes into another's;
    ``base`` and its parent are made if missing (their own parent must
    exist). ``latest`` is a relative symbolic link replaced atomically (a
    text file holding the name where links cannot be made). Call it after
    every input check: a refused input must not leave a folder behind.
    """
    base = Path(base)
    for folder, what in ((base.parent, "log folder"), (base, "folder of runs")):
        if str(folder) in ("", ".") or _stat(folder, what) is not None:
            continue
        try:
            folder.mkdir(exist_ok=True)  # another run may make it at the same moment
        except OSError:
            pass  # said in one sentence just below
    check_output_dir(base.parent, what="log folder")
    check_output_dir(base, what="folder of runs")
    stamp, n = run_stamp(), 1
    while True:
        name = stamp if n == 1 else f"{stamp}-{n}"
        try:
            (base / name).mkdir()
            break
        except FileExistsError:
            n += 1
        except OSError as exc:
            raise OutputError(f"cannot create the run folder {shown(base / name)}: {exc.strerror}") from None
    _point_latest(base, name)
    return base / name


def _point_latest(base: Path, name: str) -> None:
    link = base / LATEST
    tmp = base / f".{LATEST}.{os.getpid()}.{time.monotonic_ns()}.tmp"
    try:
        os.symlink(name, tmp)
        os.replace(tmp, link)
        return
    except OSError:
        try:
            os.unlink(tmp)
        except OSError:
            pass
    try:
        if os.path.islink(link):
            os.unlink(link)
        write_text_atomic(link, name + "\n")
    except (OSError, OutputError):  # pragma: no cover - a folder that lets us make the run but not this file
        pass


def latest_run(base: str | Path) -> Path | None:
    """The newest run folder under ``base`` as ``latest`` names it (a link or a text file), or None."""
    link = Path(base) / LATEST
    try:
        name = os.readlink(link)
    except OSError:
        try:
            name = link.read_text(encoding="utf-8").strip()
        except OSError:
            return None
    return Path(base) / name
