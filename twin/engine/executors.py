"""Where a sweep's points run: one :class:`concurrent.futures.Executor` interface.

with executor(workers=2) as (ex, slots, label): ...

A local process pool (default), the calling process (``workers=0``) or a
Dask distributed cluster (``scheduler="tcp://HOST:PORT"``). Inside a
:func:`keep_pools` block a local pool is started once and reused by every
run of points that asks for the same workers and setup (a tuning's batches).
"""

from __future__ import annotations

import atexit
import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
import urllib.parse
from typing import Callable, Iterator

from twin.errors import TwinError, arg


class InlineExecutor(cf.Executor):
    """An executor that runs each task at once in the calling process (``workers=0``)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            if isinstance(exc, KeyboardInterrupt):
                raise
            fut.set_exception(exc)
        return fut


def _exit_with_parent(parent_pid: int, period_s: float = 0.5) -> None:
    # A killed parent (SIGKILL) cannot stop its pool: the workers would wait for tasks forever.
    while True:
        time.sleep(period_s)
        if os.getppid() != parent_pid:
            os._exit(1)


def _exit_at_once() -> None:
    # The pool's worker has sent every result (its result queue is written synchronously) and is ending:
    # its output flushed, it leaves without the interpreter's teardown of numpy and MuJoCo (30-40 ms that the
    # parent's shutdown waits for at the end of every sweep).
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(0)


def _worker_init(parent_pid: int, setup: Callable[[], None] | None = None) -> None:
    # Ctrl-C goes to the whole process group: only the parent handles it (it cancels and saves).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A worker never renders: MuJoCo, imported after this, skips its GL setup (the look-up of libglfw, 30 ms).
    os.environ.setdefault("MUJOCO_GL", "disable")
    threading.Thread(target=_exit_with_parent, args=(parent_pid,), daemon=True, name="exit-with-parent").start()
    atexit.register(_exit_at_once)  # the last exit handler registered is the first run
    if setup is not None:  # the caller's own (the twin's: MuJoCo's warnings silenced, its counters read instead)
        setup()


def default_workers() -> int:
    """The number of CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def parse_scheduler(address: str) -> str:
    """The Dask scheduler address ``tcp://HOST:PORT`` of ``--scheduler`` (``HOST:PORT`` means tcp).

    Any other scheme (inproc, ucx, tls, ws, ...) and a malformed address are
    refused here, before Dask is imported or a client made: a half-made
    client hangs for 20 s at exit and prints a traceback.
    """

    text = str(address).strip()
    scheme, sep, _ = text.partition("://")
    if not sep:
        text, scheme = "tcp://" + text, "tcp"

    def bad(why: str) -> TwinError:
        return TwinError(f"{arg('scheduler')} must be a Dask scheduler address such as tcp://HOST:PORT; got {address!r} "
                         f"({why})")

    if scheme.lower() != "tcp":
        raise bad(f"the scheme {scheme!r} is not supported; expected tcp")
    try:
        parts = urllib.parse.urlsplit(text)
        port = parts.port
    except ValueError as exc:
        raise bad(str(exc)) from None
    if not parts.hostname:
        raise bad("no host")
    if port is None or not 1 <= port <= 65535:
        raise bad("no port from 1 to 65535")
    if parts.path not in ("", "/") or parts.query or parts.fragment or parts.username or parts.password:
        raise bad("expected nothing but the host and the port")
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return f"tcp://{host}:{port}"


MAX_WORKERS = 64
"""The most local worker processes a sweep or study starts."""


def check_executor(workers: int | None, scheduler: str | None, *, error: type[TwinError] = TwinError) -> None:
    """Refuse, before any work, local workers beside a Dask scheduler, a worker count outside 0..64, a bad address."""
    if scheduler is not None and workers is not None:
        raise error(f"{arg('workers')} and {arg('scheduler')} exclude each other: the Dask cluster has its own workers")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 0 <= workers <= MAX_WORKERS):
        raise error(f"{arg('workers')} must be from 0 (in this process) to {MAX_WORKERS}; got {workers!r}")
    if scheduler is not None:
        parse_scheduler(scheduler)


def stop_pool(pool: cf.ProcessPoolExecutor, grace_s: float = 0.5) -> None:
    """Stop a local pool now: cancel what waits, terminate its workers, kill any still alive after ``grace_s``.

    Never waits for a running point: an interrupted sweep ends within a
    second however long its points are.
    """
    terminate = getattr(pool, "terminate_workers", None)  # Python 3.14
    # Before 3.14 the pool offers no public way to stop its workers; its process table is the only handle.
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    if terminate is not None:
        with contextlib.suppress(Exception):
            terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    deadline = time.monotonic() + grace_s
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        with contextlib.suppress(Exception):
            if p.is_alive():
                p.kill()
                p.join(0.5)


_KEPT: dict[tuple[int, Callable[[], None] | None], cf.ProcessPoolExecutor] | None = None
"""While a :func:`keep_pools` block runs: the live local pools by (workers, setup)."""


@contextlib.contextmanager
def keep_pools() -> Iterator[None]:
    """Start each local pool once in this block and reuse it for every :func:`executor` of the same kind.

    with keep_pools():
        for batch in batches:
            run_points(batch, ...)   # the pool of the first batch serves them all

    A pool stopped by an interrupt or a dead worker is dropped (the next run
    starts a fresh one); every kept pool is shut down when the block ends.
    Nested blocks share the outermost one's pools.
    """
    global _KEPT
    if _KEPT is not None:
        yield
        return
    _KEPT = {}
    try:
        yield
    finally:
        pools, _KEPT = list(_KEPT.values()), None
        for pool in pools:
            pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def executor(workers: int | None = None, scheduler: str | None = None, *,
             connect_timeout_s: float = 10.0, setup: Callable[[], None] | None = None) -> Iterator[tuple[cf.Executor, int, str]]:
    """A :class:`concurrent.futures.Executor` for the sweep's points.

    with executor(workers=2) as (ex, slots, label): ...

    Parameters
    ----------
    workers : int or None
        Local worker processes (None: one per CPU; 0: run in the calling
        process). Ignored with ``scheduler``.
    scheduler : str or None
        Address of a Dask distributed scheduler (``tcp://HOST:PORT``,
        :func:`parse_scheduler`); needs the ``cluster`` extra (``pip install
        '.[cluster]'``), and the twin installed on every worker.
    connect_timeout_s : float
        How long to try to reach the scheduler, s.
    setup : callable or None
        Run once in every local worker process as it starts (a module-level
        function: the pool spawns its workers).

    Yields
    ------
    (executor, slots, label)
        The executor, how many tasks run at once, and a description.

    Notes
    -----
    Leaving the block normally waits for the (finished) tasks; leaving it by
    an exception (Ctrl-C, SIGTERM, a dead worker) stops the workers at once
    (:func:`stop_pool`) or cancels the cluster's tasks, and never waits for a
    running point.
    """
    if scheduler is not None:
        address = parse_scheduler(scheduler)
        try:
            from distributed import Client
        except ImportError:
            raise TwinError(f"{arg('scheduler')} needs Dask distributed; install it with pip install '.[cluster]'") from None
        try:
            client = Client(address, timeout=f"{connect_timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise TwinError(f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}") from None
        try:
            slots = max(1, sum(client.nthreads().values()))
            ex = client.get_executor(pure=False)
            try:
                yield ex, slots, f"Dask cluster {address} ({slots} threads)"
            except BaseException:
                with contextlib.suppress(Exception):
                    ex.shutdown(wait=False)  # cancels the cluster's tasks
                raise
            ex.shutdown(wait=True)
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=2)
        return
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise TwinError(f"workers must be a non-negative integer; got {workers!r}")
    if workers == 0:
        yield InlineExecutor(), 1, "the calling process"
        return

    key = (workers, setup)
    pool = _KEPT.get(key) if _KEPT is not None else None
    if pool is None:
        # spawn: no fork of a process that may hold threads (Dask, BLAS); the imports are light.
        pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_worker_init, initargs=(os.getpid(), setup))
        if _KEPT is not None:
            _KEPT[key] = pool
    try:
        yield pool, workers, f"{workers} local worker process{'es' if workers != 1 else ''}"
    except BaseException:
        if _KEPT is not None:
            _KEPT.pop(key, None)
        stop_pool(pool)
        raise
    if _KEPT is None:
        pool.shutdown(wait=True, cancel_futures=True)
