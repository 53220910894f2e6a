"""Files one at a time: paths checked before any work, written atomically, read with one sentence per refusal.

Outputs are checked before any work (:func:`check_output_path`, :func:`check_output_dir`: a missing or
unwritable folder, a name longer than the file system allows, an existing file without ``--force``) and
written atomically (:func:`atomic_path`): content goes to a temporary file in the destination folder,
renamed over the destination only when complete, so a run never leaves a partial file behind.

Inputs are checked before they are read (:func:`check_input_file`: missing, a folder, not a regular file
— a FIFO would block the reader forever — or a name too long) and read through :func:`read_input_text`,
:func:`read_toml` and :func:`read_json`, which turn undecodable bytes and nesting deep enough to exhaust
Python's recursion into one sentence naming the file. Messages quote values with :func:`brief`, which
bounds their length and depth.
"""

from __future__ import annotations

import errno
import json
import os
import re
import reprlib
import stat
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from twin.errors import TwinError, arg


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
