"""Closed loop on the twin: against the linear model, saturation, delay, determinism, the CLI."""

import json

import numpy as np
import pytest
from _helpers import run_one

from twin.api import build_path
from twin.loop.closedloop import run_closed_loop
from twin.loop.lineartwin import simulate_linear
from twin.loop.registry import BASELINE_MAX_OVERSHOOT_PERCENT, CONTROLLERS, Design
from twin.machine.params import GantryParams
from twin.paths import step_path


@pytest.fixture(scope="module")
def designs():
    return Design.of(None, GantryParams())


def _one_rad_step(params):
    r = params.x.m_per_rad
    return step_path("both", 1.0 * r, (0.0, 0.0), params.sim.servo_period_s, settle_s=0.3)


def _linear_step(designs, params, path):
    K, N = designs.controller("pole-placement").linear_gains()
    ds = designs.designs
    return simulate_linear(ds.A, ds.B, ds.C, K, N, path, (params.x.m_per_rad, params.y.m_per_rad))


def test_pole_placement_step_matches_the_linear_model_without_friction(designs):
    p = GantryParams().without_friction()
    path = _one_rad_step(p)
    traj, _ = run_one(p, designs, "pole-placement", path)
    lin = _linear_step(designs, p, path)
    diff_rad = (traj.xy_m - lin) / p.x.m_per_rad
    assert np.max(np.abs(diff_rad)) < 0.02  # 2 % of the 1 rad step
    # and the step really happened: within 1 % of the target at the end
    assert np.all(np.abs(traj.theta_rad[-1] - 1.0) < 0.01)


def test_friction_makes_the_twin_differ_from_the_linear_model_by_a_bounded_amount(designs):
    p = GantryParams()
    path = _one_rad_step(p)
    traj, _ = run_one(p, designs, "pole-placement", path)
    lin = _linear_step(designs, p, path)
    diff_rad = np.max(np.abs((traj.xy_m - lin) / p.x.m_per_rad), axis=0)
    # Bound: the Coulomb breakaway command over the position gain is the largest
    # error a P-type loop can sustain against friction (eq. of a stuck carriage).
    d = p.derived()
    K_d = np.array(designs.pole_placement.K_d)
    breakaway_v = np.array([d.x.breakaway_v, d.y.breakaway_v])  # nut drag and guides together
    stuck_rad = breakaway_v / np.array([K_d[0, 1], K_d[1, 3]])
    assert np.all(diff_rad > 0.02)  # friction is visible: more than the frictionless mismatch
    assert np.all(diff_rad < 2.0 * stuck_rad)


def test_command_never_exceeds_the_limit(designs):
    from controllers.runtime import StateFeedback

    p = GantryParams()
    path = step_path("both", 0.02, (0.0, 0.0), p.sim.servo_period_s, settle_s=0.2)  # 20 mm: saturates
    traj, summary = run_one(p, designs, "pole-placement", path)
    assert np.max(np.abs(traj.u_v)) <= 10.0
    assert summary["max_command_v"] == pytest.approx(10.0)
    assert 0 < traj.saturated_fraction < 1
    # A controller with no clamp of its own: the actuator still saturates at 10 V.
    d = designs.pole_placement
    free = StateFeedback(d.K_d, d.N_d, p.sim.servo_period_s, u_limit_v=float("inf"))
    traj2 = run_closed_loop(p, free, path, name="unclamped")
    assert np.max(np.abs(traj2.u_demand_v)) > 10.0
    assert np.max(np.abs(traj2.u_v)) <= 10.0
    # Same motion as the clamped controller: the physics saw the same saturated commands.
    np.testing.assert_allclose(traj2.xy_m, traj.xy_m, atol=1e-9)


def test_a_one_tick_command_delay_is_the_controller_one_period_late(designs):
    p = GantryParams()
    T = p.sim.servo_period_s
    late = p.replace_axis("x", command_delay_s=T).replace_axis("y", command_delay_s=T)
    path = build_path(p, "circle", 5.0)
    a, _ = run_one(p, designs, "servo-designed", path)
    b, _ = run_one(late, designs, "servo-designed", path)
    assert not np.array_equal(a.xy_m, b.xy_m)
    # The same loop with the command held one tick before the drive sees it, tick by tick.
    from twin.machine.sim import Twin

    ref, _ = run_one(late, designs, "servo-designed", path)
    tw = Twin(p, seed=0)
    tw.set_state(np.asarray(path.start_xy_m) / p.x.m_per_rad)
    held = np.vstack([np.zeros((1, 2)), ref.u_v[:-1]])
    for u in held[:400]:
        tw.tick(u)
    np.testing.assert_allclose(tw.rotor_angle_rad(), ref.theta_rad[400], rtol=0, atol=1e-12)
    # The delayed loop tracks a little worse, not wildly.
    ea, eb = np.abs(a.error_xy_m).max(), np.abs(b.error_xy_m).max()
    assert ea < eb < 1.5 * ea


def test_same_seed_is_bit_identical_and_another_seed_is_not(designs):
    p = GantryParams()
    path = build_path(p, "circle", 5.0)
    a, _ = run_one(p, designs, "pole-placement", path, seed=3)
    b, _ = run_one(p, designs, "pole-placement", path, seed=3)
    c, _ = run_one(p, designs, "pole-placement", path, seed=4)
    assert np.array_equal(a.xy_m, b.xy_m) and np.array_equal(a.u_v, b.u_v)
    assert not np.array_equal(a.u_v, c.u_v)


def test_baseline_search_respects_the_overshoot_limit(designs):
    for rows, gains in zip(designs.baseline.search, (designs.baseline.gains.x, designs.baseline.gains.y)):
        rows = np.array(rows)
        chosen = gains.P_GAIN
        row = rows[rows[:, 0] == chosen][0]
        assert row[1] <= BASELINE_MAX_OVERSHOOT_PERCENT
        allowed = rows[rows[:, 1] <= BASELINE_MAX_OVERSHOOT_PERCENT]
        assert row[2] == allowed[:, 2].min()


def test_designed_gains_beat_a_deliberately_weak_loop_on_a_circle(designs):
    """A sanity check of the metrics against the physics: more gain, less lag."""
    p = GantryParams()
    path = build_path(p, "circle", 10.0)
    _, strong = run_one(p, designs, "pole-placement", path)
    _, weak = run_one(p, designs, "lqr-energy", path)
    assert strong["fit_percent"]["x"] > 90 and strong["fit_percent"]["y"] > 90
    assert weak["fit_percent"]["x"] < 50


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_twin_run_json_works_for_every_controller(run_cli, controller):
    code, out, err = run_cli("run", "--controller", controller, "--path", "circle", "--size-mm", "10", "--json", "--no-rrd")
    assert code == 0, err
    res = json.loads(out)
    assert set(res["fit_percent"]) == {"x", "y"}
    assert res["rrd"] is None and res["controller"] == controller
    assert res["max_contour_error_mm"] >= 0 and res["max_command_v"] <= 10.0


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--controller", "pid"], r"unknown controller 'pid'; expected one of pole-placement"),
        (["--path", "oval"], r"unknown path 'oval'; expected one of step, circle, square"),
        (["--size-mm", "0"], r"size must be a positive finite number of mm; got 0.0"),
        (["--size-mm", "-5"], r"size must be a positive finite number of mm; got -5.0"),
        (["--feed-mm-s", "0"], r"feed must be a positive finite number of mm/s; got 0.0"),
        (["--feed-mm-s", "nan"], r"argument --feed-mm-s: 'nan' is not finite"),
        (["--size-mm", "200"], r"circle of radius 200 mm from \(0, 0\) mm leaves the X travel \[-150, 150\] mm"),
        (["--path", "square", "--size-mm", "120"], r"leaves the Y travel \[-100, 100\] mm"),
        (["--size-mm", "ten"], r"argument --size-mm: 'ten' is not a number"),
    ],
    ids=["controller", "path", "zero-size", "negative-size", "zero-feed", "nan-feed", "circle-travel", "square-travel", "not-a-number"],
)
def test_twin_run_bad_input_is_one_line_exit_2(run_cli, argv, message):
    import re

    code, out, err = run_cli("run", "--no-rrd", *argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]), err
