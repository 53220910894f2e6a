"""The sweep's files checked before any work, and the sentences that refuse them.

check_files("logs/sweep.parquet", [Planned("logs/sweep.rrd", "recording")], columns=COLUMNS)

:func:`check_files` refuses what can be refused without the sweep id or the
writer lock (the paths, a database, journal or table no sweep could resume,
an output file the sweep did not write); :class:`twin.engine.store.SweepStore`
makes the same checks again under its lock, with the same sentences.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from twin.engine.db import (
    SUFFIX_BYTES,
    Unusable,
    db_path,
    lstat_or_none,
    open_db,
    sha256_of,
)
from twin.engine.legacy import journal_path, read_journal
from twin.engine.table import check_columns, check_rows, read_table, table_format
from twin.errors import DataError, TwinError, arg
from twin.io import OutputError, Planned, check_distinct, check_output_path, shown


def refuse_database(db: Path, reason: str) -> TwinError:
    return TwinError(f"the sweep database {shown(db)} {reason}; move it away, choose another {arg('out=PATH', '--out')}, or pass {arg('force=True', '--force')} "
                     f"to set it aside and start over")


def refuse_journal(exc: DataError) -> DataError:
    return DataError(f"{exc}; pass {arg('force=True', '--force')} to set the journal aside and start over")


def refuse_table(out: Path, exc: DataError) -> TwinError:
    return TwinError(f"{shown(out)} exists and is not a twin sweep table ({exc}); choose another {arg('out=PATH', '--out')} or pass "
                     f"{arg('force=True', '--force')} to replace it")


def refuse_output(path: Path, what: str) -> OutputError:
    return OutputError(f"{what} {shown(path)} already exists and this sweep did not write it; choose another path, "
                       f"or pass {arg('force=True', '--force')} to overwrite it ({arg('force=True', '--force')} also starts the sweep over)")


def _owned(conn, path: Path) -> bool:
    """Whether the store's ``outputs`` table says this sweep wrote the file now at ``path``."""
    rec = conn.execute("SELECT sha256 FROM outputs WHERE path = ?", (str(Path(path).absolute()),)).fetchone()
    return rec is not None and (rec[0] is None or rec[0] == sha256_of(Path(path)))  # None: a write this sweep began


def store_files(out: str | Path, by: str | None = None) -> list[Planned]:
    """Every file a store at the table ``out`` keeps or may make beside it, as :func:`twin.io.check_distinct` plans.

    The database ``<out>.sqlite`` with SQLite's write-ahead log, shared memory and journal, the writer lock
    ``<out>.sqlite.lock``, an earlier version's journal ``<out>.journal.jsonl``, and the names ``force`` makes:
    ``<out>.kept-*`` (rows kept aside) and ``<out>.sqlite.corrupt-*`` (a damaged database set aside).
    """
    out = Path(out)
    db = db_path(out)
    by = by or arg("out")
    side = lambda suffix, what, **kw: Planned(db.with_name(db.name + suffix), what, by, store=True, **kw)  # noqa: E731
    return [side("", "sweep database"), side("-wal", "sweep database's write-ahead log"),
            side("-shm", "sweep database's shared memory"), side("-journal", "sweep database's rollback journal"),
            side(".lock", "sweep's lock"),
            Planned(journal_path(out), "earlier version's journal", by, store=True),
            Planned(out.with_name(out.name + ".kept-*"), "kept databases", by, pattern=True, store=True),
            side(".corrupt-*", "set-aside databases", pattern=True),
            Planned(journal_path(out).with_name(journal_path(out).name + ".corrupt-*"), "set-aside journals", by,
                    pattern=True, store=True)]


def planned_outputs(outputs: Mapping[Path, str] | Iterable[Any]) -> list[Planned]:
    """A study's outputs (:class:`twin.engine.run.Output`, :class:`~twin.io.Planned`, or ``{path: what}``) as planned."""
    if isinstance(outputs, Mapping):
        return [Planned(p, w) for p, w in outputs.items()]
    return [o if isinstance(o, Planned) else Planned(o.path, o.what, getattr(o, "by", None), getattr(o, "given", False))
            for o in outputs]


def check_paths(out: str | Path, outputs: Mapping[Path, str] | Iterable[Any] = (), *,
                folders: bool = True) -> list[Planned]:
    """Refuse a study's paths before any work: the table's name and folder, each output's, and any two of the
    table, its store's files (:func:`store_files`) and ``outputs`` that are one file (:func:`twin.io.check_distinct`).

    With ``folders=False`` only the last (for a default folder not made yet)."""
    out = Path(out)
    outputs = planned_outputs(outputs)
    table_format(out)
    if folders:
        check_output_path(out, force=True, what="sweep table", extra=SUFFIX_BYTES)
        for o in outputs:
            check_output_path(o.path, force=True, what=o.what)
    check_distinct([Planned(out, "sweep table", arg("out"), given=True), *store_files(out), *outputs])
    return outputs


def check_files(out: str | Path, outputs: Mapping[Path, str] | Iterable[Any] | None = None, *,
                columns: Sequence[tuple[str, str]], force: bool = False) -> None:
    """Refuse, before any work, what can be refused about a sweep's files without knowing its sweep id.

    check_files("logs/sweep.parquet", [Planned("logs/sweep.rrd", "recording", arg("rrd"), given=True)])

    The same checks :class:`SweepStore` makes again under its lock: the paths
    (names, folders, collisions); unless ``force``, a database, an earlier
    version's journal or a table there that no sweep could resume, and an
    existing output file that the sweep at ``out`` did not write.
    """
    columns = check_columns(columns)
    out = Path(out)
    db = db_path(out)
    outputs = check_paths(out, outputs or ())
    if force:
        return
    journal = journal_path(out)
    conn = None
    st = lstat_or_none(db)
    if st is not None and st.st_size > 0:
        try:
            conn, _ = open_db(db, "read")
        except Unusable as exc:
            raise refuse_database(db, exc.reason) from None
    elif lstat_or_none(journal) is not None:
        try:
            read_journal(journal, columns)
        except DataError as exc:
            raise refuse_journal(exc) from None
    elif lstat_or_none(out) is not None:
        try:
            check_rows(read_table(out, columns), columns, f"sweep table {shown(out)}")
        except DataError as exc:
            raise refuse_table(out, exc) from None
    try:
        for o in outputs:
            # With no database, an earlier version's files beside its journal or table count as the sweep's own.
            if lstat_or_none(o.path) is not None and conn is not None and not _owned(conn, o.path):
                raise refuse_output(o.path, o.what)
    finally:
        if conn is not None:
            conn.close()
