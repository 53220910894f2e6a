"""Progress along the path and the windowed contour error: metrics a run that does not move cannot pass."""

import math

import numpy as np
import pytest

from twin.api import build_path
from twin.errors import TwinError
from twin.loop.registry import Design
from twin.machine.params import GantryParams
from twin.metrics import path_metrics
from twin.metrics.progress import (
    arc_length_reached,
    follow_check,
    fraction_completed,
    nearest_in_window,
    windowed_contour_error,
)
from twin.paths import circle_path, square_path

T = 1e-3
R = 0.01


@pytest.fixture(scope="module")
def circle():
    return circle_path(R, 0.03, 0.5, (0.0, 0.0), T)


@pytest.fixture(scope="module")
def square():
    return square_path(0.03, 0.03, 0.5, (0.0, 0.0), T)


def test_nearest_point_is_clipped_to_the_window(circle):
    c = circle.center_xy_m
    top = c + R * np.array([0.0, 1.0])  # on the circle at 90 deg, s = pi R / 2
    d, s = nearest_in_window(circle, [top], math.pi * R / 8, math.pi * R / 8)  # window up to 45 deg
    assert s[0] == pytest.approx(math.pi * R / 4)
    assert d[0] == pytest.approx(2 * R * math.sin(math.pi / 8), rel=1e-12)  # chord of 45 deg
    d, s = nearest_in_window(circle, [top], math.pi * R / 2, math.pi * R / 2)
    assert d[0] == pytest.approx(0.0, abs=1e-15) and s[0] == pytest.approx(math.pi * R / 2)
    # the start point is s = 0 and s = 2 pi R: a window decides which
    _, s = nearest_in_window(circle, [circle.start_xy_m], 1.95 * math.pi * R, 0.05 * math.pi * R)
    assert s[0] == pytest.approx(2 * math.pi * R)
    _, s = nearest_in_window(circle, [circle.start_xy_m], 0.05 * R, 0.05 * R)
    assert s[0] == pytest.approx(0.0, abs=1e-15)


def test_square_window_uses_the_sides_inside_it(square):
    # (0.015, 0.015) is 15 mm from every side; only the first side lies within [0, 30 mm]
    d, s = nearest_in_window(square, [(0.015, 0.015)], 0.015, 0.015)
    assert d[0] == pytest.approx(0.015) and s[0] == pytest.approx(0.015)
    # [65, 70] mm is (25, 30) to (20, 30) mm on the third side; its end at (20, 30) is nearest
    d, s = nearest_in_window(square, [(0.015, 0.015)], 0.0675, 0.0025)
    assert s[0] == pytest.approx(0.07) and d[0] == pytest.approx(math.hypot(0.005, 0.015))


def test_a_carriage_stuck_at_the_start_completes_nothing(circle):
    stuck = np.tile(circle.start_xy_m, (circle.n_samples, 1))
    m = path_metrics(circle, stuck + [1e-9, 0.0])  # a hair off the point so the circle test is defined
    assert m["max_contour_error_m"] < 1e-8  # the old measure: "on the path"
    assert m["fraction_completed"] == 0.0 and not m["follows"]
    # when the reference is opposite, the window's nearest end is (pi R - w) of arc away
    w = 0.005
    assert m["max_windowed_contour_error_m"] == pytest.approx(2 * R * math.sin((math.pi * R - w) / (2 * R)), abs=3e-5)
    assert m["follow_warning"].startswith("the carriage did not follow the circle: it completed 0% of the path's")


def test_following_runs_complete_the_path(circle, square):
    for path in (circle, square):
        f = follow_check(path, path.xy_m)
        assert f["fraction_completed"] == pytest.approx(1.0) and f["follows"] and f["warning"] is None
        assert f["max_windowed_contour_error_m"] < 1e-12
        # late by 50 ms (1.5 mm at 30 mm/s): still on the path and within the window
        late = np.vstack([np.repeat(path.xy_m[:1], 50, axis=0), path.xy_m[:-50]])
        assert windowed_contour_error(path, late).max() < 1e-12
        assert arc_length_reached(path, late)[-1] == pytest.approx(path.s_m[-51], abs=1e-4)


def _reached_one_point_at_a_time(path, xy, w=0.005):
    """The recurrence as it is defined: each sample's nearest point within [s, s + w] of the reach so far."""
    step = float(np.max(np.abs(np.diff(path.s_m))))
    ks = np.unique(np.append(np.arange(0, path.n_samples, max(1, int(0.1 * w / step))), path.n_samples - 1))
    reached, s = np.empty(ks.size), 0.0
    for j, k in enumerate(ks):
        _, near = nearest_in_window(path, xy[k : k + 1], s + 0.5 * w, 0.5 * w)
        s = max(s, float(near[0]))
        reached[j] = s
    return reached[np.searchsorted(ks, np.arange(path.n_samples), side="right") - 1]


def test_the_reach_solved_all_at_once_is_the_one_point_at_a_time_recurrence(circle, square):
    rng = np.random.default_rng(5)
    for path in (circle, square):
        ref, n = path.xy_m, path.n_samples
        runs = {"on the path": ref, "noisy": ref + rng.normal(0.0, 2e-4, ref.shape),
                "late by 300 samples": np.vstack([np.repeat(ref[:1], 300, axis=0), ref[:-300]]),
                "stuck": np.repeat(ref[:1], n, axis=0), "stops halfway": np.where(
                    np.arange(n)[:, None] < n // 2, ref, ref[n // 2]), "off by 4 mm": ref + 0.004,
                "backwards": ref[::-1], "far noise": ref + rng.normal(0.0, 3e-3, ref.shape)}
        for name, xy in runs.items():
            np.testing.assert_allclose(arc_length_reached(path, xy), _reached_one_point_at_a_time(path, xy),
                                       rtol=0, atol=1e-15, err_msg=f"{path.kind}, {name}")


def test_stopping_at_a_corner_is_half_a_square(square):
    k = int(np.flatnonzero(square.s_m >= 0.06)[0])
    xy = np.vstack([square.xy_m[:k], np.repeat(square.xy_m[k : k + 1], square.n_samples - k, axis=0)])
    assert fraction_completed(square, xy) == pytest.approx(0.5, abs=1e-9)
    assert not follow_check(square, xy)["follows"]


def test_the_energy_lqr_run_is_flagged():
    params = GantryParams()
    designs = Design.of(None, params)
    path = build_path(params, "circle", 10.0)
    import twin

    result = twin.run(twin.Machine(params), designs.controller("lqr-energy"), path, allow_unstable=True)
    summary = result.to_dict()
    assert summary["follows"] is False and summary["fraction_completed"] < 0.05
    assert "did not follow the circle" in summary["warning"]
    assert summary["max_windowed_contour_error_mm"] > 15.0
    # the text withholds the contour error of a carriage that stayed at its start (it is "on" the circle)
    assert "contour error withheld (does not follow)" in result.text() and "max contour error" not in result.text()


def test_bad_inputs_are_refused(circle):
    with pytest.raises(TwinError, match=r"xy must match the path's samples \(\d+, 2\); got \(3, 2\)"):
        fraction_completed(circle, np.zeros((3, 2)))
    with pytest.raises(TwinError, match=r"window_m must be a positive number of m; got 0"):
        arc_length_reached(circle, circle.xy_m, window_m=0)
