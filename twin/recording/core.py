"""The Rerun core of every recording: the stream, the one blueprint factory, names, colours and writer helpers.

with recording_stream(path, title="circle R = 10 mm", blueprint=make_blueprint()) as rec: ...

This package (:mod:`twin.recording`: this core, :mod:`~twin.recording.reader`,
:mod:`~twin.recording.viewer`) and each feature's own ``recording.py`` are the
only modules of the twin that import :mod:`rerun`. Here: the explicit
:class:`rerun.RecordingStream` per file (never the global recording), opened
by :func:`recording_stream`; the one blueprint factory (:func:`make_blueprint`);
one helper per kind of stream (:func:`log_series`, :func:`log_path_2d`), bulk
data sent as columns (``send_columns``), styling logged once as static. It
knows no feature: a closed-loop run's recording is
:mod:`twin.loop.recording`, a ballbar test's :mod:`twin.iso230.recording`, a
part program's :mod:`twin.gcode.recording`, a measured log's
:mod:`twin.measured.recording`, a sweep's :mod:`twin.sweep.recording`, a
sensitivity study's :mod:`twin.gsa.recording`. The recording contract (the
entities every file holds) is ``docs/recording.md``.
"""

from __future__ import annotations

import importlib
import inspect
import math
import os
import re
import sys
import uuid
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np

from twin.errors import TwinError, arg
from twin.io import atomic_path


class _OnFirstUse:
    """A module imported when one of its names is first used: a process that never records (a sweep's
    worker, a command asked for no recording) does not pay Rerun's import (about 0.2 s)."""

    def __init__(self, name: str) -> None:
        self._name, self._module = name, None

    def __getattr__(self, attr: str) -> Any:
        if self._module is None:
            self._module = importlib.import_module(self._name)
        return getattr(self._module, attr)


rr: Any = _OnFirstUse("rerun")
rrb: Any = _OnFirstUse("rerun.blueprint")

__all__ = [
    "APPLICATION_ID",
    "TIMELINE",
    "REFERENCE",
    "REFERENCE_COLOR",
    "RecordingError",
    "check_recording_enabled",
    "entity_name",
    "flatten_metrics",
    "log_path_2d",
    "log_series",
    "make_blueprint",
    "recording_stream",
    "run_color",
    "time_column",
]

APPLICATION_ID = "xy_gantry_twin"
"""Rerun application id of every recording (the viewer keys blueprints on it)."""
TIMELINE = "time"
"""The timeline: simulated time, s (a duration timeline)."""
REFERENCE = "reference"
"""Entity name of the reference; no run may be called this."""

M_TO_MM = 1e3
M_TO_UM = 1e6
REFERENCE_COLOR = (200, 200, 200)
"""Colour of the reference in every view."""

# Colours per controller name (the controllers of ``twin run``), so that a
# controller has the same colour in every file; other names take the palette
# in order.
_CONTROLLER_COLORS = {
    "pole-placement": ((31, 119, 180), "blue"),
    "lqr-energy": ((255, 127, 14), "orange"),
    "lqr-modified": ((44, 160, 44), "green"),
    "servo-designed": ((214, 39, 40), "red"),
    "servo-baseline": ((148, 103, 189), "purple"),
}
_PALETTE = (
    ((23, 190, 207), "cyan"),
    ((227, 119, 194), "pink"),
    ((188, 189, 34), "olive"),
    ((140, 86, 75), "brown"),
    ((255, 187, 120), "light orange"),
    ((152, 223, 138), "light green"),
)


_SAFE = re.compile(r"[^A-Za-z0-9_.\-]+")


class RecordingError(TwinError):
    """A recording cannot be written, read or shown."""


# ------------------------------------------------------------------ names and colours


def entity_name(name: str) -> str:
    """Make a run's name safe as one entity-path part.

    part = entity_name("servo-designed / circle 10 mm")   # 'servo-designed_circle_10_mm'

    Letters, digits, ``_``, ``.`` and ``-`` are kept; every other run of
    characters (spaces, ``/``, ...) becomes one ``_``.

    Raises
    ------
    RecordingError
        If nothing usable is left, or the name is ``reference`` (reserved).
    """
    part = _SAFE.sub("_", str(name)).strip("_")
    if not part or set(part) <= {"."}:
        raise RecordingError(f"run name {name!r} has no letters or digits to name an entity with")
    if part == REFERENCE:
        raise RecordingError(f"run name {name!r} is reserved for the reference path; rename the run")
    return part


def run_color(name: str, index: int) -> tuple[tuple[int, int, int], str]:
    """Colour (RGB, and its name for the fit table) of run ``index`` called ``name``."""
    if name in _CONTROLLER_COLORS:
        return _CONTROLLER_COLORS[name]
    return _PALETTE[index % len(_PALETTE)]


# ------------------------------------------------------------------ blueprint


def make_blueprint(*, eye_position_mm=None, eye_target_mm=None, extra_views=()) -> rrb.Blueprint:
    """The default layout of every recording (the one blueprint factory).

    bp = make_blueprint(eye_position_mm=(0, -600, 400), eye_target_mm=(0, 0, 0))

    Three columns: the XY path view (reference and every run) above the fit
    table; the X and Y position views above the error views (contour error,
    tracking error X and Y, as tabs); the 3-D gantry above the commands and
    rotor speeds (tabs). The time panel follows the latest data, so the
    viewer opens at the end of the runs with every path drawn.

    Parameters
    ----------
    eye_position_mm, eye_target_mm : (3,) array_like, optional
        Where the 3-D view's camera stands and looks, mm.
    extra_views : sequence of rerun blueprint views, optional
        Added as tabs after the tracking errors (a part program's block timeline).
    """
    eye = None
    if eye_position_mm is not None and eye_target_mm is not None:
        eye = rrb.EyeControls3D(
            kind="Orbital",
            position=[float(v) for v in eye_position_mm],
            look_target=[float(v) for v in eye_target_mm],
            eye_up=[0.0, 0.0, 1.0],
        )
    left = rrb.Vertical(
        rrb.Spatial2DView(name="XY path (mm)", origin="xy"),
        rrb.TextDocumentView(name="Fit", origin="fit"),
        row_shares=[2, 1],
    )
    middle = rrb.Vertical(
        rrb.TimeSeriesView(name="X position (mm)", origin="x/position"),
        rrb.TimeSeriesView(name="Y position (mm)", origin="y/position"),
        rrb.Tabs(
            rrb.TimeSeriesView(name="Contour error (µm)", origin="contour_error"),
            rrb.TimeSeriesView(name="Tracking error X (µm)", origin="x/error"),
            rrb.TimeSeriesView(name="Tracking error Y (µm)", origin="y/error"),
            *extra_views,
            active_tab=0,
        ),
    )
    right = rrb.Vertical(
        rrb.Spatial3DView(name="Gantry (mm)", origin="gantry", eye_controls=eye),
        rrb.Tabs(
            rrb.TimeSeriesView(name="Command X (V)", origin="x/command"),
            rrb.TimeSeriesView(name="Command Y (V)", origin="y/command"),
            rrb.TimeSeriesView(name="Rotor speed X (rad/s)", origin="x/speed"),
            rrb.TimeSeriesView(name="Rotor speed Y (rad/s)", origin="y/speed"),
            active_tab=0,
        ),
        row_shares=[3, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, middle, right, column_shares=[3, 3, 2.2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        _time_panel(),
        auto_views=False,
    )


def _time_panel():
    """The time panel, collapsed on the ``time`` timeline.

    rerun-sdk up to 0.45 takes ``play_state="following"`` (open a file at its end, the
    whole run shown); 0.46 no longer has the argument, so it is passed only where it exists.
    """

    import rerun.blueprint as rrb

    kw = {"play_state": "following"} if "play_state" in inspect.signature(rrb.TimePanel.__init__).parameters else {}
    return rrb.TimePanel(state="collapsed", timeline=TIMELINE, **kw)


# ------------------------------------------------------------------ streams


def time_column(t_s: np.ndarray) -> rr.TimeColumn:
    # Whole nanoseconds, rounded: TimeColumn would truncate k*1e-3*1e9, which
    # lands a nanosecond early for many k.
    ns = np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))


def log_series(rec, entity, time, values, style: rr.SeriesLines) -> None:
    rec.log(entity, style, static=True)
    rec.send_columns(entity, indexes=[time], columns=rr.Scalars.columns(scalars=values))


def log_path_2d(rec, entity, time, xy_mm, name, color, width) -> None:
    # 2-D views draw +y downwards (image convention); the table's +y is up.
    rec.log(entity, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    rec.log(
        entity,
        rr.LineStrips2D([xy_mm], colors=[color], radii=[-width], labels=[name], show_labels=False),
        static=True,
    )
    rec.log(entity, rr.Points2D.from_fields(colors=[color], radii=[-3.0 * width]), static=True)
    rec.send_columns(entity, indexes=[time], columns=rr.Points2D.columns(positions=xy_mm))


def flatten_metrics(metrics: Mapping, prefix: str = "") -> dict:
    """Numbers and strings of a nested metrics dict, keys joined with '.'."""
    out: dict = {}
    for key, value in metrics.items():
        k = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, k + "."))
        elif isinstance(value, bool):
            out[k] = value
        elif isinstance(value, (int, float, np.integer, np.floating)):
            if math.isfinite(float(value)):
                out[k] = float(value)
        elif isinstance(value, str):
            out[k] = value
    return out


_RERUN_OFF = ("0", "false", "off", "no")


def check_recording_enabled() -> None:
    """Refuse, before any work, to record when Rerun is disabled by the environment (``RERUN=off``).

    Reads the variable itself: a Rerun stream made while disabled prints
    warnings of its own at exit, beside the one sentence the twin gives.
    """

    if os.environ.get("RERUN", "").strip().lower() in _RERUN_OFF:
        raise RecordingError("Rerun logging is disabled by the environment (RERUN=off); unset RERUN to write "
                             f"recordings, or pass {arg('rrd=False', '--no-rrd')}")


@contextmanager
def recording_stream(path_rrd, *, title: str, blueprint: rrb.Blueprint) -> Iterator[rr.RecordingStream]:
    """An explicit recording stream saving to ``path_rrd`` atomically, with its default blueprint.

    with recording_stream(path, title="circle R = 10 mm", blueprint=make_blueprint()) as rec: ...

    The data go to a temporary file beside ``path_rrd``, renamed onto it when
    the block ends without an error (and removed otherwise); the stream is
    flushed and disconnected, which writes the file's footer. The caller
    checks ``path_rrd`` first (:func:`twin.io.check_output_path`).

    Raises
    ------
    RecordingError
        If Rerun is disabled by the environment (``RERUN=off``).
    """
    check_recording_enabled()
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    if not rr.is_enabled(recording=rec):
        raise RecordingError(f"Rerun logging is disabled (RERUN); unset RERUN to write recordings, or pass {arg('rrd=False', '--no-rrd')}")
    with atomic_path(path_rrd) as tmp:
        try:
            rec.save(tmp, default_blueprint=blueprint)
            rec.send_recording_name(title)
            yield rec
            rec.flush()
        finally:
            # Closes the file sink and writes the footer (the chunk manifest).
            rec.disconnect()


@contextmanager
def quiet_native_stderr() -> Iterator[None]:
    """Hide what native code (Rerun's Rust logger) prints on file descriptor 2 inside the block.

    Used around calls whose failure the twin reports itself in one sentence,
    so that the user sees that sentence alone.
    """
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # pragma: no cover - no file descriptor 2
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
