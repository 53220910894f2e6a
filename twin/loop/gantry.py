"""The 3-D gantry of a run recording: base, X carriage, the Y carriage riding on it, the tool, and their traces.

Part of a run's recording (:mod:`twin.loop.recording`, the only place that calls it); sizes in mm.
"""

from __future__ import annotations

import math

import numpy as np

from twin.loop.closedloop import Trajectory
from twin.machine.params import GantryParams
from twin.recording.core import (
    M_TO_MM,
    REFERENCE_COLOR,
    rr,  # Rerun imported on first use
)

# The 3-D machine, mm: slab heights and carriage footprints (illustrative,
# not from the paper; the travel comes from the parameters).
_BASE_H_MM = 20.0
_X_CARRIAGE_W_MM = 60.0
_X_CARRIAGE_H_MM = 15.0
_Y_CARRIAGE_W_MM = 70.0
_Y_CARRIAGE_H_MM = 15.0
_TOOL_W_MM = 12.0
_TOOL_H_MM = 45.0
_GANTRY_GAP_MM = 80.0
_BASE_COLOR = (70, 76, 88)
_X_CARRIAGE_COLOR = (120, 135, 160)
_Y_CARRIAGE_COLOR = (175, 185, 200)


def travel_mm(params: GantryParams) -> np.ndarray:
    return np.array(
        [
            [params.x.travel_min_m, params.x.travel_max_m],
            [params.y.travel_min_m, params.y.travel_max_m],
        ]
    ) * M_TO_MM


def gantry_layout(travel_mm: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the machines of ``n`` runs stand (a near-square grid), and the camera.

    Returns the (n, 3) offsets of each machine and the camera's position and
    target, mm.
    """
    size = np.array(
        [travel_mm[0, 1] - travel_mm[0, 0] + 2 * _X_CARRIAGE_W_MM, travel_mm[1, 1] - travel_mm[1, 0] + 2 * _Y_CARRIAGE_W_MM]
    )
    pitch = size + _GANTRY_GAP_MM
    cols = max(1, math.ceil(math.sqrt(n)))
    idx = np.arange(n)
    offsets = np.column_stack([(idx % cols) * pitch[0], -(idx // cols) * pitch[1], np.zeros(n)])
    centre_xy = travel_mm.mean(axis=1)
    lo = offsets[:, :2].min(axis=0) + centre_xy - size / 2
    hi = offsets[:, :2].max(axis=0) + centre_xy + size / 2
    target = np.array([*(lo + hi) / 2, 0.0])
    extent = float(np.max(hi - lo))
    direction = np.array([0.2, -1.0, 0.9])
    eye = target + 1.2 * extent * direction / np.linalg.norm(direction)
    return offsets, eye, target


def log_gantry(rec, part, time, traj: Trajectory, name, color, travel_mm, offset_mm) -> None:
    """One machine: base, X carriage (moves in x), Y carriage riding on it, tool."""
    root = f"gantry/{part}"
    (x0, x1), (y0, y1) = travel_mm
    n = traj.n_samples
    xy_mm = traj.xy_m * M_TO_MM
    rec.log(root, rr.Transform3D(translation=[float(v) for v in offset_mm]), static=True)
    rec.log(
        f"{root}/base",
        rr.Boxes3D(
            centers=[[(x0 + x1) / 2, (y0 + y1) / 2, -_BASE_H_MM / 2]],
            sizes=[[x1 - x0 + 2 * _X_CARRIAGE_W_MM, y1 - y0 + 2 * _Y_CARRIAGE_W_MM, _BASE_H_MM]],
            colors=[_BASE_COLOR],
            fill_mode="solid",
            labels=[name],
            show_labels=True,
        ),
        static=True,
    )
    xc = f"{root}/x_carriage"
    rec.log(
        xc,
        rr.Boxes3D(
            centers=[[0.0, (y0 + y1) / 2, _X_CARRIAGE_H_MM / 2]],
            sizes=[[_X_CARRIAGE_W_MM, y1 - y0 + 2 * _Y_CARRIAGE_W_MM, _X_CARRIAGE_H_MM]],
            colors=[_X_CARRIAGE_COLOR],
            fill_mode="solid",
        ),
        static=True,
    )
    zeros = np.zeros(n)
    rec.send_columns(
        xc, indexes=[time], columns=rr.Transform3D.columns(translation=np.column_stack([xy_mm[:, 0], zeros, zeros]))
    )
    yc = f"{xc}/y_carriage"
    rec.log(
        yc,
        rr.Boxes3D(
            centers=[[0.0, 0.0, _X_CARRIAGE_H_MM + _Y_CARRIAGE_H_MM / 2]],
            sizes=[[_Y_CARRIAGE_W_MM, _Y_CARRIAGE_W_MM, _Y_CARRIAGE_H_MM]],
            colors=[_Y_CARRIAGE_COLOR],
            fill_mode="solid",
        ),
        static=True,
    )
    rec.send_columns(
        yc, indexes=[time], columns=rr.Transform3D.columns(translation=np.column_stack([zeros, xy_mm[:, 1], zeros]))
    )
    rec.log(
        f"{yc}/tool",
        rr.Boxes3D(
            centers=[[0.0, 0.0, _X_CARRIAGE_H_MM + _Y_CARRIAGE_H_MM + _TOOL_H_MM / 2]],
            sizes=[[_TOOL_W_MM, _TOOL_W_MM, _TOOL_H_MM]],
            colors=[color],
            fill_mode="solid",
        ),
        static=True,
    )
    z = np.full((n, 1), 0.5)
    rec.log(
        f"{root}/trace_reference",
        rr.LineStrips3D([np.hstack([traj.ref_xy_m * M_TO_MM, z])], colors=[REFERENCE_COLOR], radii=[-1.0]),
        static=True,
    )
    rec.log(f"{root}/trace", rr.LineStrips3D([np.hstack([xy_mm, z])], colors=[color], radii=[-1.5]), static=True)
