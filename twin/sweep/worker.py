"""A sweep point's machine and its run: the worker function and what it needs.

row = run_point(ctx, point)

:func:`run_point` is module-level, so a process pool or a Dask worker can
unpickle it by reference; :class:`SweepContext` is what every worker needs
(the base machine, the designs made once in the parent, the sweep id), small
and picklable. A row holds the point's parameters (friction in N at the
carriage *and* in N·m at the motor) and the closed-loop metrics
(:data:`COLUMNS`).

The controllers are designed from the design model (the paper's, or an
identified one), never from the point's friction: friction is a disturbance
the feedback does not know. Only the optional Coulomb feed-forward
(``friction_comp``) uses the point's friction, as a friction model identified
on the machine would: amplitude = mean Coulomb torque of the two directions
over the torque per volt, ``u_ff = ff · tanh(ω_ref / ff_smooth_rad_s)``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from controllers.states import AXES
from twin.engine.ids import study_id
from twin.engine.run import describe_error
from twin.engine.table import BOOL as _B
from twin.engine.table import FLOAT as _F
from twin.engine.table import INT as _I
from twin.engine.table import STRING as _S
from twin.gcode.program import is_sweep_program, sweep_program_files, sweep_program_path
from twin.loop.registry import Design, friction_ff_v
from twin.machine.machine import LinearModel
from twin.metrics import path_metrics
from twin.paths.spec import build_path
from twin.sweep.spec import FRICTION_KEYS, SweepPoint, SweepSpec

FORMAT_VERSION = 2
"""Version of a row's layout, part of every sweep id (not the store's schema version)."""

# ------------------------------------------------------------------ table columns

COLUMNS: tuple[tuple[str, str], ...] = (
    ("sweep_id", _S), ("point_id", _S), ("index", _I),
    ("controller", _S), ("path", _S), ("size_mm", _F), ("feed_mm_s", _F), ("accel_mm_s2", _F),
    ("friction_comp", _B), ("seed", _I),
    *((f"{ax}_{k}", _F) for ax in AXES for k in FRICTION_KEYS),
    *((f"{ax}_{k}", _F) for ax in AXES for k in ("coulomb_n_m", "coulomb_neg_n_m", "static_n_m", "viscous_n_m_s_rad")),
    ("ff_x_v", _F), ("ff_y_v", _F),
    ("fit_x_percent", _F), ("fit_y_percent", _F),
    ("rms_error_x_mm", _F), ("rms_error_y_mm", _F),
    ("max_tracking_error_mm", _F), ("max_contour_error_mm", _F), ("rms_contour_error_mm", _F),
    ("follows", _B), ("circular_deviation_um", _F),
    ("reversal_spike_max_um", _F), ("reversal_spike_at_speed_um", _F),
    ("reversal_spike_0_um", _F), ("reversal_spike_90_um", _F),
    ("reversal_spike_180_um", _F), ("reversal_spike_270_um", _F),
    ("max_command_v", _F), ("saturated_fraction", _F), ("duration_s", _F),
    ("error", _S), ("wall_s", _F),
)
"""The table's columns and types, in order. ``wall_s`` (the run's wall-clock
time) is the only column that is not reproducible; ``error`` is empty unless
the run failed (e.g. diverged), in which case the metrics are empty.
``follows`` is the run's follow check (:func:`twin.metrics.progress.follow_check`:
progress along the path and the windowed contour error; empty for a step):
a row that does not follow has contour figures that flatter it.

Circle spikes (:func:`twin.metrics.reversal_spikes`, µm): one per quadrant
crossing, their maximum ``reversal_spike_max_um``, and
``reversal_spike_at_speed_um``, the maximum over the crossings passed at
speed. The crossing at the start angle is left out of the latter: its window
holds the break-away from rest, not an axis reversal at feed."""
COLUMN_NAMES = tuple(c for c, _ in COLUMNS)
NON_DETERMINISTIC = ("wall_s",)


# ------------------------------------------------------------------ a point's machine


def apply_friction(params, friction: Iterable[tuple[str, float]]):
    """The base machine with a point's friction values (see the module notes for the rules).

    p = apply_friction(GantryParams(), [("coulomb_n", 5.0), ("x.viscous_n_s_m", 0.0)])
    """
    changes: dict[str, dict[str, Any]] = {ax: {} for ax in AXES}
    for dim, value in friction:
        axes, key = ((dim.split(".", 1)[0],), dim.split(".", 1)[1]) if "." in dim else (AXES, dim)
        for ax in axes:
            changes[ax][key] = float(value)
    for ax in AXES:
        if "coulomb_n" in changes[ax] and "coulomb_neg_n" not in changes[ax]:
            changes[ax]["coulomb_neg_n"] = None
    out = params
    for ax in AXES:
        if changes[ax]:
            out = out.replace_axis(ax, **changes[ax])
    return out


def friction_at_motor(params) -> dict[str, dict[str, float]]:
    """The friction of each axis at the carriage (N, N s/m, m/s) and at the motor (N·m, N·m·s/rad).

    Returns
    -------
    dict
        ``{axis: {coulomb_n, coulomb_neg_n, static_n, stribeck_velocity_m_s,
        viscous_n_s_m, coulomb_n_m, coulomb_neg_n_m, static_n_m, viscous_n_m_s_rad}}``;
        a force F at the carriage is a torque F·lead/(2π) at the motor, a viscous
        coefficient c a coefficient c·(lead/(2π))² (ideal screw, no losses).
    """
    d = params.derived()
    out = {}
    for ax in AXES:
        a, dd = params.axis(ax), getattr(d, ax)
        r = a.m_per_rad
        out[ax] = {
            "coulomb_n": a.coulomb_n, "coulomb_neg_n": a.coulomb_negative_n, "static_n": a.breakaway_n,
            "stribeck_velocity_m_s": a.stribeck_velocity_m_s, "viscous_n_s_m": a.viscous_n_s_m,
            "coulomb_n_m": dd.coulomb_n_m, "coulomb_neg_n_m": a.coulomb_negative_n * r,
            "static_n_m": a.breakaway_n * r, "viscous_n_m_s_rad": dd.viscous_n_m_s_rad,
        }
    return out


# ------------------------------------------------------------------ the worker


@dataclass(frozen=True)
class SweepContext:
    """What every worker needs: small and picklable (a few kB).

    Attributes
    ----------
    sweep_id : str
        Identity of the sweep (spec, machine and design model).
    params : GantryParams
        The base machine (the parameter file); each point replaces its friction.
    designs : twin.loop.registry.Design
        The controllers' designs (and the baseline, tuned), made once in the parent process.
    """

    sweep_id: str
    params: Any
    designs: Any


_PATHS: dict[tuple, Any] = {}


def build_named_path(params, kind: str, size_mm: float, feed_mm_s: float, accel_mm_s2: float):
    """A named path, or a part program's planned reference (``gcode:<planner>:<file>``; size and feed are the program's).

    The one place a study's path name becomes a :class:`~twin.paths.Reference` (sweeps and sensitivity studies).
    """

    if is_sweep_program(kind):
        return sweep_program_path(kind, params, accel_mm_s2)
    return build_path(params, kind, size_mm, feed_mm_s, accel_mm_s2)


def _path_for(ctx: SweepContext, point: SweepPoint):
    # Paths depend on the base machine's travel and servo period only (not on friction): cached per process.
    key = (ctx.sweep_id, point.path, point.size_mm, point.feed_mm_s, point.accel_mm_s2)
    path = _PATHS.get(key)
    if path is None:
        if len(_PATHS) > 64:
            _PATHS.clear()
        path = _PATHS[key] = build_named_path(ctx.params, point.path, point.size_mm, point.feed_mm_s,
                                              point.accel_mm_s2)
    return path


def _start_angle_deg(path) -> float:
    d = np.asarray(path.start_xy_m, float) - np.asarray(path.center_xy_m, float)
    return math.degrees(math.atan2(d[1], d[0])) % 360.0


def reversal_spikes_um(path, spikes) -> tuple[dict[float, float | None], float | None]:
    """A circle's reversal spikes in µm: per crossing angle, and the largest over the crossings passed at speed.

    per_angle, at_speed = reversal_spikes_um(path, twin.metrics.reversal_spikes(path, xy))

    The crossing at the start angle is left out of ``at_speed``: its window
    holds the break-away from rest, not an axis reversal at feed.
    """
    start = _start_angle_deg(path)
    per_angle: dict[float, float | None] = {}
    at_speed = []
    for ang, s in zip(spikes["angles_deg"], spikes["spikes_m"]):
        per_angle[ang] = None if s is None else s * 1e6
        if s is not None and abs((ang - start + 180.0) % 360.0 - 180.0) > 1.0:
            at_speed.append(s * 1e6)
    return per_angle, (max(at_speed) if at_speed else None)


def _f(v) -> float | None:
    return None if v is None else float(v)


def _point_row(ctx: SweepContext, point: SweepPoint) -> tuple[dict[str, Any], Any, tuple[float, float]]:
    """A point's row without metrics, its machine and its feed-forward amplitudes (V)."""

    params = apply_friction(ctx.params, point.friction)
    ff = friction_ff_v(params) if point.friction_comp else (0.0, 0.0)
    row: dict[str, Any] = dict.fromkeys(COLUMN_NAMES)
    row.update(
        sweep_id=ctx.sweep_id, point_id=point.point_id, index=point.index, controller=point.controller,
        path=point.path, size_mm=point.size_mm, feed_mm_s=point.feed_mm_s, accel_mm_s2=point.accel_mm_s2,
        friction_comp=point.friction_comp, seed=point.seed, ff_x_v=ff[0], ff_y_v=ff[1],
    )
    for ax, vals in friction_at_motor(params).items():
        for k, v in vals.items():
            row[f"{ax}_{k}"] = float(v)
    return row, params, ff


def run_point(ctx: SweepContext, point: SweepPoint) -> dict[str, Any]:
    """Run one grid point on the twin; return its table row (plain floats, str, bool, None).

    row = run_point(ctx, point)

    Any exception during the run — one of :data:`~twin.errors.USER_ERRORS`
    (the simulation diverged, a controller refused its gains), or another,
    e.g. an ``OverflowError`` from absurd parameters — is recorded in the row's ``error`` column with empty
    metrics; the sweep goes on.
    """
    from twin.loop.closedloop import run_closed_loop

    t0 = time.perf_counter()
    try:
        row, params, ff = _point_row(ctx, point)
    except Exception as exc:  # noqa: BLE001 - one point's failure is its row, never the sweep's end
        return failed_row(ctx, point, describe_error(exc), wall_s=time.perf_counter() - t0)
    try:
        path = _path_for(ctx, point)
        ctrl = ctx.designs.controller(point.controller).runtime(params, friction_ff_v=ff,
                                                                 ff_smooth_rad_s=point.ff_smooth_rad_s)
        traj = run_closed_loop(params, ctrl, path, name=point.controller, seed=point.seed)
        m = path_metrics(path, traj.xy_m)
    except Exception as exc:  # noqa: BLE001 - as above
        row["error"] = describe_error(exc)
        row["wall_s"] = time.perf_counter() - t0
        return row
    row.update(
        fit_x_percent=_f(m["fit_percent"]["x"]), fit_y_percent=_f(m["fit_percent"]["y"]),
        rms_error_x_mm=m["rms_error_m"]["x"] * 1e3, rms_error_y_mm=m["rms_error_m"]["y"] * 1e3,
        max_tracking_error_mm=m["max_tracking_error_m"] * 1e3,
        max_contour_error_mm=m["max_contour_error_m"] * 1e3,
        rms_contour_error_mm=m["rms_contour_error_m"] * 1e3,
        max_command_v=float(np.max(np.abs(traj.u_v))), saturated_fraction=traj.saturated_fraction,
        duration_s=path.duration_s, follows=m.get("follows"),
    )
    if m.get("circle") is not None:
        row["circular_deviation_um"] = m["circle"]["circular_deviation_m"] * 1e6
    spikes = m.get("reversal_spikes")
    if spikes is not None:
        row["reversal_spike_max_um"] = None if spikes["max_spike_m"] is None else spikes["max_spike_m"] * 1e6
        per_angle, at_speed = reversal_spikes_um(path, spikes)
        for ang, s in per_angle.items():
            row[f"reversal_spike_{ang:g}_um"] = s
        row["reversal_spike_at_speed_um"] = at_speed
    row["wall_s"] = time.perf_counter() - t0
    return row


def _model_digest(designs) -> dict[str, Any]:
    ds = designs.designs
    return {"source": designs.model_source, **{k: np.asarray(getattr(ds, k), float).tolist() for k in ("A", "B", "C")}}


def sweep_id_for(spec: SweepSpec, params, designs) -> str:
    """16 hex digits identifying a sweep: its grid, the base machine, the design model, the table's columns, the
    content of its part programs and the twin's version (:func:`twin.engine.ids.study_id`)."""

    return study_id({"version": FORMAT_VERSION, "columns": COLUMN_NAMES, "spec": spec.to_dict(),
                     "model": _model_digest(designs)}, params=params, files=sweep_program_files(spec.path))


def prepare_designs(params, controllers: Sequence[str], A=None, B=None, C=None, *, model_source: str = "paper",
                    seed: int = 0):
    """The designs the sweep's controllers need (the baseline search only if ``servo-baseline`` is in).

    The baseline is tuned here, in the parent process, so that every worker gets the same gains.
    """

    model = None if A is None else LinearModel(np.asarray(A), np.asarray(B), np.asarray(C), np.zeros((2, 2)), model_source)
    design = Design.of(model, params, model_source=model_source, seed=seed)
    if "servo-baseline" in controllers:
        _ = design.baseline
    return design


def prepare_context(spec: SweepSpec, params, designs) -> SweepContext:
    """Check every point's machine and path before any work; return the workers' context."""
    for kind in spec.path:
        for size in spec.size_mm:
            build_named_path(params, kind, size, spec.feed_mm_s, spec.accel_mm_s2)
    seen: set[tuple] = set()
    for p in spec.points():  # every friction combination must give a valid machine
        if p.friction not in seen:
            seen.add(p.friction)
            apply_friction(params, p.friction)
    return SweepContext(sweep_id=sweep_id_for(spec, params, designs), params=params, designs=designs)


def failed_row(ctx: SweepContext, point: SweepPoint, error: str, *, wall_s: float = 0.0) -> dict[str, Any]:
    """The row of a point that did not run: its parameters (as far as they can be computed) and ``error``."""
    try:
        row, _, _ = _point_row(ctx, point)
    except Exception:  # noqa: BLE001 - the point's machine itself fails: the row names the point only
        row = dict.fromkeys(COLUMN_NAMES)
        row.update(sweep_id=ctx.sweep_id, point_id=point.point_id, index=point.index,
                   **{k: getattr(point, k, None) for k in ("controller", "path", "size_mm", "feed_mm_s",
                                                             "accel_mm_s2", "friction_comp", "seed")})
    row["error"] = error
    row["wall_s"] = wall_s
    return row
