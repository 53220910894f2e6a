"""Metrics: fit %, tracking and exact contour errors, circular test, step response, spikes."""

import doctest
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.optimize import brentq

import twin.metrics.contour
from twin.errors import TwinError
from twin.metrics import (
    circle_metrics,
    contour_error,
    contour_error_circle,
    contour_error_polyline,
    fit_circle,
    fit_percent,
    max_abs_error,
    path_metrics,
    reversal_spikes,
    rms_error,
    step_metrics,
)
from twin.paths import circle_path, square_path, step_path

T = 1e-3


def brute_polyline_distance(p, vertices, closed):
    """Per point, per segment, with a cross-product formulation (independent of the code)."""
    v = [np.asarray(x, dtype=float) for x in vertices]
    if closed and len(v) > 2:
        v = v + [v[0]]
    segs = list(zip(v[:-1], v[1:])) if len(v) > 1 else [(v[0], v[0])]
    best = math.inf
    for a, b in segs:
        ab, ap = b - a, p - a
        L2 = float(ab @ ab)
        if L2 > 0.0 and 0.0 <= float(ab @ ap) <= L2:
            d = abs(ab[0] * ap[1] - ab[1] * ap[0]) / math.sqrt(L2)
        else:
            d = min(math.dist(p, a), math.dist(p, b))
        best = min(best, d)
    return best


# --- fit % ----------------------------------------------------------------------


def test_fit_of_a_perfect_trajectory_is_100_and_of_the_mean_is_0():
    ref = np.column_stack([np.sin(np.linspace(0, 6, 200)), np.linspace(-1, 3, 200) ** 2])
    np.testing.assert_array_equal(fit_percent(ref, ref), [100.0, 100.0])
    np.testing.assert_allclose(fit_percent(ref, np.tile(ref.mean(axis=0), (200, 1))), [0.0, 0.0], atol=1e-12)
    assert fit_percent(ref[:, 0], ref[:, 0]) == 100.0
    assert isinstance(fit_percent(ref[:, 0], ref[:, 0]), float)


def test_fit_matches_the_nrmse_formula_and_goes_negative():
    ref = np.array([0.0, 1.0, 2.0, 3.0])
    assert fit_percent(ref, [0.0, 1.0, 2.0, 4.0]) == pytest.approx(100 * (1 - 1 / math.sqrt(5)))
    assert fit_percent(ref, -ref) < 0.0


def test_fit_is_per_column():
    ref = np.column_stack([np.arange(10.0), np.arange(10.0) ** 2])
    act = ref.copy()
    act[:, 1] += 1.0
    fit = fit_percent(ref, act)
    assert fit[0] == 100.0
    assert fit[1] == pytest.approx(100 * (1 - math.sqrt(10) / np.linalg.norm(ref[:, 1] - ref[:, 1].mean())))


def test_fit_refuses_a_constant_reference_and_mismatched_shapes():
    with pytest.raises(TwinError, match=r"fit % is undefined for a constant reference: \|\|ref - mean\(ref\)\|\| = 0"):
        fit_percent(np.full(5, 0.1), np.arange(5.0))
    with pytest.raises(TwinError, match=r"constant reference \(column 1\)"):
        fit_percent(np.column_stack([np.arange(5.0), np.full(5, 0.3)]), np.zeros((5, 2)))
    with pytest.raises(TwinError, match=r"reference and actual must have the same shape; got \(5, 2\) and \(4, 2\)"):
        fit_percent(np.zeros((5, 2)), np.zeros((4, 2)))
    with pytest.raises(TwinError, match="actual contains NaN or inf"):
        fit_percent(np.arange(3.0), [0.0, math.nan, 1.0])
    with pytest.raises(TwinError, match=r"reference must be a non-empty \(N,\) or \(N, m\) array; got shape \(0,\)"):
        fit_percent([], [])


def test_rms_and_max_errors_per_axis():
    ref = np.zeros((4, 2))
    act = np.array([[1.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [-1.0, -2.0]])
    np.testing.assert_allclose(rms_error(ref, act), [1.0, 1.0])
    np.testing.assert_allclose(max_abs_error(ref, act), [1.0, 2.0])
    assert rms_error([0.0, 0.0], [3.0, 4.0]) == pytest.approx(math.sqrt(12.5))
    assert max_abs_error([0.0, 0.0], [3.0, -4.0]) == 4.0


# --- contour errors ------------------------------------------------------------------


def test_concentric_circle_has_exactly_the_radial_offset_everywhere():
    c, R, d = np.array([0.02, -0.01]), 0.01, 3e-5
    th = np.linspace(0, 2 * np.pi, 1000)
    for r in (R + d, R - d):
        xy = c + r * np.column_stack([np.cos(th), np.sin(th)])
        np.testing.assert_allclose(contour_error_circle(xy, c, R), d, rtol=0, atol=1e-15)


def test_points_shifted_along_rays_have_their_radial_distance():
    c, R = np.array([0.0, 0.0]), 0.02
    th = np.array([0.1, 1.0, 2.5, 4.0])
    rho = np.array([0.0, 0.01, 0.02, 0.05])
    xy = c + rho[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    np.testing.assert_allclose(contour_error_circle(xy, c, R), np.abs(rho - R), rtol=0, atol=1e-15)


def test_known_offset_line_is_exact():
    xs = np.linspace(0.0, 0.05, 101)
    xy = np.column_stack([xs, np.full_like(xs, -2e-4)])
    np.testing.assert_allclose(contour_error_polyline(xy, [(0.0, 0.0), (0.05, 0.0)], closed=False), 2e-4, rtol=0, atol=1e-18)
    # Beyond the end of the segment the distance is to the end point.
    e = contour_error_polyline([(0.08, 0.04)], [(0.0, 0.0), (0.05, 0.0)], closed=False)
    assert e[0] == pytest.approx(0.05)
    # A slanted line: distance |ax + by + c| / sqrt(a^2 + b^2).
    e = contour_error_polyline([(0.0, 1.0)], [(-1.0, -1.0), (2.0, 2.0)], closed=False)
    assert e[0] == pytest.approx(1 / math.sqrt(2))


def test_polyline_distance_matches_brute_force():
    rng = np.random.default_rng(3)
    vertices = rng.uniform(-1, 1, (7, 2))
    vertices[3] = vertices[2]  # a zero-length segment
    pts = rng.uniform(-1.5, 1.5, (300, 2))
    for closed in (True, False):
        fast = contour_error_polyline(pts, vertices, closed=closed)
        slow = [brute_polyline_distance(p, vertices, closed) for p in pts]
        np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-15)
    # One vertex: distance to the point.
    np.testing.assert_allclose(contour_error_polyline(pts, vertices[:1]), np.hypot(*(pts - vertices[0]).T))


def test_polyline_distance_is_chunked_without_changing_results(monkeypatch):
    rng = np.random.default_rng(4)
    pts, vertices = rng.uniform(-1, 1, (1000, 2)), rng.uniform(-1, 1, (5, 2))
    whole = contour_error_polyline(pts, vertices)
    monkeypatch.setattr(twin.metrics.contour, "_CHUNK_ELEMENTS", 7)
    np.testing.assert_array_equal(contour_error_polyline(pts, vertices), whole)


def test_contour_error_dispatches_on_the_path_kind():
    c = circle_path(0.01, 0.02, 0.5, (0.0, 0.0), T)
    np.testing.assert_allclose(contour_error(c, c.xy_m), 0.0, atol=1e-12)
    out = c.center_xy_m + 1.5 * (c.xy_m - c.center_xy_m)
    np.testing.assert_allclose(contour_error(c, out), 0.005, atol=1e-12)

    s = square_path(0.03, 0.02, 0.5, (0.0, 0.0), T)
    np.testing.assert_allclose(contour_error(s, s.xy_m), 0.0, atol=1e-15)
    # The centre of the square is half a side from every side.
    assert contour_error(s, [(0.015, 0.015)])[0] == pytest.approx(0.015)
    # A point beyond a corner: distance to the corner.
    assert contour_error(s, [(0.033, 0.034)])[0] == pytest.approx(0.005)

    p = step_path("x", 0.01, (0.0, 0.0), T)
    # Off the line from start to target by its y deviation; past the target by the distance to it.
    np.testing.assert_allclose(contour_error(p, [(0.005, 1e-4), (0.012, 0.0)]), [1e-4, 0.002], atol=1e-15)


def test_contour_errors_refuse_bad_shapes():
    with pytest.raises(TwinError, match=r"xy must be a non-empty \(N, 2\) array of points in m; got shape \(3,\)"):
        contour_error_circle([1.0, 2.0, 3.0], (0, 0), 1.0)
    with pytest.raises(TwinError, match=r"center must be a finite pair \(x, y\) in m; got \[0, 0, 0\]"):
        contour_error_circle([(1.0, 2.0)], (0, 0, 0), 1.0)
    with pytest.raises(TwinError, match="radius must be positive; got -1.0 m"):
        contour_error_circle([(1.0, 2.0)], (0, 0), -1.0)
    with pytest.raises(TwinError, match=r"vertices must be a non-empty \(N, 2\) array"):
        contour_error_polyline([(1.0, 2.0)], np.zeros((0, 2)))


# --- circular test ----------------------------------------------------------------------


def test_offset_circle_radial_deviation_and_zero_circular_deviation():
    c, R, e = np.array([0.01, 0.02]), 0.01, 2e-5
    th = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    xy = c + np.array([e, 0.0]) + R * np.column_stack([np.cos(th), np.sin(th)])
    m = circle_metrics(xy, c, R)
    assert m["radial_deviation_max_m"] == pytest.approx(e, rel=1e-6)
    assert m["radial_deviation_min_m"] == pytest.approx(-e, rel=1e-6)
    assert m["circular_deviation_m"] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(m["fitted_center_xy_m"], c + [e, 0.0], rtol=0, atol=1e-15)
    assert m["fitted_radius_m"] == pytest.approx(R, rel=1e-12)
    assert m["center_offset_m"] == pytest.approx(e, rel=1e-9)


def test_three_lobed_contour_has_circular_deviation_twice_the_lobe():
    c, R, delta = np.array([-0.03, 0.0]), 0.02, 5e-6
    th = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    r = R + delta * np.cos(3 * th)
    xy = c + r[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    m = circle_metrics(xy, c, R)
    assert m["circular_deviation_m"] == pytest.approx(2 * delta, rel=1e-6)
    assert m["radial_deviation_max_m"] == pytest.approx(delta, rel=1e-9)
    assert m["radial_deviation_min_m"] == pytest.approx(-delta, rel=1e-9)
    assert m["center_offset_m"] < 1e-12


def test_circle_fit_is_translation_invariant_far_from_the_origin():
    th = np.linspace(0, 2 * np.pi, 500, endpoint=False)
    base = 0.01 * np.column_stack([np.cos(th), np.sin(th)]) + 1e-6 * np.sin(5 * th)[:, None]
    c0, r0 = fit_circle(base)
    c1, r1 = fit_circle(base + [1000.0, -2000.0])
    np.testing.assert_allclose(c1 - [1000.0, -2000.0], c0, atol=1e-9)
    assert r1 == pytest.approx(r0, rel=1e-9)


def test_circle_fit_refuses_degenerate_points():
    with pytest.raises(TwinError, match="a circle fit needs at least 3 points; got 2"):
        fit_circle([(0.0, 0.0), (1.0, 1.0)])
    with pytest.raises(TwinError, match="a circle fit needs points that are not all on one line"):
        fit_circle([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0), (3.0, 3.0)])


# --- step response ------------------------------------------------------------------------


def test_first_order_step_metrics_are_exact():
    tau = 0.05
    t = np.arange(0, 1.0, 1e-5)
    m = step_metrics(t, 2.0 * (1 - np.exp(-t / tau)), 2.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9), rel=1e-6)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50), rel=1e-6)
    assert m["overshoot_percent"] == 0.0
    assert m["final_error"] == pytest.approx(-2.0 * math.exp(-1.0 / tau), abs=1e-12)


@pytest.mark.parametrize("zeta, wn", [(0.2, 30.0), (0.5, 80.0), (0.7, 10.0)])
def test_second_order_step_metrics_match_the_analytic_response(zeta, wn):
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)

    def y(t):
        return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta**2) * np.sin(wd * t + phi)

    t = np.linspace(0, 12 / (zeta * wn), 400001)
    m = step_metrics(t, y(t), 1.0)
    tp = math.pi / wd
    assert m["overshoot_percent"] == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6)
    assert m["peak_time_s"] == pytest.approx(tp, rel=1e-3)
    # y rises monotonically up to the first peak: the 10 % and 90 % crossings are unique there.
    t10 = brentq(lambda s: y(s) - 0.1, 0, tp)
    t90 = brentq(lambda s: y(s) - 0.9, 0, tp)
    assert m["rise_time_s"] == pytest.approx(t90 - t10, rel=1e-6)
    # |y - 1| has its extrema exp(-n pi zeta / sqrt(1 - zeta^2)) at t = n pi / wd; the
    # response leaves the 2 % band for the last time between the last such extremum
    # above 2 % and the next one.
    n = math.floor(math.log(0.02) / (-math.pi * zeta / math.sqrt(1 - zeta**2)))
    ts = brentq(lambda s: abs(y(s) - 1) - 0.02, n * math.pi / wd, (n + 1) * math.pi / wd)
    assert m["settling_time_s"] == pytest.approx(ts, rel=1e-6)
    # The textbook estimate 4 / (zeta wn) is in the neighbourhood.
    assert 0.5 < m["settling_time_s"] * zeta * wn / 4 < 1.5


def test_step_metrics_handle_negative_steps_offsets_and_step_time():
    tau, t0 = 0.02, 0.1
    t = np.arange(0, 0.5, 1e-5)
    y = np.where(t < t0, 0.03, 0.03 - 0.05 * (1 - np.exp(-(t - t0) / tau)))
    m = step_metrics(t, y, -0.02, start=0.03, step_time_s=t0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9), rel=1e-5)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50), rel=1e-5)
    assert m["overshoot_percent"] == 0.0


def test_step_metrics_report_none_when_not_reached():
    t = np.linspace(0, 1, 1001)
    m = step_metrics(t, 0.5 * (1 - np.exp(-t / 0.1)), 1.0)
    assert m["rise_time_s"] is None and m["settling_time_s"] is None
    m = step_metrics(t, 1 + 0.1 * np.sin(20 * t), 1.0)  # never settles into 2 %
    assert m["settling_time_s"] is None


def test_step_metrics_refuse_bad_input():
    t = np.linspace(0, 1, 11)
    with pytest.raises(TwinError, match="target must differ from start; got start 1.0 and target 1.0"):
        step_metrics(t, t, 1.0, start=1.0)
    with pytest.raises(TwinError, match=r"t and y must be \(N,\) arrays of one shape; got \(11,\) and \(10,\)"):
        step_metrics(t, t[:-1], 1.0)
    with pytest.raises(TwinError, match="t must hold at least 2 strictly increasing times"):
        step_metrics(t[::-1], t, 1.0)
    with pytest.raises(TwinError, match=r"band must be a fraction in \(0, 1\); got 2"):
        step_metrics(t, t, 1.0, band=2)


# --- reversal spikes ------------------------------------------------------------------------


def spiky_run(direction, heights, offset_deg=5.0, R=0.01):
    """The reference circle with a radial bump of known height just past each quadrant crossing."""
    p = circle_path(R, 0.02, 0.5, (0.0, 0.0), T, direction=direction, start_angle_rad=0.4)
    d = p.xy_m - p.center_xy_m
    th = np.arctan2(d[:, 1], d[:, 0])
    sense = 1.0 if direction == "ccw" else -1.0
    r = np.full(th.shape, R)
    for q, h in zip((0, 90, 180, 270), heights):
        past = np.degrees(np.angle(np.exp(1j * sense * (th - math.radians(q)))))
        r += h * np.exp(-0.5 * ((past - offset_deg) / 1.0) ** 2)
    return p, p.center_xy_m + r[:, None] * np.column_stack([np.cos(th), np.sin(th)])


@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_reversal_spikes_recover_known_bumps(direction):
    heights = [1e-6, 2e-6, 3e-6, 4e-6]
    p, xy = spiky_run(direction, heights)
    s = reversal_spikes(p, xy)
    np.testing.assert_allclose(s["spikes_m"], heights, rtol=1e-3)
    assert s["max_spike_m"] == pytest.approx(4e-6, rel=1e-3)
    assert s["angles_deg"] == [0.0, 90.0, 180.0, 270.0]
    assert abs(s["median_radial_deviation_m"]) < 1e-12


def test_bumps_before_the_crossing_are_not_counted():
    p, xy = spiky_run("ccw", [3e-6] * 4, offset_deg=-5.0)
    s = reversal_spikes(p, xy)
    assert s["max_spike_m"] < 1e-8


def test_reversal_spikes_refuse_other_paths_and_shapes():
    s = square_path(0.03, 0.02, 0.5, (0.0, 0.0), T)
    with pytest.raises(TwinError, match="reversal spikes are defined for circle paths; got a square path"):
        reversal_spikes(s, s.xy_m)
    c = circle_path(0.01, 0.02, 0.5, (0.0, 0.0), T)
    with pytest.raises(TwinError, match=r"xy must match the path's samples \(\d+, 2\); got \(10, 2\)"):
        reversal_spikes(c, c.xy_m[:10])
    with pytest.raises(TwinError, match=r"window_deg must be in \(0, 90\) deg; got 0.0"):
        reversal_spikes(c, c.xy_m, window_deg=0)


# --- path metrics ---------------------------------------------------------------------------


def test_path_metrics_of_perfect_tracking():
    p = square_path(0.03, 0.02, 0.5, (0.0, 0.0), T)
    m = path_metrics(p, p.xy_m)
    assert m["fit_percent"] == {"x": 100.0, "y": 100.0}
    assert m["rms_error_m"] == {"x": 0.0, "y": 0.0}
    assert m["max_error_m"] == {"x": 0.0, "y": 0.0}
    assert m["max_contour_error_m"] < 1e-15 and m["rms_contour_error_m"] < 1e-15
    assert "circle" not in m and "step" not in m
    json.dumps(m, allow_nan=False)


def test_path_metrics_of_a_lagging_circle():
    p = circle_path(0.01, 0.02, 0.5, (0.0, 0.0), T)
    lag = 20
    act = np.vstack([np.tile(p.xy_m[0], (lag, 1)), p.xy_m[:-lag]])  # 20 ms delay, on the circle
    m = path_metrics(p, act)
    assert 0 < m["fit_percent"]["x"] < 100 and 0 < m["fit_percent"]["y"] < 100
    assert m["max_contour_error_m"] < 1e-12  # delayed but on the geometry
    assert m["max_tracking_error_m"] == pytest.approx(0.02 * lag * T, rel=0.02)
    assert m["circle"]["circular_deviation_m"] < 1e-12
    assert set(m["reversal_spikes"]) == {"spikes_m", "max_spike_m", "angles_deg", "median_radial_deviation_m"}
    json.dumps(m, allow_nan=False)


def test_path_metrics_of_a_step_report_step_metrics_for_the_stepped_axis():
    p = step_path("x", 0.01, (0.0, 0.0), T)
    tau = 0.02
    act = np.column_stack([0.01 * (1 - np.exp(-p.t_s / tau)), np.zeros(p.n_samples)])
    m = path_metrics(p, act)
    assert m["fit_percent"] == {"x": None, "y": None}  # a step's reference is constant
    assert set(m["step"]) == {"x"}
    assert m["step"]["x"]["rise_time_s"] == pytest.approx(tau * math.log(9), rel=0.01)
    assert m["max_contour_error_m"] < 1e-15
    json.dumps(m, allow_nan=False)


def test_path_metrics_refuse_mismatched_samples():
    p = square_path(0.03, 0.02, 0.5, (0.0, 0.0), T)
    with pytest.raises(TwinError, match=r"xy_actual must match the path's samples \(\d+, 2\); got \(3, 2\)"):
        path_metrics(p, np.zeros((3, 2)))


def test_metrics_are_translation_invariant():
    rng = np.random.default_rng(7)
    shift = np.array([0.07, -0.045])
    a = circle_path(0.012, 0.03, 0.5, (0.0, 0.0), T, start_angle_rad=1.0)
    b = circle_path(0.012, 0.03, 0.5, shift, T, start_angle_rad=1.0)
    noise = 2e-6 * rng.standard_normal(a.xy_m.shape)
    ma = path_metrics(a, a.xy_m + noise)
    mb = path_metrics(b, b.xy_m + noise)
    for key in ("rms_error_m", "max_error_m", "fit_percent"):
        for ax in ("x", "y"):
            assert mb[key][ax] == pytest.approx(ma[key][ax], rel=1e-6, abs=1e-12)
    for key in ("max_contour_error_m", "rms_contour_error_m", "max_tracking_error_m"):
        assert mb[key] == pytest.approx(ma[key], rel=1e-6)
    for key in ("circular_deviation_m", "radial_deviation_min_m", "radial_deviation_max_m", "fitted_radius_m"):
        assert mb["circle"][key] == pytest.approx(ma["circle"][key], rel=1e-5, abs=1e-12)
    np.testing.assert_allclose(np.subtract(mb["circle"]["fitted_center_xy_m"], shift), ma["circle"]["fitted_center_xy_m"], atol=1e-12)
    np.testing.assert_allclose(mb["reversal_spikes"]["spikes_m"], ma["reversal_spikes"]["spikes_m"], rtol=1e-5, atol=1e-12)


def test_docstring_examples_run():
    import twin.metrics.circle
    import twin.metrics.step
    import twin.metrics.tracking

    results = [doctest.testmod(m) for m in (twin.metrics.circle, twin.metrics.contour, twin.metrics.step,
                                            twin.metrics.tracking)]
    assert sum(r.attempted for r in results) >= 3 and all(r.failed == 0 for r in results)


# --- properties ------------------------------------------------------------------------------

finite = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(ref=arrays(float, (20, 2), elements=finite), act=arrays(float, (20, 2), elements=finite))
def test_fit_never_exceeds_100(ref, act):
    assume(np.all(np.ptp(ref, axis=0) > 1e-6))
    fit = fit_percent(ref, act)
    assert np.all(fit <= 100.0)
    np.testing.assert_allclose(fit_percent(ref + 5.0, act + 5.0), fit, rtol=1e-6, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    pts=arrays(float, (15, 2), elements=st.floats(-2.0, 2.0)),
    verts=st.integers(1, 6).flatmap(lambda n: arrays(float, (n, 2), elements=finite)),
    closed=st.booleans(),
)
def test_polyline_contour_error_is_non_negative_and_exact(pts, verts, closed):
    e = contour_error_polyline(pts, verts, closed=closed)
    assert np.all(e >= 0.0)
    slow = [brute_polyline_distance(p, verts, closed) for p in pts]
    np.testing.assert_allclose(e, slow, rtol=1e-9, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    pts=arrays(float, (15, 2), elements=st.floats(-2.0, 2.0)),
    cx=finite, cy=finite, R=st.floats(1e-3, 2.0),
)
def test_circle_contour_error_is_non_negative_and_bounds_the_distance_to_any_circle_point(pts, cx, cy, R):
    e = contour_error_circle(pts, (cx, cy), R)
    assert np.all(e >= 0.0)
    th = np.linspace(0, 2 * np.pi, 721)
    ring = np.column_stack([cx + R * np.cos(th), cy + R * np.sin(th)])
    nearest = np.min(np.hypot(*(pts[:, None, :] - ring[None]).transpose(2, 0, 1)), axis=1)
    assert np.all(e <= nearest + 1e-12)
    # The exact nearest point is at most half a ring step (an arc of R pi / 720) from a ring point.
    assert np.all(nearest - e <= R * np.pi / 720 + 1e-12)
