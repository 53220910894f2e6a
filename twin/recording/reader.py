"""Reading a Rerun recording back, with Rerun's own reader (``rerun.chunk.RrdReader``).

:func:`read_back` gives a file's data as NumPy arrays, entity by entity, with
the columns named as Rerun names them; :func:`blueprint_view_names` the names
of the views of its stored blueprint; :func:`rrd_reader` opens a file and
refuses, in one sentence, one that is missing or that Rerun cannot read. The
tests check the recordings of :mod:`twin.recording.core` and
:mod:`twin.sweep.recording` with these; ``twin view`` checks its file.
"""

from __future__ import annotations

import warnings

import numpy as np

from twin.io import check_input_file
from twin.recording.core import (
    TIMELINE,
    RecordingError,
    quiet_native_stderr,
    rr,  # Rerun imported on first use
)

__all__ = ["read_back", "blueprint_view_names", "rrd_reader"]


def _column_to_numpy(col):
    """A Rerun component column (one list per row) as an array, or a list of per-row arrays."""
    import pyarrow as pa

    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks()
    offsets = np.asarray(col.offsets)
    values = col.flatten()
    lengths = np.diff(offsets)
    if pa.types.is_union(values.type) or pa.types.is_struct(values.type):
        # A tensor's buffer (BarChart:values) comes as a union of typed buffers: the rows as Python values.
        return col.to_pylist()
    if pa.types.is_list(values.type) or pa.types.is_large_list(values.type):
        # Nested lists (e.g. line strips): each row is a list of arrays.
        inner_rows = _column_to_numpy(values)
        if isinstance(inner_rows, np.ndarray):
            inner_rows = [r[None] for r in inner_rows]
        return [inner_rows[a:b] for a, b in zip(offsets[:-1], offsets[1:])]
    if pa.types.is_fixed_size_list(values.type):
        width = values.type.list_size
        inner = np.asarray(values.flatten().to_numpy(zero_copy_only=False)).reshape(-1, width)
    else:
        inner = np.asarray(values.to_numpy(zero_copy_only=False))
    if lengths.size and np.all(lengths == 1):
        return inner
    return [inner[a:b] for a, b in zip(offsets[:-1], offsets[1:])]


def rrd_reader(path_rrd):
    """Rerun's reader (``rerun.chunk.RrdReader``) on a file; a missing or unreadable one refused in one sentence.

    A folder, a FIFO or a device is refused before Rerun opens it. What Rerun
    itself would print about a damaged file (a Python warning, its Rust
    logger's lines) is held back: the twin's one sentence says it.
    """

    path = check_input_file(path_rrd, what="recording", expected="an .rrd file", error=RecordingError)
    try:
        with warnings.catch_warnings(), quiet_native_stderr():
            warnings.simplefilter("ignore")
            return rr.chunk.RrdReader(path)
    except Exception as exc:  # the bindings raise plain exceptions for a non-RRD file
        raise RecordingError(f"{str(path)!r} is not a readable Rerun recording: {exc}") from None


def read_back(path_rrd) -> dict[str, dict[str, object]]:
    """Read a recording's data with Rerun's own reader (``rerun.chunk.RrdReader``).

    data = read_back("logs/circle_10mm.rrd")
    data["x/position/servo-designed"]["time_s"], data["x/position/servo-designed"]["Scalars:scalars"]

    Parameters
    ----------
    path_rrd : str or pathlib.Path
        The ``.rrd`` file.

    Returns
    -------
    dict
        Entity path (without the leading ``/``) to a dict of columns named as
        Rerun names them (``"Scalars:scalars"``, ``"Points2D:positions"``,
        ``"Transform3D:translation"``, ``"LineStrips2D:strips"``,
        ``"TextDocument:text"``, AnyValues keys, ...). Temporal entities also
        have ``"time_s"`` (s) and ``"rows"`` (their row count). A column with
        one value per row is an (N,) or (N, k) array; otherwise a list with
        one entry per row (a tensor such as ``BarChart:values`` as Rerun's
        Python values: ``[{"shape": ..., "buffer": [...]}]`` per row).

    Raises
    ------
    RecordingError
        If the file is missing or not a Rerun recording.
    """
    reader = rrd_reader(path_rrd)
    temporal: dict[str, list] = {}
    static: dict[str, dict] = {}
    for chunk in reader.stream():
        entity = chunk.entity_path.lstrip("/")
        if entity.startswith("__"):
            continue
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        if chunk.is_static:
            cols = static.setdefault(entity, {})
            for n in names:
                cols[n] = _column_to_numpy(batch.column(n))
        else:
            if TIMELINE not in names:
                continue
            t_ns = np.asarray(batch.column(TIMELINE).cast("int64").to_numpy())
            # Data columns only: a chunk sent on several timelines has one index column per timeline.
            data = [n for n in names if (batch.schema.field(n).metadata or {}).get(b"rerun:kind", b"data") == b"data"]
            comps = {n: _column_to_numpy(batch.column(n)) for n in data}
            temporal.setdefault(entity, []).append((t_ns, comps))

    out: dict[str, dict[str, object]] = {e: dict(c) for e, c in static.items()}
    for entity, parts in temporal.items():
        t_ns = np.concatenate([p[0] for p in parts])
        order = np.argsort(t_ns, kind="stable")
        cols = out.setdefault(entity, {})
        cols["time_s"] = t_ns[order] / 1e9
        cols["rows"] = int(t_ns.size)
        for name in parts[0][1]:
            pieces = [p[1][name] for p in parts]
            if all(isinstance(p, np.ndarray) for p in pieces):
                cols[name] = np.concatenate(pieces)[order]
            else:
                flat = [row for p in pieces for row in p]
                cols[name] = [flat[i] for i in order]
    return out


def blueprint_view_names(path_rrd) -> list[str]:
    """Names of the views in a recording's stored blueprint (empty if it has none)."""
    reader = rrd_reader(path_rrd)
    names: list[str] = []
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            for col_name in batch.schema.names:
                if col_name.endswith(":display_name") and chunk.entity_path.startswith("/view/"):
                    names.extend(v for row in batch.column(col_name).to_pylist() for v in (row or []))
    return names
