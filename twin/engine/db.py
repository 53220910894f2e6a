"""The store's database, low level: its schema, opening and checking one, reading and writing rows.

meta, rows = read_store("logs/sweep.parquet.sqlite")

SQLite through the standard library's ``sqlite3``. A twin store carries the
``application_id`` :data:`APPLICATION_ID` and a ``meta`` table naming its
format and version, so any other database (or a damaged one: SQLite's
``quick_check``) is told apart in one sentence. Schema:

- ``meta(key TEXT PRIMARY KEY, value TEXT)`` — ``format`` (``twin-sweep-store``),
  ``version`` (2), ``sweep_id``, ``spec`` (JSON), ``columns`` (JSON
  ``[[name, type], ...]``), ``created_utc``;
- ``rows`` — one column per table column (REAL, INTEGER, TEXT; booleans as
  0/1), ``point_id`` the primary key, an index on ``index``;
- ``outputs(path TEXT PRIMARY KEY, sha256 TEXT)`` — the files the sweep wrote
  (absolute paths; ``sha256`` empty while a write is under way).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import resource
import shutil
import sqlite3
import stat
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from twin.engine.table import BOOL as _B
from twin.engine.table import FLOAT as _F
from twin.engine.table import INT as _I
from twin.engine.table import STRING as _S
from twin.engine.table import check_columns, spec_json
from twin.errors import DataError
from twin.io import atomic_path, check_input_file, shown

APPLICATION_ID = 0x54574E53
"""SQLite ``application_id`` of a twin sweep store ('TWNS'): tells a store from any other database."""
SCHEMA_VERSION = 2
"""Version of the store's schema (1 was the JSONL journal)."""
FORMAT = "twin-sweep-store"
SUFFIX_BYTES = 40
"""Bytes the longest file written beside the table adds to its name (``.kept-<id>-<time>.sqlite``)."""
_SQL_TYPES = {_F: "REAL", _I: "INTEGER", _S: "TEXT", _B: "INTEGER"}


def db_path(out: str | Path) -> Path:
    """The database of a table: ``<out>.sqlite``."""
    out = Path(out)
    return out.with_name(out.name + ".sqlite")


def q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def utc_now(fmt: str = "%Y-%m-%d %H:%M:%S UTC") -> str:
    return time.strftime(fmt, time.gmtime())


def lstat_or_none(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None


def sha256_of(path: Path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def uri(path: Path, mode: str) -> str:
    return path.absolute().as_uri() + f"?mode={mode}"


class Unusable(Exception):
    """A database file that is not a usable twin store; ``reason`` completes "the database ..."."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def connect(path: Path, mode: str = "rw") -> sqlite3.Connection:
    """A connection to an existing database; ``mode`` ``rw``, or ``read`` for reading only.

    Reading opens read-write where the file and its folder allow it: a
    read-only connection that is the last to close leaves the WAL's ``-wal``
    and ``-shm`` files behind, a read-write one removes them.
    """
    if mode == "read":
        folder = path.parent if str(path.parent) else Path(".")
        mode = "rw" if os.access(path, os.W_OK) and os.access(folder, os.W_OK) else "ro"
    conn = sqlite3.connect(uri(path, mode), uri=True, isolation_level=None, timeout=10.0,
                           check_same_thread=False)
    conn.execute("PRAGMA busy_timeout = 10000")
    return conn


def open_db(path: Path, mode: str = "rw") -> tuple[sqlite3.Connection, dict[str, Any]]:
    """Connect to an existing store and read its meta; :class:`Unusable` if it is not one."""
    st = lstat_or_none(path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise Unusable("is a folder or not a regular file")
    try:
        conn = connect(path, mode)
    except sqlite3.Error as exc:
        raise Unusable(f"cannot be opened ({exc})") from None
    try:
        app = conn.execute("PRAGMA application_id").fetchone()[0]
        if app != APPLICATION_ID:
            tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
            raise Unusable("is an SQLite database of something else, not a twin sweep store"
                            + (f" (tables {', '.join(tables[:5])})" if tables else " (it is empty)"))
        check = conn.execute("PRAGMA quick_check").fetchone()[0]
        if check != "ok":
            raise Unusable(f"is corrupt (SQLite's check: {check})")
        meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
        if meta.get("format") != FORMAT or meta.get("version") != str(SCHEMA_VERSION):
            raise Unusable(f"has the format {meta.get('format')!r} version {meta.get('version')!r}; expected "
                            f"{FORMAT!r} version {SCHEMA_VERSION}")
        out = {"sweep_id": meta["sweep_id"], "spec": json.loads(meta["spec"]),
               "columns": tuple(tuple(c) for c in json.loads(meta["columns"]))}
        check_columns(out["columns"])
        have = [r[1] for r in conn.execute("PRAGMA table_info(rows)")]
        if have != [n for n, _ in out["columns"]]:
            raise Unusable("has a rows table whose columns differ from its own meta")
    except sqlite3.DatabaseError as exc:  # "file is not a database", "database disk image is malformed", ...
        conn.close()
        raise Unusable(f"is not a readable SQLite database ({exc})") from None
    except (Unusable, KeyError, ValueError, TypeError, RecursionError) as exc:
        conn.close()
        if isinstance(exc, Unusable):
            raise
        raise Unusable(f"has an unreadable meta table ({type(exc).__name__}: {exc})") from None
    return conn, out


def select_rows(conn: sqlite3.Connection, columns: Sequence[tuple[str, str]]) -> list[dict[str, Any]]:
    names = [n for n, _ in columns]
    bools = [k == _B for _, k in columns]
    cur = conn.execute(f"SELECT {', '.join(map(q, names))} FROM rows ORDER BY {q('index')}, rowid")
    return [{n: (None if v is None else bool(v)) if b else v for n, v, b in zip(names, rec, bools)} for rec in cur]


def create_db(path: Path, sweep_id: str, spec: Mapping[str, Any], columns: Sequence[tuple[str, str]],
               rows: Sequence[Mapping[str, Any]] = ()) -> None:
    """A new store database at ``path`` (written beside it and renamed: never half made)."""
    with atomic_path(path, durable=True) as tmp:
        conn = sqlite3.connect(str(tmp), isolation_level=None)
        try:
            conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            conn.execute("BEGIN")
            conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY NOT NULL, value TEXT NOT NULL)")
            cols = ", ".join(f"{q(n)} {_SQL_TYPES[k]}" + (" PRIMARY KEY NOT NULL" if n == "point_id" else "")
                             for n, k in columns)
            conn.execute(f"CREATE TABLE rows ({cols})")
            conn.execute(f"CREATE INDEX rows_by_index ON rows ({q('index')})")
            conn.execute("CREATE TABLE outputs (path TEXT PRIMARY KEY NOT NULL, sha256 TEXT)")
            meta = {"format": FORMAT, "version": str(SCHEMA_VERSION), "sweep_id": sweep_id,
                    "spec": spec_json(spec), "columns": json.dumps([list(c) for c in columns]),
                    "created_utc": utc_now()}
            conn.executemany("INSERT INTO meta VALUES (?, ?)", meta.items())
            insert_rows(conn, columns, rows)
            conn.execute("COMMIT")
        finally:
            conn.close()


def insert_rows(conn: sqlite3.Connection, columns: Sequence[tuple[str, str]], rows: Sequence[Mapping[str, Any]]) -> None:
    names = [n for n, _ in columns]
    sql = f"INSERT OR IGNORE INTO rows ({', '.join(map(q, names))}) VALUES ({', '.join('?' * len(names))})"
    conn.executemany(sql, ([None if r.get(n) is None else int(r[n]) if k == _B else r[n] for n, k in columns]
                           for r in rows))


def remove_db_files(path: Path) -> None:
    for p in (path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm"), path):
        p.unlink(missing_ok=True)


def read_store(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """A store database's meta (``sweep_id``, ``spec``, ``columns``) and its rows in order, read-only.

    meta, rows = read_store("logs/sweep.parquet.sqlite")

    Safe while a sweep writes it (WAL readers see the last committed row).
    """
    path = Path(path)

    check_input_file(path, what="sweep database", expected="a twin sweep store (<out>.sqlite)", error=DataError)
    try:
        conn, meta = open_db(path, "read")
    except Unusable as exc:
        raise DataError(f"the sweep database {shown(path)} {exc.reason}") from None
    try:
        return meta, select_rows(conn, meta["columns"])
    finally:
        conn.close()


def describe_write_error(exc: BaseException, path: Path) -> str:
    """What a failed write of ``path`` says, in the user's words: "no space" for a full disk or file-size limit.

    SQLite reports a full disk as "database or disk is full", but a write
    refused for the process's file-size limit (``ulimit -f``) as a plain
    "disk I/O error": both are told apart here by what the system says now.
    """
    text = str(getattr(exc, "strerror", None) or exc)
    code = getattr(exc, "errno", None)
    if code in (errno.ENOSPC, errno.EDQUOT) or "full" in text.lower():
        return f"no space left on device ({text})"
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if code == errno.EFBIG or (isinstance(exc, sqlite3.Error) and limit != resource.RLIM_INFINITY
                               and _largest_db_file(path) + 65536 >= limit):
        return f"no space: the file-size limit of this process (ulimit -f, {limit} bytes) is reached ({text})"
    folder = path.parent if str(path.parent) else Path(".")
    with contextlib.suppress(OSError):
        if isinstance(exc, sqlite3.Error) and shutil.disk_usage(folder).free < 1 << 20:
            return f"no space left on device ({text})"
    return text


def _largest_db_file(db: Path) -> int:
    sizes = [st.st_size for st in (lstat_or_none(db.with_name(db.name + s)) for s in ("", "-wal", "-journal")) if st]
    return max(sizes, default=0)
