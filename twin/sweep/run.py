"""The friction sweep on the engine: its grid's points, its columns, its plots and its recording.

result = run_sweep(spec, prepare_context(spec, params, designs), "logs/sweep.parquet", workers=2)

:func:`run_sweep` runs a :class:`~twin.sweep.spec.SweepSpec`'s grid on
:func:`twin.engine.run.run_points` with the sweep's point function
(:func:`~twin.sweep.worker.run_point`) and columns; :func:`read_table`,
:func:`check_files` and :class:`SweepStore` are the engine's with the sweep's
columns as the default.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from twin.engine import store as _store
from twin.engine import table as _table
from twin.engine.run import Output, SweepResult, run_points
from twin.errors import arg
from twin.machine.sim import quiet_mujoco_warnings
from twin.recording.core import check_recording_enabled
from twin.sweep.spec import SweepSpec
from twin.sweep.worker import COLUMNS, SweepContext, failed_row, run_point

__all__ = ["SweepStore", "check_files", "read_table", "run_sweep", "sweep_outputs"]


class SweepStore(_store.SweepStore):
    """The engine's store (:class:`twin.engine.store.SweepStore`) with the friction sweep's columns by default."""

    def __init__(self, out: str | Path, sweep_id: str, spec: Mapping[str, Any], *,
                 columns: Sequence[tuple[str, str]] = COLUMNS, **kw: Any):
        super().__init__(out, sweep_id, spec, columns=columns, **kw)


def check_files(out: str | Path, outputs: Mapping[Path, str] | None = None, *,
                columns: Sequence[tuple[str, str]] = COLUMNS, force: bool = False) -> None:
    """:func:`twin.engine.store.check_files` with the friction sweep's columns by default."""
    _store.check_files(out, outputs, columns=columns, force=force)


def read_table(path: str | Path, columns: Sequence[tuple[str, str]] = COLUMNS) -> list[dict[str, Any]]:
    """:func:`twin.engine.table.read_table` with the friction sweep's columns by default (for a CSV table)."""
    return _table.read_table(path, columns)


def sweep_outputs(spec: SweepSpec, out: str | Path, *, plots: bool, rrd: str | Path | None,
                  sweep_id: str = "") -> list[Output]:
    """The files a sweep writes from its rows besides the table: ``<out stem>_fit.png`` and, when a circle
    runs, ``_spike.png`` (with ``plots``), and the recording at ``rrd``."""
    from twin.sweep.plots import (  # the parent's, after the points: never in a worker
        plot_fit,
        plot_spike,
    )

    out = Path(out)
    outputs = []
    if plots:
        prefix = out.with_name(out.stem)
        outputs.append(Output(prefix.with_name(prefix.name + "_fit.png"), "plot",
                              lambda rows, p: plot_fit(rows, spec, p), by=arg("out")))
        if "circle" in spec.path:
            outputs.append(Output(prefix.with_name(prefix.name + "_spike.png"), "plot",
                                  lambda rows, p: plot_spike(rows, spec, p), by=arg("out")))
    if rrd is not None:
        given = Path(rrd) != out.with_suffix(".rrd")  # else the default <out stem>.rrd
        outputs.append(Output(Path(rrd), "recording", lambda rows, p: _record_sweep(rows, spec, sweep_id, p),
                              by=arg("rrd") if given else arg("out"), given=given))
    return outputs


def run_sweep(spec: SweepSpec, ctx: SweepContext, out: str | Path, *, plots: bool = False,
              rrd: str | Path | None = None, **kw) -> SweepResult:
    """Run every point of ``spec`` not yet in ``out``; store each row as it finishes.

    result = run_sweep(spec, prepare_context(spec, params, designs), "logs/sweep.parquet", workers=2)

    Parameters
    ----------
    spec : SweepSpec
        The grid.
    ctx : SweepContext
        From :func:`~twin.sweep.worker.prepare_context`.
    out : path-like
        The table file (``.parquet`` or ``.csv``); the database is ``<out>.sqlite``.
        An ``out`` holding this sweep is resumed; another sweep is refused
        unless ``force``.
    plots : bool
        Write ``<out stem>_fit.png`` (and ``_spike.png`` when a circle ran).
    rrd : path-like, optional
        Write the sweep's Rerun recording there.
    **kw
        ``workers``, ``scheduler``, ``force``, ``progress``, ``notify``,
        ``min_write_interval_s``: as for :func:`run_points`.

    Returns
    -------
    SweepResult

    Notes
    -----
    The plots and the recording are checked before any point runs
    (:func:`sweep_outputs`): a file there that this sweep did not write is
    refused unless ``force``; this sweep's own are rewritten from all its
    rows on every run. On SIGINT or SIGTERM the workers are stopped at once
    and :class:`SweepInterrupted` propagates with every finished row saved.
    A study that stops before any point finished leaves no files.
    """
    if rrd is not None:
        check_recording_enabled()
    outputs = sweep_outputs(spec, out, plots=plots, rrd=rrd, sweep_id=ctx.sweep_id)
    kw.setdefault("columns", COLUMNS)
    return run_points(spec.points(), ctx, out, spec=spec.to_dict(), outputs=outputs, task=run_point, failed=failed_row,
                      worker_setup=quiet_mujoco_warnings, **kw)


def _record_sweep(rows, spec: SweepSpec, sweep_id: str, path: Path) -> bool:
    from twin.sweep.plots import x_dimension
    from twin.sweep.recording import write_sweep_recording

    if not any(not r.get("error") for r in rows):
        return False
    dim = x_dimension(spec)
    column = dim.replace(".", "_") if "." in dim else f"x_{dim}"
    write_sweep_recording(path, rows, x_column=column, title=f"friction sweep {sweep_id}")
    return True
