"""Files in and out, checked the same way everywhere: one function per check.

Outputs are checked before any work (:func:`check_output_path`,
:func:`check_output_dir`: a missing or unwritable folder, a name longer than
the file system allows, an existing file without ``--force``) and written
atomically (:func:`atomic_path`): content goes to a temporary file in the
destination folder, renamed over the destination only when complete, so a
run never leaves a partial file behind.

Every command also collects all the paths it will write before it writes
any (:class:`Planned`: tables, recordings, plots, a store and the files the
store keeps beside it) and hands them to :func:`check_distinct`, which
refuses two of them that are one file (resolved: ``./a``, ``a`` and a
symbolic link to ``a`` are one) or one that is a live store's database or
side file, in one sentence naming both. Default outputs go to a new folder
of their own each run (:func:`new_run_folder`: ``logs/<command>/<time>/``,
``latest`` pointing at the newest).

Inputs are checked before they are read (:func:`check_input_file`: missing,
a folder, not a regular file — a FIFO would block the reader forever — or a
name too long) and read through :func:`read_input_text`, :func:`read_toml`
and :func:`read_json`, which turn undecodable bytes and nesting deep enough
to exhaust Python's recursion into one sentence naming the file. Messages
quote values with :func:`brief`, which bounds their length and depth.
:func:`read_csv` is the one reader of
every CSV table the product reads (closed-loop logs, identification data,
ballbar traces): the file's checks, then a :class:`CsvTable` whose columns
are read as checked numbers (:meth:`CsvTable.numbers`), each refusal naming
the line and the column. What a table's numbers may be is checked in one place
for every reader and format: :func:`check_values` (finite, within the bound of
the column's :class:`Quantity`: :data:`POSITION_MM`, :data:`COMMAND_V`, ...) and
:func:`check_sample_period` (increasing, 1 µs to 1 s).
"""

from __future__ import annotations

import csv
import difflib
import errno
import fnmatch
import json
import math
import os
import re
import reprlib
import stat
import tempfile
import time
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from twin.errors import TwinError, arg

TWIN_VERSION = "0.1.0"
"""The twin's version (``twin.__version__``, pyproject's): on the lowest floor so every study's id can carry it."""


class OutputError(TwinError):
    """An output path cannot be written."""


# ------------------------------------------------------------------ quoting

_BRIEF = reprlib.Repr()
_BRIEF.maxlevel = 3
_BRIEF.maxstring = 60
_BRIEF.maxother = 60
_BRIEF.maxlist = _BRIEF.maxtuple = _BRIEF.maxdict = _BRIEF.maxset = 6
_BRIEF.maxlong = 40


def brief(value: Any) -> str:
    """``repr(value)`` bounded in length and nesting depth, for messages (a 1000-deep list stays one short line)."""
    return _BRIEF.repr(value)


def shown(path: str | Path) -> str:
    """A path quoted for a message, its middle elided when it is longer than 120 characters."""
    text = str(path)
    if len(text) <= 120:
        return repr(text)
    return repr(text[:60] + "…" + text[-40:]) + f" ({len(text)} characters)"


# ------------------------------------------------------------------ names and folders


def _name_max(folder: Path) -> tuple[int, int]:
    """(longest file name, longest path) in bytes the file system of ``folder`` allows."""
    try:
        return os.pathconf(folder, "PC_NAME_MAX"), os.pathconf(folder, "PC_PATH_MAX")
    except (OSError, ValueError):  # pragma: no cover - file systems without pathconf
        return 255, 4096


def check_name(path: str | Path, *, what: str = "output file", extra: int = 0) -> Path:
    """Refuse an output path whose name (plus ``extra`` bytes of a derived name) or whole path is too long.

    Called with the folder known to exist. ``extra`` is how many bytes a file
    written beside it adds to the name (``<out>.sqlite-wal`` adds 11).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    name_max, path_max = _name_max(folder)
    n = len(os.fsencode(path.name)) + extra
    if n > name_max:
        grown = f" with the {extra} bytes of the files written beside it" if extra else ""
        raise OutputError(f"the name of {what} {shown(path)} is {n} bytes long{grown}; the file system allows "
                          f"{name_max}: choose a shorter name")
    full = len(os.fsencode(os.path.abspath(path))) + extra
    if full >= path_max:
        raise OutputError(f"the path of {what} {shown(path)} is {full} bytes long; the file system allows "
                          f"{path_max - 1}: choose a shorter path")
    return path


def _stat(path: Path, what: str) -> os.stat_result | None:
    """``os.stat`` of an output path: None if it does not exist, one sentence for any other failure."""
    try:
        return os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise OutputError(f"the name of {what} {shown(path)} is longer than the file system allows; "
                              f"choose a shorter name") from None
        raise OutputError(f"cannot use {what} {shown(path)}: {exc.strerror}") from None


def _writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder``: asked of the file system itself, since
    permission bits do not tell for root or a read-only mount."""
    if not os.access(folder, os.W_OK | os.X_OK):
        return False
    try:
        fd, probe = tempfile.mkstemp(prefix=".twin-write-check.", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


def _refuse_dangling(path: Path, st: os.stat_result | None, what: str) -> None:
    """A symbolic link whose target does not exist, refused as what it is (writing would replace the link)."""
    if st is not None:
        return
    try:
        target = os.readlink(path)
    except OSError:
        return
    raise OutputError(f"{what} {shown(path)} is a dangling symbolic link (to {shown(target)}, which does not exist); "
                      f"remove the link or give the path of a file")


def check_output_path(path: str | Path, *, force: bool = False, what: str = "output file", extra: int = 0) -> Path:
    """Refuse an output path before any work: missing or unwritable folder, a name too long,
    a folder or anything but a regular file in its place, an existing file without ``force``."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    st = _stat(path, what)
    _refuse_dangling(path, st, what)
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{what} {shown(path)} is a folder; expected a file path")
    fst = _stat(folder, f"the folder of {what}")
    if fst is None or not stat.S_ISDIR(fst.st_mode):
        raise OutputError(f"the folder of {what} {shown(path)} does not exist; create it or choose another path")
    check_name(path, what=what, extra=extra)
    if not _writable(folder):
        raise OutputError(f"the folder of {what} {shown(path)} is not writable; choose another path")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{what} {shown(path)} is {_kind(st.st_mode)}, not a regular file; choose another path")
    if st is not None and not force:
        raise OutputError(f"{what} {shown(path)} already exists; pass {arg('force=True', '--force')} to overwrite it")
    return path


def check_output_dir(path: str | Path, *, what: str = "output folder") -> Path:
    """Create an output folder if needed (its parent must exist) and check it is writable."""
    path = Path(path)
    st = _stat(path, what)
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{what} {shown(path)} is a file; expected a folder")
    if st is None:
        parent = path.parent if str(path.parent) else Path(".")
        pst = _stat(parent, f"the parent of {what}")
        if pst is None or not stat.S_ISDIR(pst.st_mode):
            raise OutputError(f"the parent of {what} {shown(path)} does not exist; create it or choose another folder")
        check_name(path, what=what)
        try:
            path.mkdir()
        except OSError as exc:
            raise OutputError(f"cannot create {what} {shown(path)}: {exc.strerror}") from None
    if not _writable(path):
        raise OutputError(f"{what} {shown(path)} is not writable; choose another folder")
    return path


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


# ------------------------------------------------------------------ writing


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | Path, *, durable: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success, delete it on failure.

    With ``durable`` the file and its folder are fsync'd around the rename, so
    the new content survives a power cut once this returns.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        # The temporary name is bounded: a destination name near the file system's limit must not overflow it.
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:100]}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OutputError(f"cannot write {shown(path)}: {exc.strerror}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp makes the file private (0600); give it the usual permissions.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)
    try:
        yield tmp_path
        if durable:
            with open(tmp_path, "rb") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp_path, path)
        if durable:
            _fsync_dir(folder)
    except BaseException as exc:
        tmp_path.unlink(missing_ok=True)
        if isinstance(exc, OSError):  # e.g. the disk filled up while writing
            raise OutputError(f"cannot write {shown(path)}: {exc.strerror or exc}") from None
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json_atomic(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    return write_text_atomic(path, json.dumps(obj, indent=2) + "\n")


# ------------------------------------------------------------------ reading


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISDIR(mode):
        return "a folder"
    return "not a regular file"


def _input_error(exc: OSError, what: str, path: Path, expected: str, error: type[TwinError]) -> TwinError:
    if isinstance(exc, (FileNotFoundError, NotADirectoryError)):
        return error(f"{what} {shown(path)} not found; expected {expected}")
    if isinstance(exc, IsADirectoryError):
        return error(f"{what} {shown(path)} is a folder; expected {expected}")
    if exc.errno == errno.ENAMETOOLONG:
        return error(f"the name of {what} {shown(path)} is longer than the file system allows; expected {expected}")
    return error(f"cannot read {what} {shown(path)}: {exc.strerror or exc}")


def _check_mode(mode: int, what: str, path: Path, expected: str, error: type[TwinError]) -> None:
    if stat.S_ISDIR(mode):
        raise error(f"{what} {shown(path)} is a folder; expected {expected}")
    if not stat.S_ISREG(mode):
        raise error(f"{what} {shown(path)} is {_kind(mode)}, not a regular file; expected {expected}")


def check_input_file(path: str | Path, *, what: str, expected: str, error: type[TwinError] = TwinError) -> Path:
    """Refuse, before anything reads it, an input that is missing, a folder or not a regular file.

    A FIFO, a socket or a device is refused without being opened (opening a
    FIFO blocks until a writer comes); a name longer than the file system
    allows is one sentence too.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise _input_error(exc, what, path, expected, error) from None
    _check_mode(st.st_mode, what, path, expected, error)
    return path


def read_input_bytes(path: str | Path, *, what: str, expected: str, error: type[TwinError] = TwinError) -> bytes:
    """The bytes of an input file, refused in one sentence if it is not a readable regular file.

    Opened without blocking and checked on the open descriptor, so a FIFO put
    in the file's place between a check and the read cannot block either.
    """
    path = Path(path)
    check_input_file(path, what=what, expected=expected, error=error)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise _input_error(exc, what, path, expected, error) from None
    try:
        _check_mode(os.fstat(fd).st_mode, what, path, expected, error)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    except OSError as exc:
        raise _input_error(exc, what, path, expected, error) from None
    finally:
        os.close(fd)


def read_input_text(path: str | Path, *, what: str, expected: str, error: type[TwinError] = TwinError) -> str:
    """The UTF-8 text of an input file, or one clear ``error`` naming ``what`` and the ``expected`` format."""
    data = read_input_bytes(path, what=what, expected=expected, error=error)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{what} {shown(path)} is not UTF-8 text; expected {expected}") from None


def read_toml(path: str | Path, *, what: str, error: type[TwinError] = TwinError) -> dict[str, Any]:
    """A TOML file as a mapping, or one clear ``error``."""

    text = read_input_text(path, what=what, expected="a TOML file", error=error)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {shown(path)} is not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{what} {shown(path)} nests arrays or tables too deeply to read; expected a TOML file "
                    f"of a few levels") from None
    except ValueError:  # Python's own limit on the digits of an integer it converts (4300)
        m = re.search(r"[0-9_]{4000,}", text)
        line = f" (line {text.count(chr(10), 0, m.start()) + 1})" if m else ""
        raise error(f"{what} {shown(path)} holds a number of thousands of digits{line}; expected a number a TOML "
                    f"file can hold (integers from -2**63 to 2**63 - 1, or a float such as 1e30)") from None
    _check_toml_integers(data, (), f"{what} {shown(path)}", error)
    return data


_INT64 = (-(2**63), 2**63 - 1)


def _check_toml_integers(value: Any, key: tuple[str, ...], name: str, error: type[TwinError]) -> None:
    """Refuse an integer TOML cannot hold (TOML's are 64-bit): no reader downstream then meets a 400-digit one."""
    if isinstance(value, dict):
        for k, v in value.items():
            _check_toml_integers(v, (*key, str(k)), name, error)
    elif isinstance(value, list):
        for v in value:
            _check_toml_integers(v, key, name, error)
    elif isinstance(value, int) and not isinstance(value, bool) and not _INT64[0] <= value <= _INT64[1]:
        where = (f"[{'.'.join(key[:-1])}] " if len(key) > 1 else "") + (key[-1] if key else "a value")
        raise error(f"{name}: {where} is an integer of {len(str(abs(value)))} digits; expected a number a TOML "
                    f"file can hold (integers from -2**63 to 2**63 - 1, or a float such as 1e30)")


def read_json(path: str | Path, *, what: str, expected: str, error: type[TwinError] = TwinError) -> Any:
    """A JSON file's value, or one clear ``error`` (not JSON, not UTF-8, nested too deeply to read)."""
    text = read_input_text(path, what=what, expected=expected, error=error)
    return parse_json(text, what=f"{what} {shown(path)}", expected=expected, error=error)


def parse_json(text: str, *, what: str, expected: str, error: type[TwinError] = TwinError) -> Any:
    """``json.loads`` with its failures as one ``error`` sentence starting with ``what``."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{what} is not valid JSON: {exc.msg} at line {exc.lineno}; expected {expected}") from None
    except RecursionError:
        raise error(f"{what} nests arrays or objects too deeply to read; expected {expected}") from None


# ------------------------------------------------------------------ numbers and lists in text

# The one grammar of a number written in text (CSV fields, G-code words, flags, configuration files): ASCII
# digits with an optional sign, point and exponent. Python's float() and int() also take "1_000", full-width or
# Arabic-Indic digits, "0x10" (int(x, 0)), inner spaces' neighbours and "infinity"; none of those is a number here.
DECIMAL = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)"
"""A decimal without exponent (what G-code words take)."""
NUMERAL = DECIMAL + r"(?:[eE][+-]?[0-9]+)?"
"""A decimal with an optional exponent."""
NOT_FINITE = r"[+-]?(?:nan|inf|infinity)"
"""The words for NaN and infinity (case-insensitive): read only to be refused in their own sentence."""
_WHOLE_TEXT = re.compile(r"[+-]?[0-9]+")
_NUMBER_TEXT = re.compile(NUMERAL)
_NOT_FINITE_TEXT = re.compile(NOT_FINITE, re.IGNORECASE)
MAX_DIGITS = 40
"""Longest run of digits a whole number may have (2**63 has 19; a 400-digit integer is a mistake)."""


def parse_number(text: Any, *, where: str, error: type[TwinError] = TwinError, whole: bool = False) -> float | int:
    """A finite number from text written in the one grammar (:data:`NUMERAL`), or one ``error`` naming ``where``.

    v = parse_number(" -1.5e-3 ", where="--feed-mm-s")       # -0.0015
    n = parse_number("12", where="--lookahead", whole=True)  # 12 (an int)

    Leading and trailing blanks are allowed; ``1_000``, ``１２``, ``0x10``,
    ``1e5_0``, ``1 2``, ``true`` are refused; ``nan`` and ``inf`` (or a
    numeral beyond the float range, ``1e999``) are refused as not finite.
    With ``whole`` only digits and a sign are a number (no point, no exponent).
    """
    s = text.strip(" \t\r\n") if isinstance(text, str) else None
    lead = f"{where}: " if where else ""
    if whole:
        if s is None or not _WHOLE_TEXT.fullmatch(s):
            raise error(f"{lead}{brief(text)} is not a whole number; expected ASCII digits such as 12")
        if len(s.lstrip("+-")) > MAX_DIGITS:
            raise error(f"{lead}a whole number of {len(s.lstrip('+-'))} digits; expected at most {MAX_DIGITS}")
        return int(s)
    if s is not None and _NUMBER_TEXT.fullmatch(s):
        v = float(s)
        if math.isfinite(v):
            return v
        raise error(f"{lead}{brief(text)} is beyond the range of a float (about 1.8e308); expected a finite number")
    if s is not None and _NOT_FINITE_TEXT.fullmatch(s):
        raise error(f"{lead}{brief(s)} is not finite; expected a finite number")
    raise error(f"{lead}{brief(text)} is not a number; expected ASCII decimal digits such as 12, -0.5 or 1e-3")


def split_list(text: str, *, where: str, error: type[TwinError] = TwinError, unique: bool = False) -> list[str]:
    """The items of a comma-separated list, stripped; an empty item (``1,,2``, ``1,``, ``,1``), an empty list or,
    with ``unique``, an item given twice refused in one ``error`` naming ``where`` and the item."""
    lead = f"{where}: " if where else ""
    items = [v.strip() for v in str(text).split(",")]
    if not any(items):
        raise error(f"{lead}expected a comma-separated list; got {brief(text)}")
    for k, v in enumerate(items):
        if not v:
            raise error(f"{lead}item {k + 1} of {brief(text)} is empty; expected items separated by single commas")
    if unique:
        check_unique(items, where=where, error=error)
    return items


def check_unique(items: Sequence[Any], *, where: str, error: type[TwinError] = TwinError) -> None:
    """Refuse a list that holds an item twice, naming it (a repeated name is a mistake, not an override)."""
    seen: set = set()
    for v in items:
        if v in seen:
            raise error(f"{where + ': ' if where else ''}{brief(v)} is given twice; expected each once")
        seen.add(v)


# ------------------------------------------------------------------ CSV tables

_NUMERAL = re.compile(r"\s*" + NUMERAL + r"\s*")
_NOT_FINITE = re.compile(r"\s*" + NOT_FINITE + r"\s*", re.IGNORECASE)
MIN_SAMPLE_PERIOD_S = 1e-6
MAX_SAMPLE_PERIOD_S = 1.0
"""The sample periods a table's time column may have, s: from a 1 MHz logger to 1 Hz; outside, the time
column is in another unit (the drives' time constants are tens of ms)."""


@dataclass(frozen=True, eq=False)
class CsvTable:
    """A CSV table as :func:`read_csv` read it: the header (lower case), the rows' fields and their lines.

    Attributes
    ----------
    source : str
        The file.
    what : str
        What the file is, for messages ("log", "data file", "ballbar trace").
    header : tuple of str
    rows : list of list of str
        The fields of every data row, as many as the header's.
    lines : (N,) ndarray of int
        Each row's line in the file (1-based).
    error : type
        The error its refusals raise.
    """

    source: str
    what: str
    header: tuple[str, ...]
    rows: list
    lines: np.ndarray
    error: type[TwinError] = TwinError

    def __post_init__(self) -> None:
        object.__setattr__(self, "_fields_checked", False)

    @property
    def name(self) -> str:
        return f"{self.what} {shown(self.source)}"

    def where(self, k: int, column: str | None = None) -> str:
        """``line N of <what> '<file>'`` (and ``, column 'c'``) for row ``k``."""
        return f"line {self.lines[k]} of {self.name}" + (f", column {column!r}" if column is not None else "")

    def has(self, column: str) -> bool:
        return column in self.header

    def require(self, columns: Sequence[str], expected: str, *, error: type[TwinError]) -> None:
        """Refuse the first of ``columns`` missing, naming the closest column there is (a misspelling)."""
        for c in columns:
            if c not in self.header:
                others = [h for h in self.header if h not in columns]
                close = difflib.get_close_matches(c, others, n=1, cutoff=0.6)
                hint = f" (is {close[0]!r} a misspelling of it?)" if close else ""
                raise error(f"{self.name} has no column {c!r}{hint}; expected {expected}; got {', '.join(self.header)}")

    def text(self, column: str) -> list[str]:
        """A column's fields, stripped (every row first checked to have the header's number of fields)."""
        if not self._fields_checked:
            for k, row in enumerate(self.rows):
                if len(row) != len(self.header):
                    raise self.error(f"{self.where(k)} has {len(row)} fields; expected {len(self.header)} as in the "
                                     f"header")
            object.__setattr__(self, "_fields_checked", True)
        j = self.header.index(column)
        return [row[j].strip() for row in self.rows]

    def numbers(self, column: str, *, error: type[TwinError]) -> np.ndarray:
        """A column as finite numbers; the first field that is not one refused by its line."""
        fields = self.text(column)
        for k, f in enumerate(fields):
            if not _NUMERAL.fullmatch(f):
                if _NOT_FINITE.fullmatch(f):
                    raise error(f"{self.where(k, column)} is {f!r}; expected finite numbers")
                raise error(f"{self.where(k, column)}: {brief(f)} is not a number")
        values = np.array(fields, dtype=float) if fields else np.empty(0)
        check_values(values, Quantity("number", "", math.inf), lambda k: self.where(k, column), error=error)
        return values

    def values(self, column: str, quantity: "Quantity", *, error: type[TwinError] | None = None) -> np.ndarray:
        """A column as finite numbers of ``quantity``'s magnitude (:func:`check_values`), refused by line and column."""
        error = error or self.error
        values = self.numbers(column, error=error)
        check_values(values, quantity, lambda k: self.where(k, column), error=error)
        return values

    def sample_period(self, t_s: np.ndarray, *, error: type[TwinError], column: str = "time_s",
                      rows: np.ndarray | None = None, uniform: bool = True) -> float:
        """The period of a time column, s (:func:`check_sample_period`); ``rows`` its rows of the table (default all)."""
        k_of = np.arange(len(t_s)) if rows is None else np.asarray(rows)
        return check_sample_period(t_s, lambda k: self.where(int(k_of[k])), self.name, error=error, column=column,
                                   uniform=uniform)


# ------------------------------------------------------------------ what a table's numbers may be


@dataclass(frozen=True)
class Quantity:
    """What a column of a table holds: its unit and the largest magnitude a table of that kind can have.

    Attributes
    ----------
    what : str
        The quantity, for messages ("position").
    unit : str
        The column's unit as the file holds it ("mm").
    bound : float
        The largest magnitude accepted, in ``unit``.
    why : str
        Why that bound, for messages ("10 m, beyond any machine's travel").
    """

    what: str
    unit: str
    bound: float
    why: str = ""


TIME_S = Quantity("time stamp", "s", 1e10, "about 300 years of a clock in seconds")
POSITION_MM = Quantity("position", "mm", 1e4, "10 m, beyond the travel of any machine the twin models")
COMMAND_V = Quantity("command", "V", 1e3, "a drive's command; analogue commands are within +-10 V")
MOTOR_ANGLE_RAD = Quantity("motor angle", "rad", 1e6, "10 m of travel on the finest lead (0.1 mm)")
ANGLE_DEG = Quantity("angle", "deg", 1e5, "about 280 turns of a ballbar test")
"""The quantities of the tables the product reads (closed-loop logs, identification data, ballbar traces):
one bound each, so that a typo (``1e300``, a column in another unit) is refused by its line, not computed with."""


def check_values(values: np.ndarray, quantity: Quantity, where, *, error: type[TwinError] = TwinError) -> None:
    """Refuse the first value that is not finite or beyond ``quantity.bound``, naming it by ``where(k)`` (its line).

    check_values(x_mm, POSITION_MM, lambda k: f"line {lines[k]} of log 'a.csv', column 'x_mm'", error=DataError)
    """
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):  # NaN compares False; it is named below
        bad = np.flatnonzero(~np.isfinite(values) | (np.abs(values) > quantity.bound))
    if not bad.size:
        return
    k = int(bad[0])
    v = float(values[k])
    unit = f" {quantity.unit}" if quantity.unit else ""
    if not math.isfinite(v):
        raise error(f"{where(k)} is {v!r}; expected finite numbers")
    why = f" ({quantity.why})" if quantity.why else ""
    raise error(f"{where(k)} is {v:g}{unit}; expected a {quantity.what} of magnitude at most {quantity.bound:g}{unit}"
                f"{why}")


def check_sample_period(t_s: np.ndarray, where, name: str, *, error: type[TwinError] = TwinError,
                        column: str = "time_s", uniform: bool = True) -> float:
    """The period of a time column, s: strictly increasing, steps within 1 % of the median (``uniform``), the median
    within the documented range (:data:`MIN_SAMPLE_PERIOD_S` to :data:`MAX_SAMPLE_PERIOD_S`).

    ``where(k)`` names row ``k`` (``line N of log 'a.csv'``); ``name`` the table. Returns the median step.
    """
    t_s = np.asarray(t_s, dtype=float)
    check_values(t_s, TIME_S, lambda k: f"{where(k)}, column {column!r}", error=error)
    dt = np.diff(t_s)
    if dt.size and np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise error(f"time must increase: {where(k + 1)} has {column} = {float(t_s[k + 1])!r} after "
                    f"{float(t_s[k])!r}")
    T = float(np.median(dt)) if dt.size else math.nan
    if uniform and dt.size and np.max(np.abs(dt - T)) > 0.01 * T:
        k = int(np.argmax(np.abs(dt - T) > 0.01 * T))
        raise error(f"time steps must be constant (within 1 %): {where(k + 1)} follows a step of "
                    f"{float(dt[k])!r} s against the median {T!r} s")
    if not MIN_SAMPLE_PERIOD_S <= T <= MAX_SAMPLE_PERIOD_S:
        raise error(f"{name} has a sample period of {T!r} s; expected one from {MIN_SAMPLE_PERIOD_S:g} s to "
                    f"{MAX_SAMPLE_PERIOD_S:g} s (a servo or logging rate; {column} is in seconds)")
    return T


def read_csv(path: str | Path, *, what: str, expected: str, error: type[TwinError] = TwinError) -> CsvTable:
    """A CSV table: ``#`` comment lines and blank lines skipped, a header naming the columns, rows of fields.

    table = read_csv("log.csv", what="log", expected="a CSV file", error=DataError)

    Refused in one ``error`` sentence naming the file (and the line): what
    :func:`read_input_text` refuses, no header, a column twice, a field the CSV
    reader cannot read (longer than its limit). Parsing is the standard library's ``csv``; the
    columns' values are read by :meth:`CsvTable.numbers` (a row with more or
    fewer fields than the header is refused when the first column is read, so
    that a missing column is named first).
    """
    text = read_input_text(path, what=what, expected=expected, error=error).removeprefix("\ufeff")
    kept = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    name = f"{what} {shown(path)}"
    if not kept:
        raise error(f"{name} is empty; expected a header line and rows of numbers")
    reader = csv.reader(ln for _, ln in kept)
    try:
        parsed = list(reader)
    except csv.Error as exc:  # e.g. a field longer than the csv module's limit (131072 characters)
        raise error(f"line {kept[min(reader.line_num, len(kept)) - 1][0]} of {name} cannot be read as CSV ({exc}); "
                    f"expected {expected}") from None
    header = tuple(c.strip().lower() for c in parsed[0])
    seen: set[str] = set()
    for c in header:
        if c in seen:
            raise error(f"{name} has the column {c!r} twice; expected each column once")
        seen.add(c)
    return CsvTable(source=str(path), what=what, header=header, rows=parsed[1:],
                    lines=np.array([ln for ln, _ in kept[1:]], dtype=int), error=error)

