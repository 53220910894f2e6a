"""The Rerun recording of closed-loop runs: runs along one reference, overlaid, with the 3-D gantry.

path = write_recording("logs/circle_10mm.rrd", [traj_pp, traj_servo], title="circle R = 10 mm")

Contents (the recording contract, ``docs/recording.md``); timeline ``time``
in seconds of simulated time (a duration timeline), one row per servo tick;
``<run>`` is the run's name (``Trajectory.controller``) made safe for an
entity path by :func:`twin.recording.core.entity_name`:

=================================  =========  ==========================================
entity                             unit       content
=================================  =========  ==========================================
``x/position/reference``           mm         Scalars: reference carriage position
``y/position/reference``           mm
``x/position/<run>``               mm         Scalars: actual carriage position
``y/position/<run>``               mm
``xy/reference``                   mm         LineStrips2D (static, the whole path) and
                                              Points2D (one point per tick: the marker
                                              at the time cursor)
``xy/<run>``                       mm         the same for the actual path
``x/error/<run>``                  µm         Scalars: tracking error, actual − reference
``y/error/<run>``                  µm
``contour_error/<run>``            µm         Scalars: distance to the path's geometry
``x/command/<run>``                V          Scalars: drive command applied (saturated)
``y/command/<run>``                V
``x/speed/<run>``                  rad/s      Scalars: true rotor speed
``y/speed/<run>``                  rad/s
``fit``                            —          TextDocument (markdown, static): fit % per
                                              axis and contour errors of every run
``metrics/<run>``                  —          AnyValues (static): the run's metrics,
                                              flattened (``fit_percent.x``, ...)
``gantry/<run>/...``               mm         the 3-D machine (:mod:`twin.loop.gantry`)
=================================  =========  ==========================================

Every temporal entity has exactly one row per sample of its run. Each file
holds the default blueprint (:func:`twin.recording.core.make_blueprint`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from twin.io import check_output_path
from twin.loop.closedloop import Trajectory
from twin.loop.gantry import gantry_layout, log_gantry, travel_mm
from twin.machine.params import GantryParams
from twin.metrics import contour_error, path_metrics
from twin.recording.core import (  # rr, rrb: Rerun imported on first use
    M_TO_MM,
    M_TO_UM,
    REFERENCE,
    REFERENCE_COLOR,
    RecordingError,
    entity_name,
    flatten_metrics,
    log_path_2d,
    log_series,
    make_blueprint,
    recording_stream,
    rr,
    run_color,
    time_column,
)

__all__ = ["write_recording"]


def _log_reference(rec, time, ref_xy_m) -> None:
    ref_mm = ref_xy_m * M_TO_MM
    style = rr.SeriesLines(names=REFERENCE, colors=[REFERENCE_COLOR], widths=1.0)
    for i, ax in enumerate("xy"):
        log_series(rec, f"{ax}/position/{REFERENCE}", time, ref_mm[:, i], style)
    log_path_2d(rec, f"xy/{REFERENCE}", time, ref_mm, REFERENCE, REFERENCE_COLOR, 1.0)


def _log_run(rec, part, time, traj: Trajectory, name, color, contour_m) -> None:
    xy_mm = traj.xy_m * M_TO_MM
    err_um = traj.error_xy_m * M_TO_UM
    style = rr.SeriesLines(names=name, colors=[color], widths=1.5)  # the run's look in every plot
    for i, ax in enumerate("xy"):
        log_series(rec, f"{ax}/position/{part}", time, xy_mm[:, i], style)
        log_series(rec, f"{ax}/error/{part}", time, err_um[:, i], style)
        log_series(rec, f"{ax}/command/{part}", time, traj.u_v[:, i], style)
        log_series(rec, f"{ax}/speed/{part}", time, traj.omega_rad_s[:, i], style)
        if traj.feedback_m is not None:  # what the controller sees, beside where the tool is (position)
            log_series(rec, f"{ax}/feedback/{part}", time, traj.feedback_m[:, i] * M_TO_MM, style)
    log_series(rec, f"contour_error/{part}", time, contour_m * M_TO_UM, style)
    log_path_2d(rec, f"xy/{part}", time, xy_mm, name, color, 1.5)


def _log_runs(rec, time, runs: list[Trajectory], parts: list[str], metrics: dict, travel, offsets) -> list[tuple]:
    """Log every run (its series, its 3-D gantry, its metrics); return the fit table's rows.

    A run left out of ``metrics`` gets ``path_metrics(traj.path, traj.xy_m)``.
    """
    rec.log("gantry", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rows = []
    for i, (traj, part) in enumerate(zip(runs, parts)):
        color, colour_name = run_color(traj.controller, i)
        m = metrics.get(traj.controller)
        if m is None:
            m = path_metrics(traj.path, traj.xy_m)
        ce = contour_error(traj.path, traj.xy_m)
        _log_run(rec, part, time, traj, traj.controller, color, ce)
        log_gantry(rec, part, time, traj, traj.controller, color, travel, offsets[i])
        flat = flatten_metrics(m)
        flat.setdefault("samples", float(traj.n_samples))
        flat.setdefault("saturated_fraction", traj.saturated_fraction)
        rec.log(f"metrics/{part}", rr.AnyValues(**flat), static=True)
        rows.append((traj.controller, colour_name, dict(m.get("fit_percent") or {}), ce))
    return rows

def _fmt(value, scale=1.0, digits=1) -> str:
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
        return "—"
    return f"{value * scale:.{digits}f}"


def _fit_document(title: str, rows, notes: str | None) -> str:
    """The fit table (markdown): per run, fit % per axis and contour errors."""
    lines = [
        f"### {title}",
        "",
        "| run | colour | fit X % | fit Y % | max contour error µm | RMS contour error µm |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for name, colour_name, fit, ce_m in rows:
        lines.append(
            f"| {name} | {colour_name} | {_fmt(fit.get('x'))} | {_fmt(fit.get('y'))} | "
            f"{_fmt(float(np.max(ce_m)), M_TO_UM)} | {_fmt(float(np.sqrt(np.mean(ce_m**2))), M_TO_UM)} |"
        )
    lines += [
        "",
        "Reference in grey. Fit % is the NRMSE fit of the carriage position to the reference "
        "(the paper's Table I); contour error is the distance to the path's geometry.",
    ]
    if notes:
        lines += ["", notes]
    return "\n".join(lines) + "\n"


def _check_runs(runs: Sequence[Trajectory]) -> list[str]:
    if isinstance(runs, Trajectory):
        runs = [runs]
    if len(runs) == 0:
        raise RecordingError("a recording needs at least one run; got none")
    parts: list[str] = []
    first = runs[0]
    for traj in runs:
        if not isinstance(traj, Trajectory):
            raise RecordingError(f"runs must be Trajectory objects; got {type(traj).__name__}")
        part = entity_name(traj.controller)
        if part in parts:
            raise RecordingError(
                f"two runs are named {traj.controller!r} (entity {part!r}); give every run of a recording its own name"
            )
        parts.append(part)
        same = traj.t_s.shape == first.t_s.shape and np.array_equal(traj.t_s, first.t_s) and np.array_equal(
            traj.ref_xy_m, first.ref_xy_m
        )
        if not same:
            raise RecordingError(
                f"all runs of one recording must follow the same reference; {traj.controller!r} differs from "
                f"{first.controller!r} (write one file per path)"
            )
    return parts


def write_recording(
    path_rrd,
    runs: Sequence[Trajectory],
    *,
    title: str,
    params: GantryParams | None = None,
    metrics: Mapping[str, Mapping] | None = None,
    notes: str | None = None,
    extra=None,
) -> Path:
    """Write runs along one reference path to a Rerun file, atomically.

    path = write_recording("logs/circle_10mm.rrd", [traj_pp, traj_servo], title="circle R = 10 mm")

    Parameters
    ----------
    path_rrd : str or pathlib.Path
        Destination ``.rrd``; its folder must exist. An existing file is
        replaced (the caller decides about overwriting, e.g. with
        :func:`twin.io.check_output_path`). The data go to a temporary file
        beside it, renamed onto it once complete.
    runs : sequence of Trajectory (or one Trajectory)
        The runs, all on the same reference (same times and reference
        positions). Each run's entity name is ``entity_name(traj.controller)``;
        the names must differ.
    title : str
        Recording name shown by the viewer, and the fit table's heading.
    params : GantryParams, optional
        The machine, for the travel drawn in the 3-D view; default the paper's.
    metrics : mapping of run name to dict, optional
        Per run (keyed by ``traj.controller``), a dict like
        :func:`twin.metrics.path_metrics` returns, for the fit table and
        ``metrics/<run>``. Runs left out get ``path_metrics(traj.path, traj.xy_m)``.
    notes : str, optional
        Markdown appended to the fit table (e.g. the paper's values).
    extra : object, optional
        More streams: ``extra.log(rec, time)`` is called inside the stream
        (``time`` the run's time column) and ``extra.views`` (rerun blueprint
        views) are added as tabs beside the contour error (the part program's
        streams, :mod:`twin.gcode.recording`).

    Returns
    -------
    pathlib.Path
        ``path_rrd``.

    Raises
    ------
    RecordingError
        No runs, two runs with the same entity name, runs on different
        references, a run named ``reference``, or Rerun disabled by the
        environment (``RERUN=off``).
    twin.io.OutputError
        If the folder is missing or not writable.

    Notes
    -----
    Positions in mm, errors in µm, commands in V, speeds in rad/s; one ``send_columns`` call per
    series, styling and geometry static (``docs/recording.md``).
    """
    path_rrd = check_output_path(path_rrd, force=True, what="recording")
    runs = [runs] if isinstance(runs, Trajectory) else list(runs)
    parts = _check_runs(runs)
    params = params if params is not None else GantryParams()
    metrics = dict(metrics or {})
    travel = travel_mm(params)
    offsets, eye, centre = gantry_layout(travel, len(runs))

    blueprint = make_blueprint(eye_position_mm=eye, eye_target_mm=centre,
                               extra_views=() if extra is None else tuple(extra.views))
    with recording_stream(path_rrd, title=title, blueprint=blueprint) as rec:
        time = time_column(runs[0].t_s)
        if extra is not None:
            extra.log(rec, time)
        _log_reference(rec, time, runs[0].ref_xy_m)
        rows = _log_runs(rec, time, runs, parts, metrics, travel, offsets)
        rec.log("fit", rr.TextDocument(_fit_document(title, rows, notes), media_type=rr.MediaType.MARKDOWN), static=True)
    return path_rrd

