"""The ballbar diagnosis: linear least squares of the error signatures on the CW and CCW traces together.

diag = diagnose(trace, lead_m=(0.005, 0.005))

The two traces are averaged in 0.1 deg angle bins and stacked; the model is

    dr(phi, d) = r0 + a cos + b sin + S cos 2phi + Q sin 2phi          (geometry: both directions alike)
               + d (M sin 2phi + K cos 2phi + h0)                       (dynamics: sign flips with direction)
               + L_x lost_x(phi, d) + L_y lost_y(phi, d)                (lost motion at the reversals)
               + sum of 8 spikes h_j spike_j(phi, d; w_j)               (4 reversals x 2 directions)
               + cyclic terms of period = screw lead on each axis

(:mod:`twin.iso230.signatures`). It is linear in every amplitude; the lost
motions' take-up distance (their own size), the servo amplitude's exact
column and the spikes' centres and widths enter non-linearly and are found
by fixed points and bounded one-dimensional searches around the linear
solve; the final coefficients are Huber-weighted least squares, so that a
reversal the signatures do not model exactly does not leak into the smooth
terms. The machinery is :mod:`twin.iso230.fit`; this module turns its
coefficients into the reported quantities.

Each reported value comes with its **noise floor**: four times the RMS of
what the same fit reports on surrogate traces: random-phase noise with the
fit's own residual's spectrum (independently per direction), the residual's
power at the low harmonics the model absorbs taken from the next ones. The
surrogates keep the residual's spectrum and size — noise, quantisation, and
whatever the signatures do not model — but none of its alignment with the
signatures, so a value below its floor is not distinguishable from the
residual. A spike's floor also counts the search for its place and width.
Each group of terms also gets the share of the trace it explains.

NumPy and SciPy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import twin.iso230.signatures as sig
from twin.iso230.fit import (
    ENDS,
    FLOOR_FACTOR,
    Model,
    fit,
    solve_many,
    spike_floors,
    surrogate,
)
from twin.iso230.trace import DIRECTIONS, BallbarTrace, TraceError

N_BINS = 3600
"""Angle bins per direction (0.1 deg)."""
N_SURROGATES = 64
"""Surrogate traces per noise-floor estimate."""
SQUARENESS_SIGN = 1.0
"""``squareness_rad = SQUARENESS_SIGN * 2 Q / R``: positive when the Y axis of motion leans towards +X
(the angle between +X and +Y less than 90 deg), the twin's ``[geometry] squareness_rad`` convention."""

GROUPS = ("radius", "center_offset", "scale_mismatch", "squareness", "servo_mismatch", "cross_coupling",
          "backlash", "reversal_spikes", "cyclic_error")


@dataclass(frozen=True)
class Spike:
    """One reversal spike: height (m, positive outwards), full width at half maximum (rad) and where
    it is centred relative to the axis reversal (rad, positive after it in the direction of travel)."""

    height_m: float
    width_rad: float
    center_rad: float = 0.0


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """What the least-squares diagnosis finds in a test (SI inside; :meth:`to_dict` gives µm, ms, ppm).

    Attributes
    ----------
    center_offset_m : (float, float)
        Centre of the machine's circle minus the pivot, m.
    radius_deviation_m : float
        Mean radius minus the nominal radius, m.
    scale_mismatch : float
        ``s_x - s_y``, the X scale minus the Y scale (dimensionless; 1e-6 = 1 ppm).
    scale : (float, float)
        ``(s_x, s_y)``, taking the mean radius deviation as the axes' mean
        scale (true for a calibrated ballbar when the servo's own radius
        reduction is small; see docs/ballbar.md).
    squareness_rad : float
        Squareness error (sign: :data:`SQUARENESS_SIGN`), rad.
    servo_mismatch_s : float or None
        ``tau_x - tau_y``, the X axis' lag minus the Y axis' (positive: X
        lags), s; None when the feed is unknown.
    servo_mismatch_amplitude_m : float
        The antisymmetric two-lobe amplitude ``M``, m.
    cross_coupling_s : float or None
        Mean cross-axis lag ``(tau_xy + tau_yx) / 2``, s.
    radius_hysteresis_m : float
        CCW mean radius minus CW mean radius, m.
    backlash_m : (float, float)
        Lost motion of X and Y, m (positive: the axis lags its motion).
    spikes : dict
        {direction: {end: Spike}} for the four reversals "x+", "y+", "x-", "y-".
    cyclic_m : (float or None, float or None)
        Amplitude of the cyclic error of period = lead on X and Y, m (None:
        the radius is below the lead, so it is not separable).
    residual_rms_m : float
        RMS of what the model leaves, m.
    explained : dict
        Fraction of the trace's variance each group of terms explains (and "residual").
    noise_floor : dict
        Noise floor of each reported quantity, in its SI unit (same keys as
        :meth:`quantities`).
    feed_m_s, radius_m : float
    curves : dict
        {direction: (angle_rad, radial_m, model_m)} on the bins, for plots.
    """

    center_offset_m: tuple[float, float]
    radius_deviation_m: float
    scale_mismatch: float
    scale: tuple[float, float]
    squareness_rad: float
    servo_mismatch_s: float | None
    servo_mismatch_amplitude_m: float
    cross_coupling_s: float | None
    radius_hysteresis_m: float
    backlash_m: tuple[float, float]
    spikes: dict
    cyclic_m: tuple[float | None, float | None]
    residual_rms_m: float
    explained: dict
    noise_floor: dict
    feed_m_s: float | None
    radius_m: float
    curves: dict = field(repr=False, default_factory=dict)

    def spike_mean(self, end: str) -> Spike:
        """The spike at reversal ``end`` averaged over both directions."""
        a, b = self.spikes["ccw"][end], self.spikes["cw"][end]
        return Spike(0.5 * (a.height_m + b.height_m), 0.5 * (a.width_rad + b.width_rad),
                     0.5 * (a.center_rad + b.center_rad))

    def quantities(self) -> dict:
        """Every reported scalar by name, SI (the keys of :attr:`noise_floor`)."""
        return _quantities(self)

    def significant(self, name: str) -> bool:
        """Whether quantity ``name`` stands above its noise floor."""
        v = self.quantities()[name]
        return v is not None and abs(v) > self.noise_floor[name]

    def to_dict(self) -> dict:
        """JSON-ready: µm, ms, ppm, µm/m, deg."""
        um = 1e6
        q = self.quantities()

        def opt(v, scale):
            return None if v is None else v * scale

        floors = {k: opt(v, _SCALE[k][0]) for k, v in self.noise_floor.items()}
        spikes = {d: {e: self.spikes[d][e].height_m * um for e in ENDS} for d in DIRECTIONS}
        widths = {d: {e: math.degrees(self.spikes[d][e].width_rad) for e in ENDS} for d in DIRECTIONS}
        centers = {d: {e: math.degrees(self.spikes[d][e].center_rad) for e in ENDS} for d in DIRECTIONS}
        return {
            "backlash_um": {"x": self.backlash_m[0] * um, "y": self.backlash_m[1] * um},
            "reversal_spike_um": {e: self.spike_mean(e).height_m * um for e in ENDS},
            "servo_mismatch_ms": opt(self.servo_mismatch_s, 1e3),
            "squareness_um_per_m": self.squareness_rad * um,
            "scale_mismatch_ppm": self.scale_mismatch * um,
            "cyclic_error_um": opt(max((c for c in self.cyclic_m if c is not None), default=None), um),
            "center_offset_um": {"x": self.center_offset_m[0] * um, "y": self.center_offset_m[1] * um},
            "residual_um": self.residual_rms_m * um,
            "reversal_spike_by_direction_um": spikes,
            "reversal_spike_width_deg": {e: 0.5 * (widths["ccw"][e] + widths["cw"][e]) for e in ENDS},
            "reversal_spike_width_by_direction_deg": widths,
            "reversal_spike_position_by_direction_deg": centers,
            "scale_ppm": {"x": self.scale[0] * um, "y": self.scale[1] * um},
            "cyclic_error_by_axis_um": {ax: opt(c, um) for ax, c in zip("xy", self.cyclic_m)},
            "servo_mismatch_amplitude_um": self.servo_mismatch_amplitude_m * um,
            "cross_coupling_ms": opt(self.cross_coupling_s, 1e3),
            "radius_hysteresis_um": self.radius_hysteresis_m * um,
            "radius_deviation_um": self.radius_deviation_m * um,
            "explained_fraction": dict(self.explained),
            "noise_floor": {_SCALE[k][1]: v for k, v in floors.items()},
            "significant": {_SCALE[k][1]: (q[k] is not None and abs(q[k]) > self.noise_floor[k]) for k in q},
        }


# name -> (scale to the edge unit, name with its unit)
_SCALE = {
    "center_offset_x": (1e6, "center_offset_x_um"), "center_offset_y": (1e6, "center_offset_y_um"),
    "radius_deviation": (1e6, "radius_deviation_um"),
    "scale_mismatch": (1e6, "scale_mismatch_ppm"),
    "squareness": (1e6, "squareness_um_per_m"),
    "servo_mismatch": (1e3, "servo_mismatch_ms"),
    "servo_mismatch_amplitude": (1e6, "servo_mismatch_amplitude_um"),
    "cross_coupling": (1e3, "cross_coupling_ms"),
    "radius_hysteresis": (1e6, "radius_hysteresis_um"),
    "backlash_x": (1e6, "backlash_x_um"), "backlash_y": (1e6, "backlash_y_um"),
    "cyclic_x": (1e6, "cyclic_error_x_um"), "cyclic_y": (1e6, "cyclic_error_y_um"),
    **{f"spike_{d}_{e}": (1e6, f"reversal_spike_{d}_{e}_um") for d in DIRECTIONS for e in ENDS},
    **{f"spike_{e}": (1e6, f"reversal_spike_{e}_um") for e in ENDS},
}


def _quantities(dg: Diagnosis) -> dict:
    q = {
        "center_offset_x": dg.center_offset_m[0], "center_offset_y": dg.center_offset_m[1],
        "radius_deviation": dg.radius_deviation_m,
        "scale_mismatch": dg.scale_mismatch,
        "squareness": dg.squareness_rad,
        "servo_mismatch": dg.servo_mismatch_s,
        "servo_mismatch_amplitude": dg.servo_mismatch_amplitude_m,
        "cross_coupling": dg.cross_coupling_s,
        "radius_hysteresis": dg.radius_hysteresis_m,
        "backlash_x": dg.backlash_m[0], "backlash_y": dg.backlash_m[1],
        "cyclic_x": dg.cyclic_m[0], "cyclic_y": dg.cyclic_m[1],
    }
    for d in DIRECTIONS:
        for e in ENDS:
            q[f"spike_{d}_{e}"] = dg.spikes[d][e].height_m
    for e in ENDS:
        q[f"spike_{e}"] = dg.spike_mean(e).height_m
    return q


def _values(beta: np.ndarray, model: Model, feed: float | None, lead_m) -> dict:
    """The reported quantities from a coefficient vector (also applied to surrogates)."""
    idx = model.idx
    R = model.R
    r0 = beta[idx["radius"]][0]
    a, b = beta[idx["center_offset"]]
    S = beta[idx["scale_mismatch"]][0]
    Q = beta[idx["squareness"]][0]
    M = beta[idx["servo_mismatch"]][0]
    K, h0 = beta[idx["cross_coupling"]]
    L = beta[idx["backlash"]]
    h = beta[idx["reversal_spikes"]]
    cyc = beta[idx["cyclic_error"]]
    amps, k = {}, 0
    for ax in "xy":
        if ax in model.cyclic_axes:
            amps[ax] = float(math.hypot(cyc[k], cyc[k + 1]))
            k += 2
        else:
            amps[ax] = None
    out = {
        "center_offset_x": float(a), "center_offset_y": float(b),
        "radius_deviation": float(r0),
        "scale_mismatch": float(2.0 * S / R),
        "scale_x": float((r0 + S) / R), "scale_y": float((r0 - S) / R),
        "squareness": float(SQUARENESS_SIGN * 2.0 * Q / R),
        "servo_mismatch": None if not feed else float(2.0 * M / feed),
        "servo_mismatch_amplitude": float(M),
        "cross_coupling": None if not feed else float(-K / feed),
        "radius_hysteresis": float(2.0 * h0),
        "backlash_x": float(L[0]), "backlash_y": float(L[1]),
        "cyclic_x": amps["x"], "cyclic_y": amps["y"],
    }
    for j, (dn, e) in enumerate(model.spike_keys):
        out[f"spike_{dn}_{e}"] = float(h[j])
    for e in ENDS:
        out[f"spike_{e}"] = 0.5 * (out[f"spike_ccw_{e}"] + out[f"spike_cw_{e}"])
    return out


def diagnose(trace: BallbarTrace, *, lead_m=(0.005, 0.005), n_bins: int = N_BINS,
             n_surrogates: int = N_SURROGATES, seed: int = 0) -> Diagnosis:
    """Fit the error signatures to a test's CW and CCW traces together.

    diag = diagnose(trace, lead_m=(0.005, 0.005), n_bins=3600, n_surrogates=64, seed=0)

    Parameters
    ----------
    trace : BallbarTrace
        Both directions' 360° of data.
    lead_m : (float or None, float or None), optional
        Screw leads of X and Y, m: the period of the cyclic error (None
        leaves an axis' cyclic term out). A lead longer than the radius
        leaves it out too: the cyclic signature is then not separable from
        the two-lobe terms.
    n_bins : int, optional
        Angle bins per direction (default 3600).
    n_surrogates : int, optional
        Surrogate traces for the noise floors (default 64).
    seed : int, optional
        Seed of the surrogates' random phases (default 0).

    Returns
    -------
    Diagnosis
    """
    if not 360 <= int(n_bins) <= 100000:
        raise TraceError(f"n_bins must be between 360 and 100000; got {n_bins!r}")
    model = Model(trace, lead_m, int(n_bins))
    if model.y.shape[0] < 2 * model.A.shape[1]:
        raise TraceError(f"the trace has {model.y.shape[0]} angle bins with data; expected at least "
                         f"{2 * model.A.shape[1]} for the diagnosis")
    beta = fit(model)
    A = model.A
    fitted = A @ beta
    resid = model.y - fitted
    feed = trace.feed_m_s
    vals = _values(beta, model, feed, lead_m)

    floors = _noise_floors(model, resid, vals, feed, lead_m, int(n_surrogates), seed)
    explained = _explained(model, beta, resid)
    spikes = _spikes(model, vals)
    curves = {dn: (model.phi[sl].copy(), model.y[sl].copy(), fitted[sl].copy()) for dn, sl in model.slices.items()}
    for k in ("scale_x", "scale_y"):
        floors.pop(k, None)
    return Diagnosis(
        center_offset_m=(vals["center_offset_x"], vals["center_offset_y"]),
        radius_deviation_m=vals["radius_deviation"],
        scale_mismatch=vals["scale_mismatch"],
        scale=(vals["scale_x"], vals["scale_y"]),
        squareness_rad=vals["squareness"],
        servo_mismatch_s=vals["servo_mismatch"],
        servo_mismatch_amplitude_m=vals["servo_mismatch_amplitude"],
        cross_coupling_s=vals["cross_coupling"],
        radius_hysteresis_m=vals["radius_hysteresis"],
        backlash_m=(vals["backlash_x"], vals["backlash_y"]),
        spikes=spikes,
        cyclic_m=(vals["cyclic_x"], vals["cyclic_y"]),
        residual_rms_m=float(np.sqrt(np.mean(resid**2))),
        explained=explained,
        noise_floor=floors,
        feed_m_s=feed,
        radius_m=trace.radius_m,
        curves=curves,
    )


def _noise_floors(model: Model, resid: np.ndarray, vals: dict, feed: float | None, lead_m, n_surrogates: int,
                  seed: int) -> dict:
    """Each reported value's noise floor: FLOOR_FACTOR × its RMS on surrogate traces with the residual's spectrum.

    The surrogates are drawn per direction; the spikes' floors also count the search for their place and width.
    """
    rng = np.random.default_rng(seed)
    Y = np.empty((resid.shape[0], n_surrogates))
    for k in range(Y.shape[1]):
        for dn in DIRECTIONS:
            sl = model.slices[dn]
            Y[sl, k] = surrogate(resid[sl], rng)
    B = solve_many(model.G, model.A, Y, model.w)
    noise_values = [_values(B[:, k], model, feed, lead_m) for k in range(Y.shape[1])]
    floors = {}
    for k, v in vals.items():
        s = [x[k] for x in noise_values if x[k] is not None]
        floors[k] = FLOOR_FACTOR * float(np.sqrt(np.mean(np.square(s)))) if s and v is not None else None
    spike_floors(model, Y, floors)
    return floors


FLAT_TRACE_M = 1e-12
"""A trace whose variance is below this RMS, m (1 pm, far below any ballbar's resolution), is a perfect circle:
no group of terms explains any of it (every share 0)."""


def _explained(model: Model, beta: np.ndarray, resid: np.ndarray) -> dict[str, float]:
    """Each group's share of the trace, and the residual's.

    A group's share is its part's variance over the sum of every part's and the residual's, so that the
    shares are positive and add up to one even where signatures overlap a little; all 0 for a perfect circle
    (:data:`FLAT_TRACE_M`).
    """
    idx = model.idx
    A = model.A
    var = {name: float(np.var(A[:, idx[name]] @ beta[idx[name]])) for name in GROUPS}
    var["residual"] = float(np.var(resid))
    total = sum(var.values())
    if total <= FLAT_TRACE_M ** 2:  # a perfect circle: its shares would be rounding noise, so it explains nothing
        return {k: 0.0 for k in var}
    return {k: v / total for k, v in var.items()}


def _spikes(model: Model, vals: dict) -> dict[str, dict]:
    """The reversal spikes per direction and end: height, FWHM and centre."""
    spikes = {dn: {} for dn in DIRECTIONS}
    for j, (dn, e) in enumerate(model.spike_keys):
        center, before, after = model.spike_shape[j]
        spikes[dn][e] = Spike(vals[f"spike_{dn}_{e}"], 0.5 * (before + after) * sig.FWHM_PER_SIGMA, center)
    return spikes
