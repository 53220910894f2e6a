"""A part program's recording: the programmed, planned and tool paths, and the block on the timeline.

write_program_recording("logs/run_pocket.rrd", run, title="pole-placement on pocket.ngc")

On top of a run's recording (:func:`twin.loop.recording.write_recording`):

====================================  =====  ====================================================
entity                                unit   what
====================================  =====  ====================================================
``xy/programmed``                     mm     LineStrips2D: the program's lines and arcs (rapids grey)
``xy/planned``                        mm     LineStrips2D: the planner's path (blends, merges)
``xy/<run>/contour``                  mm     Points2D: the tool path coloured by contour error
                                             (blue 0 to red at the run's maximum)
``program/line``                      --     Scalars: the source line of the block being run
``program/contour_error/<run>``       µm     Scalars: contour error against the programmed path
====================================  =====  ====================================================
"""

from __future__ import annotations

import numpy as np

from twin.loop.recording import write_recording
from twin.recording.core import (  # Rerun imported on first use
    M_TO_MM,
    M_TO_UM,
    entity_name,
    rr,
    rrb,
)

_PROGRAMMED = (255, 255, 255)
_RAPID = (110, 110, 110)
_PLANNED = (255, 200, 0)


def _strips(geometry, step_m: float = 2e-4):
    """Polylines (mm) of each segment, sampled every ``step_m`` (arcs) or at the ends (lines)."""
    out = []
    for sg in geometry.segments:
        n = 2 if not hasattr(sg, "radius_m") else max(3, int(np.ceil(sg.length_m / step_m)) + 1)
        out.append((sg.point_at(np.linspace(0.0, sg.length_m, n)) * M_TO_MM, getattr(sg, "kind", "")))
    return out


def _colormap(x: np.ndarray) -> np.ndarray:
    """Blue (0) through green to red (1), uint8 RGB."""
    x = np.clip(x, 0.0, 1.0)
    r = np.clip(2.0 * x - 0.5, 0.0, 1.0)
    g = 1.0 - np.abs(2.0 * x - 1.0)
    b = np.clip(1.0 - 2.0 * x, 0.0, 1.0)
    return (np.column_stack([r, g, b]) * 255).astype(np.uint8)


class _ProgramStreams:
    """The ``extra`` of :func:`write_recording` for one program run."""

    views = (rrb.TimeSeriesView(name="Program line", origin="program/line"),
             rrb.TimeSeriesView(name="Contour error vs program (µm)", origin="program/contour_error"))

    def __init__(self, run) -> None:
        self.run = run

    def log(self, rec, time) -> None:
        run, plan = self.run, self.run.plan
        prog = _strips(plan.reference.geometry)
        feed = [p for p, k in prog if k != "G0"]
        rapid = [p for p, k in prog if k == "G0"]
        rec.log("xy/programmed", rr.LineStrips2D(feed, colors=[_PROGRAMMED], radii=[-1.0]), static=True)
        if rapid:
            rec.log("xy/programmed/rapids", rr.LineStrips2D(rapid, colors=[_RAPID], radii=[-0.5]), static=True)
        rec.log("xy/planned", rr.LineStrips2D([p for p, _ in _strips(plan.planned)], colors=[_PLANNED], radii=[-1.0]),
                static=True)
        part = entity_name(run.trajectory.controller)
        ce = run.contour_error_m
        scale = max(float(run.max_contour_error_m), 1e-12)
        rec.log(f"xy/{part}/contour", rr.Points2D(run.trajectory.xy_m * M_TO_MM, colors=_colormap(ce / scale),
                                                  radii=[-2.0]), static=True)
        lines = np.array([b.line for b in plan.program.blocks])
        line_of_sample = np.where(plan.block_index >= 0, lines[np.maximum(plan.block_index, 0)], 0).astype(float)
        rec.log("program/line", rr.SeriesLines(names="line"), static=True)
        rec.send_columns("program/line", indexes=[time], columns=rr.Scalars.columns(scalars=line_of_sample))
        rec.log(f"program/contour_error/{part}", rr.SeriesLines(names=run.trajectory.controller), static=True)
        rec.send_columns(f"program/contour_error/{part}", indexes=[time],
                         columns=rr.Scalars.columns(scalars=ce * M_TO_UM))


def write_program_recording(path_rrd, run, *, title: str, params=None):
    """Write a part program's run (a :class:`twin.gcode.ProgramRun`) with its program streams.

    Returns the path written (atomically, as :func:`twin.loop.recording.write_recording`).
    """
    return write_recording(path_rrd, [run.trajectory], title=title, params=params,
                           metrics={run.trajectory.controller: run.summary}, extra=_ProgramStreams(run))
