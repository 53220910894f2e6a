"""Running a study: every point not yet in the store, on an executor, each row saved as it finishes.

result = run_points(points, ctx, "logs/study.parquet", spec=spec_dict, task=my_task, failed=my_failed_row,
                    columns=MY_COLUMNS)

:func:`run_points` is the engine for any list of points: it takes the point
function (``task``), the row of a point that did not run (``failed``) and
the rows' columns, and knows no feature (the friction grid is one study,
:func:`twin.sweep.run_sweep`; a sensitivity study's samples another).

Signals: inside :func:`interrupts` the first SIGINT or SIGTERM raises
:class:`SweepInterrupted` in the main thread; every later one is swallowed
while the sweep stops (so a second Ctrl-C 10 ms later cannot break the
clean-up), and for a moment after. The workers are stopped at once, never
waited for (:func:`twin.engine.executors.stop_pool`); the finished rows are in
the database already and the table is exported once more.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import itertools
import os
import signal
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from twin.engine.checks import check_files
from twin.engine.executors import InlineExecutor, executor
from twin.engine.store import SweepStore
from twin.errors import TwinError
from twin.loop.errors import USER_ERRORS
from twin.loop.results import EdgeResult

Progress = Callable[[int, int, "dict[str, Any] | None"], None]


def describe_error(exc: BaseException) -> str:
    """A failed point's ``error`` text: a twin error's own sentence, any other exception with its type."""
    text = str(exc) if isinstance(exc, USER_ERRORS) else f"{type(exc).__name__} during the run: {exc}"
    return text if len(text) <= 2000 else text[:2000] + " …"


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by SIGINT or SIGTERM; ``exit_code`` is 128 + the signal's number."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.exit_code = 128 + signum


_ACTIVE = threading.local()
_AFTERMATH_S = 2.0


class _Aftermath:
    """The handler left behind after an interrupt: swallows signals for a moment, then hands them on."""

    def __init__(self, previous, until: float):
        self.previous, self.until = previous, until

    def __call__(self, signum, frame):
        if time.monotonic() < self.until:
            return
        prev = self.previous.get(signum, signal.SIG_DFL)
        signal.signal(signum, prev)
        if callable(prev):
            prev(signum, frame)
        elif prev == signal.SIG_DFL:
            os.kill(os.getpid(), signum)


@contextlib.contextmanager
def interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`SweepInterrupted` once; later ones are swallowed (see the module notes).

    with interrupts(): ...

    Only in the main thread (elsewhere a no-op); nested uses share the outer one.
    """
    if threading.current_thread() is not threading.main_thread() or getattr(_ACTIVE, "on", False):
        yield
        return
    sigs = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.getsignal(s) for s in sigs}
    state: dict[str, Any] = {"hit": None}

    def handler(signum, frame):
        if state["hit"] is None:
            state["hit"] = signum
            raise SweepInterrupted(signum)

    _ACTIVE.on = True
    for s in sigs:
        signal.signal(s, handler)
    try:
        yield
    finally:
        _ACTIVE.on = False
        if state["hit"] is None:
            for s in sigs:
                signal.signal(s, previous[s])
        else:
            after = _Aftermath(previous, time.monotonic() + _AFTERMATH_S)
            for s in sigs:
                signal.signal(s, after)


@dataclass(frozen=True)
class Output:
    """A file a study writes from its rows after the points ran: ``write(rows, path)`` returns whether it wrote.

    ``by`` is the argument that names the file (``given``) or that it is made from (``<out stem>_fit.png``
    from ``out``), for the sentence that refuses two outputs on one file (:func:`twin.io.check_distinct`).
    """

    path: Path
    what: str
    write: Callable[[list[dict[str, Any]], Path], bool]
    by: str | None = None
    given: bool = False


@dataclass
class SweepResult(EdgeResult):
    """What :func:`run_points` did (a sweep's or a study's run).

    Attributes
    ----------
    rows : list of dict
        Every row of the study (points' order), including those from earlier runs.
    ran, skipped : int
        Points run now, and points found already done in the store.
    out, database : Path
        The table file and the database beside it (``<out>.sqlite``).
    wall_s : float
        Wall-clock time of this call, s.
    executor : str
        Where the points ran.
    sweep_id : str
    written : list of Path
        The other files written from the rows (plots, recording).
    notes : list of str
        What the store did that the user should know (rows kept aside by
        ``force``, files set aside, migrations), one sentence each.
    """

    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    out: Path
    database: Path
    wall_s: float
    executor: str
    sweep_id: str
    written: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """What the run did (its rows are :meth:`table_rows`)."""
        return {"ran": self.ran, "skipped": self.skipped, "out": str(self.out), "database": str(self.database),
                "wall_s": self.wall_s, "executor": self.executor, "sweep_id": self.sweep_id,
                "failed": sum(1 for r in self.rows if r.get("error")), "written": [str(p) for p in self.written],
                "notes": list(self.notes)}

    def text(self) -> str:
        d = self.to_dict()
        return (f"{d['ran']} points run, {d['skipped']} already done, {d['failed']} failed ({d['executor']}, "
                f"{d['wall_s']:.1f} s); table {d['out']}" + "".join(f"\n{n}" for n in self.notes))

    def table_rows(self) -> list[dict[str, Any]]:
        """Every row of the study, in the points' order (the table file's content)."""
        return [dict(r) for r in self.rows]


def run_points(points: Sequence[Any], ctx: Any, out: str | Path, *, spec: Mapping[str, Any],
               task: Callable[[Any, Any], dict[str, Any]],
               failed: Callable[[Any, Any, str], dict[str, Any]],
               columns: Sequence[tuple[str, str]], outputs: Sequence[Output] = (),
               workers: int | None = None, scheduler: str | None = None, force: bool = False,
               progress: Progress | None = None, notify: Callable[[str], None] | None = None,
               min_write_interval_s: float = 1.0, worker_setup: Callable[[], None] | None = None) -> SweepResult:
    """Run every point not yet in the store at ``out``; store each row as it finishes.

    result = run_points(points, ctx, "logs/study.parquet", spec={"study": "mine"}, task=my_task, columns=COLS)

    Parameters
    ----------
    points : sequence
        Picklable objects with ``point_id`` (str, unique: the row's key) and
        ``index`` (int: the row's place in the table).
    ctx : object
        Picklable, with ``sweep_id`` (str): the study's identity; a store
        holding another id is another study. Handed to every task.
    out : path-like
        The table file (``.parquet`` or ``.csv``); the database is ``<out>.sqlite``.
    spec : mapping
        The study's description (JSON-ready), kept in the database.
    task : callable
        ``task(ctx, point) -> row``, module-level (pickled by reference): a
        dict of ``columns``. An exception it raises makes the point a failed
        row (``failed(ctx, point, message)``); the study goes on.
    failed : callable
        ``failed(ctx, point, message) -> row`` for points that did not run.
    columns : sequence of (name, type)
        The rows' columns; types ``float64``, ``int64``, ``string``, ``bool``; ``point_id``,
        ``index`` and ``error`` required.
    outputs : sequence of Output
        Files written from all rows at the end (checked before any work).
    workers, scheduler
        Where to run (:func:`twin.engine.executors.executor`).
    force : bool
        Start over; the finished rows found are kept aside (``result.notes``).
    progress : callable, optional
        ``progress(done, total, row)`` after each finished point, and once with
        ``row=None`` when the executor is up (or at once if nothing is left).
    notify : callable, optional
        ``notify(sentence)`` for each of the store's notes, as soon as known.
    min_write_interval_s : float
        Least time between two exports of the table while the study runs, s.
    worker_setup : callable or None
        Run once in every local worker process (:func:`twin.engine.executors.executor`'s ``setup``).

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepInterrupted
        On SIGINT or SIGTERM (a :class:`KeyboardInterrupt`): the workers are
        stopped, every finished row is in the store and the table.
    TwinError
        The store refused (another writer, another study, a corrupt file), an
        output path is refused, or the executor cannot start.
    """
    t0 = time.perf_counter()
    out = Path(out)
    outputs = list(outputs)
    check_files(out, outputs, columns=columns, force=force)  # before the store is touched
    with interrupts():
        store = SweepStore(out, ctx.sweep_id, spec, columns=columns, force=force, min_interval_s=min_write_interval_s)
        try:
            _announce(store.notes, notify)
            store.check_outputs(outputs, force=force)
            todo, skipped, total = _points_left(points, store, progress)
            label = _run_all(todo, ctx, store, task, failed, workers, scheduler, progress, total, skipped,
                             worker_setup)
            store.write_table()
            rows, written = _write_outputs(store, points, outputs)
            return SweepResult(rows=rows, ran=len(todo), skipped=skipped, out=store.out, database=store.db,
                               wall_s=time.perf_counter() - t0, executor=label, sweep_id=ctx.sweep_id,
                               written=written, notes=list(store.notes))
        except BaseException:
            _save_finished(store)
            raise
        finally:
            _close(store)


def _announce(notes: Sequence[str], notify: Callable[[str], None] | None) -> None:
    """Hand each of the store's notes to ``notify`` (when given)."""
    for note in notes:
        if notify:
            notify(note)


def _points_left(points: Sequence[Any], store: SweepStore, progress: Progress | None) -> tuple[list, int, int]:
    """The points without a row in the store, how many have one, and how many there are.

    With nothing left to run, ``progress`` hears so at once.
    """
    todo = [p for p in points if p.point_id not in store.rows]
    skipped, total = len(points) - len(todo), len(points)
    if progress and not todo:
        progress(skipped, total, None)
    return todo, skipped, total


def _write_outputs(store: SweepStore, points: Sequence[Any], outputs: Sequence[Output]) -> tuple[list, list[Path]]:
    """Every point's row in the study's order, and the outputs written from them (those that had something to write)."""
    rows = [store.rows[p.point_id] for p in points]
    written = [o.path for o in outputs if store.write_output(o.path, lambda p, o=o: o.write(rows, p))]
    return rows, written


def _save_finished(store: SweepStore) -> None:
    """After a failure or an interrupt: every finished row in the table too, whatever stopped the study."""
    if store.rows:
        with contextlib.suppress(Exception):
            store.write_table()


def _close(store: SweepStore) -> None:
    """Close the store; one created by this run and stopped before any point finished leaves no files behind."""
    if store.created and not store.rows:
        store.discard()
    else:
        store.close()


def _run_all(todo, ctx, store: SweepStore, task, failed, workers, scheduler, progress, total: int,
             skipped: int, worker_setup=None) -> str:
    """Run the points on executors until each has a row; return where they ran.

    A local worker process that dies breaks the pool: the points that were in
    flight are retried once, each alone in a new pool, so that a point which
    kills its worker again is known; it becomes a failed row and the rest go on.
    """
    label = "nothing to run"
    retried: set[str] = set()
    started = False
    while True:
        left = [p for p in todo if p.point_id not in store.rows]
        if not left:
            return label
        try:
            with executor(workers, scheduler, setup=worker_setup) as (ex, slots, label):
                if progress and not started:  # once connected: a refused --scheduler stays one line
                    progress(skipped, total, None)
                    started = True
                for p in (p for p in left if p.point_id in retried):
                    _drain(ex, 1, ctx, [p], store, task, failed, total, progress, window=1)
                _drain(ex, slots, ctx, [p for p in left if p.point_id not in retried], store, task, failed, total,
                       progress)
        except _WorkerDied as died:
            for p in died.lost:
                if p.point_id in retried:
                    row = failed(ctx, p, "its worker process died twice running this point (killed, or out of "
                                         "memory); the other points went on")
                    store.append(row)
                    if progress:
                        progress(len(store.rows), total, row)
                retried.add(p.point_id)


class _WorkerDied(Exception):
    """A local worker process died (the pool is broken); ``lost`` are the points that were in flight."""

    def __init__(self, lost: list):
        super().__init__(f"a sweep worker process died with {len(lost)} points in flight")
        self.lost = lost


def _drain(ex: cf.Executor, slots: int, ctx, todo: list, store: SweepStore, task, failed, total: int, progress,
           window: int | None = None) -> None:
    # A bounded window of tasks in flight: memory stays small for big grids and an interrupt has little to cancel.
    # In the calling process a task runs inside submit(): one at a time, so each row is saved at once.
    if window is None:
        window = 1 if isinstance(ex, InlineExecutor) else max(2 * slots, slots + 2)
    queue = iter(todo)
    pending: dict[cf.Future, Any] = {}

    def order(fut: cf.Future) -> int:
        return pending[fut].index

    try:
        for p in itertools.islice(queue, window):
            pending[ex.submit(task, ctx, p)] = p
        while pending:
            finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in sorted(finished, key=order):
                point = pending[fut]
                try:
                    row = fut.result()
                except BrokenProcessPool:
                    lost = [pending[f] for f in sorted(pending, key=order)
                            if not (f.done() and not f.cancelled() and f.exception() is None)]
                    raise _WorkerDied(lost) from None
                except ImportError as exc:  # a Dask worker without the twin: every point would fail alike
                    raise TwinError(f"a sweep worker cannot import the twin ({exc}); install it on every worker "
                                    f"of the cluster") from None
                except cf.CancelledError:
                    row = failed(ctx, point, "the executor cancelled this point; the other points went on")
                except Exception as exc:  # noqa: BLE001 - one point's failure is its row, never the study's end
                    if type(exc).__name__ == "KilledWorker":  # Dask gave up: every worker that tried it died
                        row = failed(ctx, point, "every Dask worker that ran this point died (killed, or out of "
                                                 "memory); the other points went on")
                    else:
                        row = failed(ctx, point, describe_error(exc))
                store.append(row)
                del pending[fut]
                if progress:
                    progress(len(store.rows), total, row)
            for p in itertools.islice(queue, len(finished)):
                pending[ex.submit(task, ctx, p)] = p
    except BaseException:
        for fut in pending:
            fut.cancel()
        # Save what finished meanwhile (an interrupt, a dead worker): nothing computed is thrown away.
        for fut in sorted(pending, key=order):
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                with contextlib.suppress(Exception):
                    store.append(fut.result(), write_table=False)
        raise
