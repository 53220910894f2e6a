"""The twin against a measured log: the twin run on the log's own reference with the machine's controller, side by side.

cmp = compare(machine, controller, log, align=True)
cmp.tracking_error_fit_percent          # XY, %: how well the twin's tracking error follows the measured one
cmp.to_dict(); print(cmp.text())

What is compared, per axis and on the log's own time grid:

- **positions**: the measured ones against the twin's. By default the twin's
  *feedback* (its encoder or scale reading at the nominal lead, quantised and
  noisy), which is what a machine's controller logs; ``position="tool"``
  compares the twin's tool position instead (a log from an external sensor).
- **tracking errors** (position minus the logged reference): the number that
  matters. Positions fit 99.9 % almost by themselves, since both follow the
  same reference; the tracking error is what the dynamics, friction and the
  controller make of it. Its fit is MATLAB's NRMSE fit of the twin's error
  to the measured error (:func:`twin.metrics.fit_percent`).
- RMS and largest tracking errors of each, and the **contour errors** of
  each against the path the reference traces (within
  :data:`twin.paths.geometry.CONTOUR_WINDOW_M` of where the reference is), and
  where measured and twin differ most (time in the log's clock, the
  reference's position and arc length there).

**Time alignment** (``align=True``): a log's position channel may be late or
early against its reference channel (a logger sampling one before the other,
a transport delay). The offset ``tau`` within ``max_offset_s`` is the peak of
the cross-correlation of the measured positions with the twin's (both axes),
found as the least mean squared difference, on whole samples and then to a
fraction of one (:func:`align_offset`). It is a diagnosis, never part of a
reported fit: the fits are of the data as logged, and the fit with the
measured positions read at ``t + tau`` is reported beside them as
``aligned_tracking_error_fit_percent``. A positive ``time_offset_s`` means the
measured positions lag the twin's. Alignment absorbs whatever of the mismatch
looks like a delay: a computation delay the twin lacks (calibrate the
machine's ``command_delay_s`` instead) and, since a delay ``tau`` shifts a
position by ``tau v``, any error of the twin proportional to the speed; read
a large offset as a finding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin.errors import (
    FLAG,
    SEED,
    DataError,
    Kind,
    TwinError,
    accepts,
    arg,
    choice,
    instance,
    number,
    optional,
    sequence,
)
from twin.io import check_output_path
from twin.loop.results import XY, EdgeResult
from twin.machine.machine import MACHINE
from twin.measured.controller_file import CONTROLLER, resolve_controller
from twin.measured.logs import MeasuredLog, twin_positions
from twin.measured.plots import plot_comparison
from twin.metrics import fit_percent
from twin.paths.geometry import CONTOUR_WINDOW_M, contour_error

__all__ = ["DEFAULT_MAX_OFFSET_S", "Difference", "Comparison", "align_offset", "compare", "tracking_error_fit"]

DEFAULT_MAX_OFFSET_S = 0.05
"""Widest time offset the alignment searches, s (either way)."""


def _fit(reference: np.ndarray, actual: np.ndarray) -> float | None:
    """Fit % of ``actual`` to ``reference``; None where the reference is constant (an axis at rest)."""

    try:
        return float(fit_percent(reference, actual))
    except TwinError:
        return None


def tracking_error_fit(measured_error_m: np.ndarray, twin_error_m: np.ndarray) -> XY:
    """The fit % of the twin's tracking error to the measured one, per axis (None for an axis whose error is constant)."""
    return XY(_fit(measured_error_m[:, 0], twin_error_m[:, 0]), _fit(measured_error_m[:, 1], twin_error_m[:, 1]))


def align_offset(t_s: np.ndarray, measured_m: np.ndarray, twin_m: np.ndarray, *,
                 max_offset_s: float = DEFAULT_MAX_OFFSET_S) -> float:
    """The time offset of the measured positions against the twin's, s (positive: measured late).

    tau = align_offset(t_s, measured_m, twin_m, max_offset_s=0.05)

    The ``tau`` within ``±max_offset_s`` that maximises the cross-correlation
    of the measured positions read at ``t + tau`` with the twin's, both axes
    together: the one that minimises their mean squared difference over the
    rows they share. Whole samples first (every lag), then a fraction of a
    sample around the best (bounded scalar search, linear interpolation
    between rows).
    """
    from scipy.optimize import minimize_scalar

    T = float(np.median(np.diff(t_s)))
    n = t_s.size
    K = max(1, int(round(max_offset_s / T)))
    if n < 2 * K + 4:
        raise DataError(f"the log is too short ({n} rows) to search a time offset of ±{max_offset_s:g} s; "
                        f"expected more than {2 * K + 4} rows (or a smaller largest offset)")
    if not np.any(np.ptp(measured_m, axis=0) > 0.0):
        raise DataError(f"the log does not move: no time offset can be found (drop {arg('align=True', '--align')})")
    # Mean squared difference for every whole lag L: measured[k + L] against twin[k] where both exist.
    cost = np.empty(2 * K + 1)
    for j, L in enumerate(range(-K, K + 1)):
        a = measured_m[max(L, 0):n + min(L, 0)]
        b = twin_m[max(-L, 0):n - max(L, 0)]
        cost[j] = float(np.mean((a - b) ** 2))
    k0 = int(np.argmin(cost)) - K

    def mismatch(tau: float) -> float:
        tt = t_s + tau
        ok = (tt >= t_s[0]) & (tt <= t_s[-1])
        m = np.column_stack([np.interp(tt[ok], t_s, measured_m[:, i]) for i in range(2)])
        return float(np.mean((m - twin_m[ok]) ** 2))

    res = minimize_scalar(mismatch, bounds=((k0 - 1) * T, (k0 + 1) * T), method="bounded",
                          options={"xatol": 1e-4 * T})
    return float(res.x)


@dataclass(frozen=True)
class Difference:
    """Where measured and twin differ most: one sample of the comparison.

    Attributes
    ----------
    time_s : float
        The log's own time stamp, s.
    reference_xy_m : (2,) tuple
        Where the reference is then, m.
    s_m : float
        Arc length of the reference along its path then, m.
    measured_m, twin_m : float
        The measured and the twin's value (a tracking error per axis, or a contour error), m.
    """

    time_s: float
    reference_xy_m: tuple
    s_m: float
    measured_m: float
    twin_m: float

    @property
    def difference_m(self) -> float:
        """Twin minus measured, m."""
        return self.twin_m - self.measured_m

    def to_dict(self) -> dict[str, Any]:
        return {"time_s": self.time_s, "reference_mm": [v * 1e3 for v in self.reference_xy_m], "s_mm": self.s_m * 1e3,
                "measured_mm": self.measured_m * 1e3, "twin_mm": self.twin_m * 1e3,
                "difference_mm": self.difference_m * 1e3}


@dataclass(frozen=True)
class Pair:
    """A value of the measured machine and of the twin."""

    measured: Any
    twin: Any

    def to_dict(self, scale: float = 1.0) -> dict[str, Any]:
        def edge(v):
            if isinstance(v, XY):
                return v.scaled(scale).as_dict()
            return None if v is None else v * scale
        return {"measured": edge(self.measured), "twin": edge(self.twin)}


def _xy_stat(f, e: np.ndarray) -> XY:
    return XY(float(f(e[:, 0])), float(f(e[:, 1])))


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v * v)))


def _maxabs(v: np.ndarray) -> float:
    return float(np.max(np.abs(v)))


@dataclass(frozen=True, eq=False)
class Comparison(EdgeResult):
    """The twin and a measured log, compared on the log's own grid (SI; ``to_dict()`` in mm at the edge).

    Attributes
    ----------
    t_s : (M,) ndarray
        The compared rows' times, the log's own clock, s.
    rows : (M,) ndarray of int
        Which rows of the log they are.
    reference_xy_m, measured_xy_m, twin_xy_m : (M, 2) ndarray
        The logged reference, the measured positions and the twin's, m.
    measured_contour_m, twin_contour_m : (M,) ndarray
        Contour errors against the reference's path, m.
    reference_s_m : (M,) ndarray
        Arc length of the reference along its path, m.
    time_offset_s : float
        The offset alignment found (0 without it), s; applied to no reported fit.
    aligned : bool
    fit_percent, tracking_error_fit_percent : XY
        Fit % of the twin's positions (tracking errors) to the measured ones.
    aligned_tracking_error_fit_percent : XY or None
        The tracking-error fit with the measured positions shifted by ``time_offset_s`` (alignment only).
    rms_tracking_error_m, max_tracking_error_m : Pair of XY
    rms_contour_error_m, max_contour_error_m : Pair of float
    largest_difference : dict of {"x", "y", "contour"} -> Difference
    controller, position : str
    window_s : (float, float)
        The compared span of the log's clock, s.
    run : twin.loop.run.RunResult
        The twin's run (on the servo grid).
    log : MeasuredLog
    """

    t_s: np.ndarray = field(repr=False)
    rows: np.ndarray = field(repr=False)
    reference_xy_m: np.ndarray = field(repr=False)
    measured_xy_m: np.ndarray = field(repr=False)
    twin_xy_m: np.ndarray = field(repr=False)
    measured_contour_m: np.ndarray = field(repr=False)
    twin_contour_m: np.ndarray = field(repr=False)
    reference_s_m: np.ndarray = field(repr=False)
    time_offset_s: float
    aligned: bool
    fit_percent: XY
    tracking_error_fit_percent: XY
    aligned_tracking_error_fit_percent: XY | None
    rms_tracking_error_m: Pair
    max_tracking_error_m: Pair
    rms_contour_error_m: Pair
    max_contour_error_m: Pair
    largest_difference: dict
    controller: str
    position: str
    window_s: tuple
    run: Any = field(repr=False)
    log: MeasuredLog = field(repr=False)

    @property
    def measured_error_m(self) -> np.ndarray:
        """(M, 2) measured tracking error, m."""
        return self.measured_xy_m - self.reference_xy_m

    @property
    def twin_error_m(self) -> np.ndarray:
        """(M, 2) the twin's tracking error, m."""
        return self.twin_xy_m - self.reference_xy_m

    @property
    def warning(self) -> str | None:
        return self.run.warning

    def to_dict(self) -> dict[str, Any]:
        """The ``twin compare --json`` keys (mm at the edge; docs/measured-machine.md, section 4)."""
        out = {
            "log": self.log.source,
            "controller": self.controller,
            "position": self.position,
            "samples": int(self.t_s.size),
            "window_s": [float(self.window_s[0]), float(self.window_s[1])],
            "fit_percent": self.fit_percent.as_dict(),
            "tracking_error_fit_percent": self.tracking_error_fit_percent.as_dict(),
            "aligned_tracking_error_fit_percent": (None if self.aligned_tracking_error_fit_percent is None
                                                   else self.aligned_tracking_error_fit_percent.as_dict()),
            "rms_tracking_error_mm": self.rms_tracking_error_m.to_dict(1e3),
            "max_tracking_error_mm": self.max_tracking_error_m.to_dict(1e3),
            "rms_contour_error_mm": self.rms_contour_error_m.to_dict(1e3),
            "max_contour_error_mm": self.max_contour_error_m.to_dict(1e3),
            "time_offset_s": self.time_offset_s,
            "aligned": self.aligned,
            "largest_difference": {k: v.to_dict() for k, v in self.largest_difference.items()},
            "stability": self.run.stability.to_dict(),
        }
        if self.warning is not None:
            out["warning"] = self.warning
        return out

    def text(self) -> str:
        """The comparison in a few lines for the terminal."""
        def pct(v):
            return "n/a" if v is None else f"{v:.2f} %"

        rms_m, rms_t = (p.scaled(1e6) for p in (self.rms_tracking_error_m.measured, self.rms_tracking_error_m.twin))
        mx_m, mx_t = (p.scaled(1e6) for p in (self.max_tracking_error_m.measured, self.max_tracking_error_m.twin))
        lines = [
            f"{self.controller} on the reference of {self.log.source}: {self.t_s.size} rows, "
            f"{self.window_s[0]:g} to {self.window_s[1]:g} s"
            + (f"; aligned by {self.time_offset_s * 1e3:+.4g} ms for the plot (tracking-error fit X "
               f"{pct(self.aligned_tracking_error_fit_percent.x)}, Y {pct(self.aligned_tracking_error_fit_percent.y)} "
               f"aligned)" if self.aligned else ""),
            f"tracking-error fit X {pct(self.tracking_error_fit_percent.x)}, Y {pct(self.tracking_error_fit_percent.y)}; "
            f"position fit X {pct(self.fit_percent.x)}, Y {pct(self.fit_percent.y)}",
            f"RMS tracking error X {rms_m.x:.2f} (measured) / {rms_t.x:.2f} (twin) um, "
            f"Y {rms_m.y:.2f} / {rms_t.y:.2f} um; max X {mx_m.x:.2f} / {mx_t.x:.2f} um, Y {mx_m.y:.2f} / {mx_t.y:.2f} um",
            f"contour error RMS {self.rms_contour_error_m.measured * 1e6:.2f} / {self.rms_contour_error_m.twin * 1e6:.2f} um, "
            f"max {self.max_contour_error_m.measured * 1e6:.2f} / {self.max_contour_error_m.twin * 1e6:.2f} um",
        ]
        for key, label in (("x", "X tracking error"), ("y", "Y tracking error"), ("contour", "contour error")):
            d = self.largest_difference[key]
            lines.append(f"largest {label} difference {d.difference_m * 1e6:+.2f} um at t = {d.time_s:.4f} s "
                         f"(reference at ({d.reference_xy_m[0] * 1e3:.3f}, {d.reference_xy_m[1] * 1e3:.3f}) mm, "
                         f"{d.s_m * 1e3:.2f} mm along the path)")
        return "\n".join(lines + ([self.warning] if self.warning else []))

    def table_rows(self) -> list[dict[str, Any]]:
        """One row per compared log row: time, reference, measured and twin positions (mm), their errors (um)."""
        em, et = self.measured_error_m * 1e6, self.twin_error_m * 1e6
        return [{"t_s": float(t), "ref_x_mm": float(r[0] * 1e3), "ref_y_mm": float(r[1] * 1e3),
                 "measured_x_mm": float(m[0] * 1e3), "measured_y_mm": float(m[1] * 1e3), "twin_x_mm": float(w[0] * 1e3),
                 "twin_y_mm": float(w[1] * 1e3), "measured_error_x_um": float(a[0]), "measured_error_y_um": float(a[1]),
                 "twin_error_x_um": float(b[0]), "twin_error_y_um": float(b[1])}
                for t, r, m, w, a, b in zip(self.t_s, self.reference_xy_m, self.measured_xy_m, self.twin_xy_m, em, et)]

    def save_rrd(self, path: str | Path, *, force: bool = False) -> Path:
        """A Rerun recording of measured and twin overlaid (:mod:`twin.measured.recording`)."""
        from twin.measured.recording import write_comparison_recording

        out = check_output_path(path, force=force, what="recording")
        return write_comparison_recording(out, self, title=f"{self.controller}: twin vs {Path(self.log.source).name}")

    def save_png(self, path: str | Path, *, force: bool = False) -> Path:
        """A PNG of the tracking and contour errors, measured and twin (:func:`twin.measured.plots.plot_comparison`)."""

        out = check_output_path(path, force=force, what="plot")
        return plot_comparison(self, out)


def _scored(fit: XY, log: MeasuredLog) -> XY:
    """A fit of the axes the log holds (a table of one axis has no Y to score)."""
    return fit if "y" in log.axes else XY(fit.x, None)


def _measured_at(log: MeasuredLog, time_offset_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The measured positions read at ``t + time_offset_s`` (linear between rows), and which rows stay inside the log."""
    if time_offset_s == 0.0:
        return np.array(log.xy_m), np.ones(log.n_samples, dtype=bool)
    tt = log.t_s + time_offset_s
    valid = (tt >= 0.0) & (tt <= log.t_s[-1])
    return np.column_stack([np.interp(tt, log.t_s, log.xy_m[:, i]) for i in range(2)]), valid


def _largest(diff: np.ndarray, t: np.ndarray, ref: np.ndarray, s: np.ndarray, meas: np.ndarray,
             tw: np.ndarray) -> Difference:
    k = int(np.argmax(np.abs(diff)))
    return Difference(time_s=float(t[k]), reference_xy_m=(float(ref[k, 0]), float(ref[k, 1])), s_m=float(s[k]),
                      measured_m=float(meas[k]), twin_m=float(tw[k]))


@accepts(machine=MACHINE, controller=CONTROLLER, log=instance(MeasuredLog, what="a MeasuredLog (twin.read_log(path) reads one)"),
         align=FLAG, max_offset_s=number(positive=True, unit="s"), window_s=optional(sequence(number(unit="s"), n=2, what="a window (T0, T1) in s")),
         position=choice("feedback", "tool"), seed=SEED, allow_unstable=FLAG,
         twin=optional(Kind("a twin.Twin", lambda v: hasattr(v, "tick") and hasattr(v, "reset"))))
def compare(machine, controller, log: MeasuredLog, *, align: bool = False, max_offset_s: float = DEFAULT_MAX_OFFSET_S,
            window_s: tuple[float, float] | None = None, position: str = "feedback", seed: int = 0,
            allow_unstable: bool = False, twin=None, max_sim_hours: float | None = None) -> Comparison:
    """Run the twin on ``log``'s reference with ``controller`` and compare it with the log (module docstring).

    cmp = compare(machine, controller, log, align=False, window_s=None, position="feedback", seed=0)

    Parameters
    ----------
    machine : twin.Machine
        The machine (its servo period must be the controller's).
    controller : twin.loop.registry.Controller, twin.measured.ControllerFile, str or path
        The machine's controller: a controller file (or its path), or a name
        (one of the twin's, designed from the machine's own model).
    log : MeasuredLog
        With measured positions.
    align : bool
        Estimate and apply the time offset of the measured positions.
    max_offset_s : float
        The widest offset searched, s.
    window_s : (float, float), optional
        Compare only this span of the log's own clock, s (the run starts at the
        log's start anyway: the state there depends on what came before).
    position : {"feedback", "tool"}
        Which of the twin's positions stands for the measured ones.
    seed, allow_unstable, twin, max_sim_hours
        As :func:`twin.run`.
    """
    from twin.loop.run import run

    if not log.has_measured:
        raise DataError(f"log {log.source!r} has no measured positions (x_mm, y_mm); a reference file can be run "
                        f"(twin run --reference) but not compared")
    if not (isinstance(max_offset_s, (int, float)) and math.isfinite(max_offset_s) and max_offset_s > 0):
        raise DataError(f"the largest time offset must be a positive number of s; got {max_offset_s!r}")
    params = machine.params
    mask = log.window_mask(window_s)
    reference = log.reference(params)
    result = run(machine, resolve_controller(controller, machine), reference, seed=seed,
                 allow_unstable=allow_unstable, twin=twin, max_sim_hours=max_sim_hours)
    traj = result.trajectory
    grid_xy = twin_positions(traj, params, position)
    t = log.t_s
    inside = t <= traj.t_s[-1] + 1e-9 * params.sim.servo_period_s
    twin_xy = np.column_stack([np.interp(t, traj.t_s, grid_xy[:, i]) for i in range(2)])
    keep = mask & inside
    if np.count_nonzero(keep) < 2:
        raise DataError(f"no rows of log {log.source!r} are left to compare in the window")
    t_k, ref_k, meas_k, twin_k = log.clock_s[keep], log.ref_xy_m[keep], log.xy_m[keep], twin_xy[keep]
    tau, aligned_fit = 0.0, None
    if align:  # for the plot and a number labelled as aligned: no shift of the data enters the fits reported
        tau = align_offset(t[inside], log.xy_m[inside], twin_xy[inside], max_offset_s=max_offset_s)
        shifted, valid = _measured_at(log, tau)
        ok = keep & valid
        aligned_fit = tracking_error_fit(shifted[ok] - log.ref_xy_m[ok], twin_xy[ok] - log.ref_xy_m[ok])
    s_k = np.interp(t[keep], reference.t_s, reference.s_m)
    geom = reference.geometry
    ce_m = contour_error(geom, meas_k, s_ref_m=s_k, window_m=CONTOUR_WINDOW_M).distance_m
    ce_t = contour_error(geom, twin_k, s_ref_m=s_k, window_m=CONTOUR_WINDOW_M).distance_m
    e_m, e_t = meas_k - ref_k, twin_k - ref_k
    largest = {ax: _largest(e_t[:, i] - e_m[:, i], t_k, ref_k, s_k, e_m[:, i], e_t[:, i]) for i, ax in enumerate("xy")}
    largest["contour"] = _largest(ce_t - ce_m, t_k, ref_k, s_k, ce_m, ce_t)
    name = getattr(controller, "name", controller)
    return Comparison(
        t_s=t_k, rows=np.flatnonzero(keep), reference_xy_m=ref_k, measured_xy_m=meas_k, twin_xy_m=twin_k, measured_contour_m=ce_m,
        twin_contour_m=ce_t, reference_s_m=s_k, time_offset_s=tau, aligned=bool(align),
        fit_percent=XY(_fit(meas_k[:, 0], twin_k[:, 0]), _fit(meas_k[:, 1], twin_k[:, 1])),
        tracking_error_fit_percent=_scored(tracking_error_fit(e_m, e_t), log),
        aligned_tracking_error_fit_percent=None if aligned_fit is None else _scored(aligned_fit, log),
        rms_tracking_error_m=Pair(_xy_stat(_rms, e_m), _xy_stat(_rms, e_t)),
        max_tracking_error_m=Pair(_xy_stat(_maxabs, e_m), _xy_stat(_maxabs, e_t)),
        rms_contour_error_m=Pair(_rms(ce_m), _rms(ce_t)), max_contour_error_m=Pair(_maxabs(ce_m), _maxabs(ce_t)),
        largest_difference=largest, controller=str(name), position=position,
        window_s=(float(t_k[0]), float(t_k[-1])), run=result, log=log)
