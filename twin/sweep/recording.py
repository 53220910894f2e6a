"""The Rerun recording of a friction sweep: each metric against a friction value.

:func:`write_sweep_recording` turns the rows of :func:`twin.sweep.run_sweep`
into one series per controller, compensation and the other varying friction
values, plotted against the swept friction as an integer sequence timeline
in small units (``coulomb_mN``, ...), with a markdown table of every row;
:func:`make_sweep_blueprint` is its layout. The stream, names and colours
are those of :mod:`twin.recording.core`, so a controller has the same colour here
as in its runs' recordings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from twin.io import check_output_path
from twin.recording.core import (  # rr, rrb: Rerun imported on first use
    M_TO_MM,
    RecordingError,
    entity_name,
    recording_stream,
    rr,
    rrb,
    run_color,
)

__all__ = ["make_sweep_blueprint", "write_sweep_recording"]

# Rerun plots series against a timeline; a sweep's x axis (a friction value) becomes an
# integer sequence timeline in small units: row column key -> (timeline name, scale).
_SWEEP_X = {
    "coulomb_n": ("coulomb_mN", 1e3),
    "coulomb_neg_n": ("coulomb_neg_mN", 1e3),
    "static_n": ("static_mN", 1e3),
    "viscous_n_s_m": ("viscous_mN_s_per_m", 1e3),
    "stribeck_velocity_m_s": ("stribeck_velocity_um_s", 1e6),
}
# row column, entity under sweep/, scale, view name
_SWEEP_METRICS = (
    ("fit_x_percent", "fit/x", 1.0, "Fit X (%)"),
    ("fit_y_percent", "fit/y", 1.0, "Fit Y (%)"),
    ("reversal_spike_at_speed_um", "spike", 1.0, "Reversal spike at speed (µm)"),
    ("max_contour_error_mm", "contour_error", M_TO_MM, "Max contour error (µm)"),
)


def make_sweep_blueprint(timeline: str) -> rrb.Blueprint:
    """The default layout of a sweep's recording (its one blueprint factory).

    bp = make_sweep_blueprint("coulomb_mN")

    Fit X and Y one above the other, the reversal spike above the contour
    error, and the table of every row; the time panel collapsed on
    ``timeline``, the sweep's x axis.
    """
    views = [rrb.TimeSeriesView(name=name, origin=f"sweep/{ent}") for _, ent, _, name in _SWEEP_METRICS]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*views[:2]), rrb.Vertical(*views[2:]),
                       rrb.TextDocumentView(name="Sweep", origin="sweep/table"), column_shares=[3, 3, 2]),
        rrb.TimePanel(state="collapsed", timeline=timeline),
        auto_views=False,
    )


def write_sweep_recording(path_rrd, rows: Sequence[Mapping], *, x_column: str | None = None,
                          title: str = "friction sweep") -> Path:
    """Write a friction sweep's metrics against friction to a Rerun file, atomically.

    path = write_sweep_recording("logs/sweep.rrd", result.rows)

    Parameters
    ----------
    path_rrd : str or pathlib.Path
        Destination ``.rrd`` (replaced if it exists; its folder must exist).
    rows : sequence of dict
        Rows of :func:`twin.sweep.run_sweep` (failed rows are left out).
    x_column : str, optional
        The friction column on the x axis (``x_coulomb_n``, ``y_static_n``, ...);
        default the Coulomb friction if it varies, else the first varying one.
    title : str
        Recording name shown by the viewer.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    The x axis is a sequence timeline in small units (``coulomb_mN``: Coulomb
    friction in mN; ``viscous_mN_s_per_m``, ``static_mN``,
    ``stribeck_velocity_um_s``; ``x_``/``y_`` prefixed when the axes differ).
    One series per controller × compensation × the other varying friction
    values (× path, when several) under ``sweep/fit/x``, ``sweep/fit/y``,
    ``sweep/spike`` (µm) and ``sweep/contour_error`` (µm); ``sweep/table`` is
    a markdown table of every row.
    """
    path_rrd = check_output_path(path_rrd, force=True, what="recording")
    rows = [r for r in rows if not r.get("error")]
    if not rows:
        raise RecordingError("the sweep has no finished rows to record")
    x_column, varying = _x_column(rows, x_column)
    axis, key = x_column.split("_", 1)
    twin_col = f"{'y' if axis == 'x' else 'x'}_{key}"
    both = all(r[twin_col] == r[x_column] for r in rows)
    timeline, scale = _SWEEP_X[key]
    timeline = timeline if both else f"{axis}_{timeline}"
    others, other_names = _other_columns(rows, varying, x_column)
    multi_path = len({(r["path"], r["size_mm"]) for r in rows}) > 1
    series: dict[tuple, list] = {}
    for r in rows:
        k = (r["controller"], bool(r["friction_comp"]), *((r["path"], r["size_mm"]) if multi_path else ()),
             *(r[c] for c in others))
        series.setdefault(k, []).append(r)

    with recording_stream(path_rrd, title=title, blueprint=make_sweep_blueprint(timeline)) as rec:
        for i, (k, rs) in enumerate(series.items()):
            _log_sweep_series(rec, i, k, rs, x_column, timeline, scale, multi_path, other_names)
        table = _sweep_table(title, rows, key if both else x_column, x_column, others, other_names)
        rec.log("sweep/table", rr.TextDocument(table, media_type=rr.MediaType.MARKDOWN), static=True)
    return path_rrd


def _x_column(rows: list[Mapping], x_column: str | None) -> tuple[str, list[str]]:
    """The friction column on the x axis (checked, or chosen: Coulomb first) and the friction columns that vary."""
    friction_cols = [f"{ax}_{k}" for ax in "xy" for k in _SWEEP_X]
    varying = [c for c in friction_cols if len({r[c] for r in rows}) > 1]
    if x_column is None:
        x_column = next((c for c in ("x_coulomb_n", "y_coulomb_n") if c in varying), varying[0] if varying else None)
    if x_column is None or x_column not in friction_cols:
        raise RecordingError(f"no friction column to plot against; expected one of {', '.join(varying or friction_cols)}")
    return x_column, varying


def _other_columns(rows: list[Mapping], varying: list[str], x_column: str) -> tuple[list[str], list[str]]:
    """The varying friction columns that name a series besides the x column, and their names in labels.

    A column that follows from the x value is left out; a value alike on both axes is named without its axis.
    """
    by_x: dict[float, set] = {}
    for c in varying:  # leave out what follows from the x value (the resolved negative Coulomb, the static level)
        by_x.clear()
        for r in rows:
            by_x.setdefault(r[x_column], set()).add(r[c])
        if all(len(v) == 1 for v in by_x.values()):
            varying = [v for v in varying if v != c] if c != x_column else varying
    # Both axes alike: one value, named without its axis.
    alike = {c for c in varying if c.startswith("x_") and f"y_{c[2:]}" in varying
             and all(r[c] == r[f"y_{c[2:]}"] for r in rows)}
    others = [c for c in varying if c != x_column and not (c.startswith("y_") and f"x_{c[2:]}" in alike)]
    return others, [c[2:] if c in alike else c for c in others]


def _log_sweep_series(rec, i: int, k: tuple, rs: list, x_column: str, timeline: str, scale: float, multi_path: bool,
                      other_names: list[str]) -> None:
    """Log one series (controller, compensation, path, other friction values ``k``) of every metric against x."""
    rs.sort(key=lambda r: r[x_column])
    extra = ([f"{k[2]} {k[3]:g} mm"] if multi_path else []) + [
        f"{n} {v:g}" for n, v in zip(other_names, k[4:] if multi_path else k[2:])]
    label = " ".join([k[0], "compensated" if k[1] else "uncompensated", *extra])
    color, _ = run_color(k[0], i)
    if k[1]:  # compensated: the controller's colour, lighter
        color = tuple(int(c + 0.5 * (255 - c)) for c in color)
    seq = rr.TimeColumn(timeline, sequence=np.rint(np.array([r[x_column] for r in rs]) * scale).astype(np.int64))
    for col, ent, f, _ in _SWEEP_METRICS:
        entity = f"sweep/{ent}/{entity_name(label)}"
        vals = np.array([math.nan if r[col] is None else r[col] * f for r in rs], dtype=float)
        rec.log(entity, rr.SeriesLines(names=label, colors=[color], widths=1.5), static=True)
        rec.log(entity, rr.SeriesPoints(names=label, colors=[color], marker_sizes=3.0), static=True)
        rec.send_columns(entity, indexes=[seq], columns=rr.Scalars.columns(scalars=vals))


def _num(v, scale=1.0, digits=1) -> str:
    """A table cell: ``v * scale`` with ``digits`` decimals, or a dash for a missing or non-finite value."""
    return "—" if v is None or not math.isfinite(v) else f"{v * scale:.{digits}f}"


def _sweep_table(title: str, rows: list[Mapping], x_head: str, x_column: str, others: list[str],
                 other_names: list[str]) -> str:
    """The markdown table of every row: controller, compensation, path, friction values and the metrics."""
    head = ["controller", "comp", "path", x_head, *other_names, "fit X %", "fit Y %", "spike µm", "contour µm"]
    lines = [f"# {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["controller"], "on" if r["friction_comp"] else "off", f"{r['path']} {r['size_mm']:g} mm",
                 *(f"{r[c]:g}" for c in (x_column, *others)), _num(r["fit_x_percent"], 1.0, 2),
                 _num(r["fit_y_percent"], 1.0, 2), _num(r["reversal_spike_at_speed_um"]),
                 _num(r["max_contour_error_mm"], M_TO_MM)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
