"""The sweep store: the finished rows in an SQLite database, one writer at a time; the table is its export.

store = SweepStore("logs/sweep.parquet", sweep_id, spec)   # takes the writer lock, resumes or refuses
store.append(row)                                         # one transaction: durable when it returns
store.write_table()                                       # logs/sweep.parquet, atomically

Files, for ``--out logs/sweep.parquet``:

- ``logs/sweep.parquet.sqlite`` — the database (SQLite through the standard
  library's ``sqlite3``, WAL mode, ``synchronous=FULL``): the truth. Every
  finished row is one transaction, so a kill (SIGKILL, power cut) loses no
  finished row and never leaves half of one. Its schema (``docs/friction.md``):
  ``meta(key, value)`` — ``format``, ``version``, ``sweep_id``, ``spec``
  (JSON), ``columns`` (JSON ``[[name, type], ...]``), ``created_utc``;
  ``rows`` — one column per table column, ``point_id`` the primary key;
  ``outputs(path, sha256)`` — the files this sweep wrote (plots, recording,
  table), so that a resume rewrites its own files and no one else's.
- ``logs/sweep.parquet`` — the table, rewritten from the database as points
  finish (at most once a second) and at the end: always a complete file.
- ``logs/sweep.parquet.sqlite.lock`` — while a sweep writes: the writer lock
  (:mod:`twin.engine.lock`), naming the writer. A second writer is refused in
  one line that names the first; ``force`` does not get past it.

Opening a store (under the lock) resumes the same sweep, refuses another
sweep's file unless ``force``, and with ``force`` starts over after moving
the finished rows it found (of any sweep) into
``<out>.kept-<sweep id>-<time>.sqlite``, a store database of their own, said
in :attr:`SweepStore.notes`. A database that is not a twin store, or that
SQLite finds corrupt, is refused in one line (with ``force``: renamed aside,
never deleted). What an earlier version left — the JSONL journal
``<out>.journal.jsonl``, or a table without its database — is migrated
when it holds this sweep (:mod:`twin.engine.legacy`).
"""

from __future__ import annotations

import fcntl
import os
import socket
import sqlite3
import stat
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from twin.engine.checks import (  # noqa: F401 (check_files re-exported: twin.sweep.run calls store.check_files)
    _owned,
    check_files,
    check_paths,
    refuse_database,
    refuse_journal,
    refuse_output,
    refuse_table,
)
from twin.engine.db import (
    SUFFIX_BYTES,
    Unusable,
    create_db,
    db_path,
    describe_write_error,
    insert_rows,
    lstat_or_none,
    open_db,
    remove_db_files,
    select_rows,
    sha256_of,
    utc_now,
)
from twin.engine.legacy import journal_path, read_journal
from twin.engine.lock import StoreBusy, WriterLock, describe_owner
from twin.engine.table import (
    check_columns,
    check_rows,
    coerce_value,
    read_table,
    spec_json,
    table_format,
    table_metadata,
    write_table,
)
from twin.errors import DataError, TwinError, arg
from twin.io import OutputError, check_output_path, shown


class SweepStore:
    """The sweep's finished rows: an SQLite database, its writer lock and its table export.

    store = SweepStore("logs/sweep.parquet", sweep_id, spec, force=False)

    Parameters
    ----------
    out : path-like
        The table (``.parquet`` or ``.csv``); the database is ``<out>.sqlite``.
    sweep_id : str
        Identity of the study (its grid, machine, design model, columns).
    spec : mapping
        The study's description, JSON-ready (kept in the database and the table's metadata).
    columns : sequence of (name, type)
        The rows' columns;
        ``point_id``, ``index`` and ``error`` are required.
    force : bool
        Start over: the finished rows found (of this sweep or another) are moved
        to a kept database first, and said so in :attr:`notes`.
    min_interval_s : float
        Least time between two exports of the table while rows arrive, s.

    Attributes
    ----------
    rows : dict
        Finished rows by point id.
    notes : list of str
        What opening the store did that the user should know (rows kept aside,
        files set aside, migrated or rebuilt), one sentence each.

    Raises
    ------
    TwinError
        Another writer holds the store (naming it); ``out`` or the database
        holds another sweep (unless ``force``); a database, journal or table
        that is not a twin sweep's (unless ``force``), naming the file and
        what is wrong.
    """

    def __init__(self, out: str | Path, sweep_id: str, spec: Mapping[str, Any], *,
                 columns: Sequence[tuple[str, str]], force: bool = False, min_interval_s: float = 1.0):
        self.columns = check_columns(columns)
        self.out = Path(out)
        self.format = table_format(self.out)
        check_output_path(self.out, force=True, what="sweep table", extra=SUFFIX_BYTES)
        self.db = db_path(self.out)
        self.lock_path = self.db.with_name(self.db.name + ".lock")
        self.journal = journal_path(self.out)
        self.sweep_id = sweep_id
        self.spec = dict(spec)
        self.min_interval_s = float(min_interval_s)
        self.notes: list[str] = []
        self.rows: dict[str, dict[str, Any]] = {}
        self.created = False
        self.adopt_outputs = False
        self._conn: sqlite3.Connection | None = None
        self._lock: WriterLock | None = None
        self._last_write = -float("inf")
        self._write_cost_s = 0.0
        self._out_existed = lstat_or_none(self.out) is not None
        for p in (self.db, self.lock_path):
            st = lstat_or_none(p)
            if st is not None and stat.S_ISDIR(st.st_mode):
                raise TwinError(f"{shown(p)} is a folder; expected the sweep's database and lock beside "
                                f"{shown(self.out)}: move it away or choose another {arg('out=PATH', '--out')}")
        owner = {"sweep_id": sweep_id, "pid": os.getpid(), "host": socket.gethostname(), "started_utc": utc_now()}
        try:
            self._lock = WriterLock.acquire(self.lock_path, owner)
        except StoreBusy as busy:
            who = describe_owner(busy.owner)
            raise TwinError(f"another twin sweep is writing {shown(self.out)}" + (f" ({who})" if who else "")
                            + f"; wait for it to finish or choose another {arg('out=PATH', '--out')} ({arg('force=True', '--force')} does not stop it)") from None
        except OSError as exc:
            raise OutputError(f"cannot lock the sweep database {shown(self.db)}: {exc.strerror or exc}") from None
        try:
            self._open(force)
        except BaseException:  # e.g. Ctrl-C while opening: a database made now and still empty is not left behind
            self.discard()
            raise

    # ------------------------------------------------------------ opening

    def _open(self, force: bool) -> None:
        if lstat_or_none(self.db) is not None and os.lstat(self.db).st_size > 0:
            self._open_existing(force)
        elif lstat_or_none(self.journal) is not None:
            self._migrate_journal(force)
        elif lstat_or_none(self.out) is not None:
            self._adopt_table(force)
        else:
            self._start([])

    def _start(self, rows: Sequence[Mapping[str, Any]]) -> None:
        remove_db_files(self.db)  # an empty file, or leftovers of a database set aside
        self.created = not rows
        create_db(self.db, self.sweep_id, self.spec, self.columns, rows)
        self._attach()

    def _attach(self) -> None:
        conn, _ = open_db(self.db)
        mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if mode.lower() != "wal":  # pragma: no cover - file systems without shared memory
            conn.execute("PRAGMA journal_mode = DELETE")
        conn.execute("PRAGMA synchronous = FULL")
        self._conn = conn
        self.rows = {r["point_id"]: r for r in select_rows(conn, self.columns)}

    def _refuse_other(self, where: Path, other_id: str | None, n_rows: int) -> TwinError:
        which = f"sweep {other_id}" if other_id else "another sweep"
        return TwinError(f"{shown(self.out)} holds a different sweep ({which}, {n_rows} finished row"
                         f"{'s' if n_rows != 1 else ''} in {shown(where)}; another grid, machine, design model, input file or twin version); "
                         f"choose another {arg('out=PATH', '--out')} or pass {arg('force=True', '--force')} to replace it (its rows are then kept aside)")

    def _keep_aside(self, sweep_id: str, spec: Mapping[str, Any], columns, rows: Sequence[Mapping[str, Any]],
                    source: Path) -> None:
        if not rows:
            return
        kept = self.out.with_name(f"{self.out.name}.kept-{str(sweep_id)[:8]}-{utc_now('%Y%m%dT%H%M%SZ')}.sqlite")
        n = 2
        while lstat_or_none(kept) is not None:
            kept = kept.with_name(kept.name.removesuffix(".sqlite").rsplit("~", 1)[0] + f"~{n}.sqlite")
            n += 1
        create_db(kept, sweep_id, spec, columns, rows)
        self.notes.append(f"--force started {shown(self.out)} over; the {len(rows)} finished row"
                          f"{'s' if len(rows) != 1 else ''} of sweep {sweep_id} found in {shown(source)} "
                          f"{'are' if len(rows) != 1 else 'is'} kept in {shown(kept)}")

    def _set_aside(self, path: Path, reason: str) -> None:
        aside = path.with_name(f"{path.name}.corrupt-{utc_now('%Y%m%dT%H%M%SZ')}")
        for suffix in ("", "-wal", "-shm"):
            p = path.with_name(path.name + suffix)
            if lstat_or_none(p) is not None:
                os.replace(p, aside.with_name(aside.name + suffix))
        self.notes.append(f"{shown(path)} {reason}; --force set it aside as {shown(aside)} and started over")

    def _open_existing(self, force: bool) -> None:
        try:
            conn, meta = open_db(self.db)
        except Unusable as exc:
            if not force:
                raise refuse_database(self.db, exc.reason) from None
            self._set_aside(self.db, exc.reason)
            self._start([])
            return
        try:
            rows = select_rows(conn, meta["columns"])
        finally:
            conn.close()
        same = meta["sweep_id"] == self.sweep_id and meta["columns"] == self.columns
        if same and not force:
            self._attach()
            if lstat_or_none(self.out) is not None and not self._owns(self.out):
                self.notes.append(f"the table {shown(self.out)} had changed since this sweep wrote it (cut short, "
                                  f"edited or replaced); it is rewritten from the database {shown(self.db)}")
            return
        if not force:
            raise self._refuse_other(self.db, meta["sweep_id"], len(rows))
        self._keep_aside(meta["sweep_id"], meta["spec"], meta["columns"], rows, self.db)
        self._start([])

    def _migrate_journal(self, force: bool) -> None:
        try:
            header, rows, torn = read_journal(self.journal, self.columns)
        except DataError as exc:
            if not force:
                raise refuse_journal(exc) from None
            self._set_aside(self.journal, "is not a readable twin sweep journal")
            self._keep_table_rows()
            self._start([])
            return
        with open(self.journal, "rb") as fh:  # a twin 0.1 process may still be writing it
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise TwinError(f"another twin sweep (an earlier version) is writing {shown(self.journal)}; "
                                f"wait for it to finish or choose another {arg('out=PATH', '--out')}") from None
        other = header["sweep_id"]
        if other == self.sweep_id and not force:
            self._start(rows)
            self.adopt_outputs = True
            self.journal.unlink()
            self.notes.append(f"moved the {len(rows)} finished rows of the journal {shown(self.journal)} (an earlier "
                              f"version's) into the database {shown(self.db)}"
                              + ("; its last line, cut short by a kill, was dropped and that point runs again"
                                 if torn else ""))
            return
        if not force:
            raise self._refuse_other(self.journal, other, len(rows))
        spec = header.get("spec") if isinstance(header.get("spec"), dict) else {}
        self._keep_aside(other, spec, self.columns, rows, self.journal)
        self.journal.unlink()
        self._start([])

    def _table_rows(self) -> tuple[str | None, list[dict[str, Any]]]:
        rows = check_rows(read_table(self.out, self.columns), self.columns, f"sweep table {shown(self.out)}")
        ids = {r.get("sweep_id") for r in rows} - {None}
        meta_id = table_metadata(self.out).get("twin_sweep_id")
        if len(ids) > 1:
            raise DataError(f"sweep table {shown(self.out)} holds the rows of {len(ids)} sweeps; expected one")
        return (ids.pop() if ids else meta_id), rows

    def _keep_table_rows(self) -> None:
        try:
            other, rows = self._table_rows()
        except DataError:
            return
        self._keep_aside(other or "unknown", {}, self.columns, rows, self.out)

    def _adopt_table(self, force: bool) -> None:
        try:
            other, rows = self._table_rows()
        except DataError as exc:
            if not force:
                raise refuse_table(self.out, exc) from None
            self._start([])
            return
        if other == self.sweep_id and not force:
            self._start(rows)
            self.adopt_outputs = True
            if rows:
                self.notes.append(f"the database {shown(self.db)} was missing; rebuilt from the table's {len(rows)} "
                                  f"finished rows")
            return
        if not rows:
            self._start([])
            return
        if not force:
            raise self._refuse_other(self.out, other, len(rows))
        self._keep_aside(other or "unknown", {}, self.columns, rows, self.out)
        self._start([])

    # ------------------------------------------------------------ writing

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (BEGIN IMMEDIATE ... COMMIT; rolled back on any exception)."""
        conn = self._conn
        if conn is None:
            raise TwinError(f"the sweep store {shown(self.db)} is closed")
        try:
            conn.execute("BEGIN IMMEDIATE")
            try:
                yield conn
            except BaseException:
                if conn.in_transaction:  # a failed write may have rolled it back already
                    conn.execute("ROLLBACK")
                raise
            conn.execute("COMMIT")
        except (sqlite3.OperationalError, sqlite3.DatabaseError, OSError) as exc:
            raise self.write_failure(exc) from None

    def write_failure(self, exc: BaseException) -> OutputError:
        """The one sentence for a write the database (or the disk under it) refused: a full disk says so.

        The rows committed before it stay in the database (each row is its own transaction).
        """
        n = len(self.rows)
        kept = (f"; the {n} finished row{'s' if n != 1 else ''} {'are' if n != 1 else 'is'} kept there: free some "
                f"space and run the same command again to finish" if n else "")
        return OutputError(f"cannot write the sweep database {shown(self.db)}: {describe_write_error(exc, self.db)}{kept}")

    def clean_row(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """The row with every column in its type; a value that does not fit makes it a failed row."""
        try:
            return {c: coerce_value(row.get(c), k) for c, k in self.columns}
        except (TypeError, ValueError, OverflowError) as exc:
            bad = {c: None for c, _ in self.columns}
            for c in ("sweep_id", "point_id", "index"):
                if c in bad:
                    bad[c] = row.get(c)
            bad["error"] = f"the row could not be stored: {type(exc).__name__}: {exc}"
            return bad

    def append(self, row: Mapping[str, Any], *, write_table: bool = True) -> None:
        """Record one finished row (durable when this returns); export the table if it is due."""
        clean = self.clean_row(row)
        if clean["point_id"] in self.rows:
            return
        with self._tx() as conn:
            insert_rows(conn, self.columns, [clean])
        self.rows[clean["point_id"]] = clean
        # Exports cost more as the table grows: spend at most about a tenth of the time on them.
        due = max(self.min_interval_s, 10.0 * self._write_cost_s)
        if write_table and time.monotonic() - self._last_write >= due:
            self.write_table()

    def sorted_rows(self) -> list[dict[str, Any]]:
        """Every finished row, in the study's order (``index``)."""
        return sorted(self.rows.values(), key=lambda r: r["index"])

    def write_table(self) -> Path:
        """Export every finished row to the table file, atomically, from the database."""
        t0 = time.monotonic()
        with self._tx() as conn:
            rows = select_rows(conn, self.columns)
        meta = {"twin_sweep_id": self.sweep_id, "twin_sweep_spec": spec_json(self.spec)}
        self.write_output(self.out, lambda p: write_table(p, rows, self.columns, metadata=meta))
        self._last_write = time.monotonic()
        self._write_cost_s = self._last_write - t0
        return self.out

    # ------------------------------------------------------------ the sweep's other files

    def _owns(self, path: Path) -> bool:
        return _owned(self._conn, path)

    def check_outputs(self, outputs, *, force: bool) -> None:
        """Refuse, before any work, output files the sweep may not write: another's existing file
        without ``force``, or a path that is the sweep's table, one of its store's files or another output
        (``outputs``: :class:`twin.engine.run.Output` or ``{path: what}``)."""
        outputs = check_paths(self.out, outputs)
        for o in outputs:
            if lstat_or_none(o.path) is None or force or self._owns(o.path):
                continue
            if self.adopt_outputs:  # written by an earlier version of this same sweep, which kept no record
                self._record(o.path, sha256_of(o.path))
                continue
            raise refuse_output(o.path, o.what)

    def _record(self, path: Path, sha: str | None) -> None:
        with self._tx() as conn:
            conn.execute("INSERT OR REPLACE INTO outputs VALUES (?, ?)", (str(path.absolute()), sha))

    def write_output(self, path: str | Path, write) -> bool:
        """Write one of the sweep's files with ``write(path)`` and record it as the sweep's own.

        ``write`` returns False when it has nothing to write (then nothing is
        recorded); the record is made before the write, so a kill during it
        leaves a file the sweep may still rewrite.
        """
        path = Path(path)
        key = str(path.absolute())
        before = self._conn.execute("SELECT sha256 FROM outputs WHERE path = ?", (key,)).fetchone()
        self._record(path, None)
        try:
            wrote = write(path) is not False
        except BaseException:
            if lstat_or_none(path) is None or (before is not None and before[0] == sha256_of(path)):
                self._forget(path, before)
            raise
        if wrote:
            self._record(path, sha256_of(path))
        else:
            self._forget(path, before)
        return wrote

    def _forget(self, path: Path, before) -> None:
        with self._tx() as conn:
            if before is None:
                conn.execute("DELETE FROM outputs WHERE path = ?", (str(path.absolute()),))
            else:
                conn.execute("UPDATE outputs SET sha256 = ? WHERE path = ?", (before[0], str(path.absolute())))

    # ------------------------------------------------------------ closing

    def close(self) -> None:
        """Close the database (checkpointing its WAL) and release the writer lock."""
        if self._conn is not None:
            try:
                self._conn.close()
            finally:
                self._conn = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def discard(self) -> None:
        """Close and delete what this store created, when it holds nothing finished (a sweep refused before
        any point ran leaves no files)."""
        made = self.created and not self.rows
        conn, self._conn = self._conn, None
        if conn is not None:
            conn.close()
        if made:
            remove_db_files(self.db)
            if not self._out_existed:
                self.out.unlink(missing_ok=True)
        self.close()

    def __enter__(self) -> "SweepStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def iter_kept(out: str | Path) -> Iterator[Path]:
    """The kept databases beside a table (``<out>.kept-*.sqlite``), oldest first."""
    out = Path(out)
    folder = out.parent if str(out.parent) else Path(".")
    yield from sorted(folder.glob(f"{out.name}.kept-*.sqlite"), key=lambda p: p.stat().st_mtime)
