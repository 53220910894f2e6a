"""Tracking, contour, circle and step metrics (NumPy only).

Every length is in m and every time in s; conversion to mm happens at the
edges (command line, recording).

- :func:`fit_percent` — the NRMSE fit of MATLAB's ``compare`` (the paper's
  Table I "fit parameter").
- :func:`rms_error`, :func:`max_abs_error` — per-axis tracking errors.
- :func:`contour_error_circle`, :func:`contour_error_polyline`,
  :func:`contour_error` — the exact distance from the actual position to the
  reference *geometry* (not to the reference point at the same instant).
- :func:`fit_circle`, :func:`circle_metrics` — ISO 230-4 style circular test:
  radial deviation about the nominal circle and circular deviation G about the
  least-squares centre.
- :func:`step_metrics` — rise time, settling time, overshoot.
- :func:`reversal_spikes` — the quadrant-crossing spikes of a circle, which
  friction (stick-slip at an axis reversal) produces.
- :func:`path_metrics` — all of the above that apply to a path, as a dict of
  plain floats for JSON.
"""

from twin.metrics.circle import (
    QUADRANT_ANGLES_DEG,
    circle_metrics,
    fit_circle,
    reversal_spikes,
)
from twin.metrics.contour import (
    contour_error,
    contour_error_circle,
    contour_error_polyline,
)
from twin.metrics.path import path_metrics
from twin.metrics.step import step_metrics
from twin.metrics.tracking import fit_percent, max_abs_error, rms_error

__all__ = [
    "QUADRANT_ANGLES_DEG",
    "circle_metrics",
    "contour_error",
    "contour_error_circle",
    "contour_error_polyline",
    "fit_circle",
    "fit_percent",
    "max_abs_error",
    "path_metrics",
    "reversal_spikes",
    "rms_error",
    "step_metrics",
]
