"""The look-ahead planner: analytic move times, limits over random programs, tolerance, stops, dwell, queue."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from twin.errors import PathError, TwinError
from twin.gcode import PlannerConfig, load_program, machine_limits, plan_program
from twin.gcode.profile import scurve_time_s
from twin.machine.params import GantryParams
from twin.paths import trapezoid_time_s
from twin.paths.geometry import contour_error

PARAMS = GantryParams()
T = PARAMS.sim.servo_period_s


def plan(text, kind="trapezoid", **kw):
    return plan_program(load_program("t.ngc", text=text), PARAMS, PlannerConfig(kind=kind, **kw))


# --- single moves against the analytic times -------------------------------------------------


@pytest.mark.parametrize("L_mm, F_mm_min", [(20, 1800), (50, 3000), (2, 600), (0.3, 1800)])
def test_a_line_from_rest_takes_the_trapezoid_time(L_mm, F_mm_min):
    L, F, a = L_mm * 1e-3, F_mm_min * 1e-3 / 60, 0.5
    p = plan(f"G1 X{L_mm} F{F_mm_min}\n")
    expect = trapezoid_time_s(L, F, a)  # L/F + F/a, or 2 sqrt(L/a) when F is not reached
    if L >= F * F / a:
        assert expect == pytest.approx(L / F + F / a)
    assert p.cycle_time_s == pytest.approx(expect, rel=0.01)
    assert p.reference.xy_m[-1] == pytest.approx([L, 0.0], abs=1e-12)


@pytest.mark.parametrize("L_mm, F_mm_min, j", [(20, 1800, 20.0), (50, 3000, 5.0), (5, 1800, 20.0)])
def test_a_line_from_rest_takes_the_analytic_s_curve_time(L_mm, F_mm_min, j):
    L, F, a = L_mm * 1e-3, F_mm_min * 1e-3 / 60, 0.5
    p = plan(f"G1 X{L_mm} F{F_mm_min}\n", kind="scurve", jerk_m_s3=j)
    assert p.cycle_time_s == pytest.approx(L / F + F / a + a / j, rel=0.01)
    assert scurve_time_s(L, F, a, j) == pytest.approx(L / F + F / a + a / j)


def test_a_short_s_curve_move_takes_four_jerk_ramps():
    # Too short to reach the acceleration: the peak speed vp satisfies L = 2 vp sqrt(vp / j), T = 4 sqrt(vp / j).
    L, j = 0.2e-3, 20.0
    vp = (L * L * j / 4.0) ** (1.0 / 3.0)
    assert math.sqrt(vp * j) < 0.5  # the acceleration limit is indeed not reached
    p = plan("G1 X0.2 F1800\n", kind="scurve", jerk_m_s3=j)
    assert p.cycle_time_s == pytest.approx(4.0 * math.sqrt(vp / j), rel=0.01)


def test_a_rapid_runs_at_the_machine_s_top_speed():
    lim = machine_limits(PARAMS, PlannerConfig())
    vx = PARAMS.x.K_M * PARAMS.drive.command_limit_v * PARAMS.x.lead_m / (2 * math.pi)
    assert lim.speed_m_s[0] == pytest.approx(vx) and vx == pytest.approx(0.2053, abs=1e-4)
    p = plan("G0 X100\n")
    assert p.reference.speed_m_s.max() == pytest.approx(vx, rel=1e-9)
    assert p.cycle_time_s == pytest.approx(trapezoid_time_s(0.1, vx, 0.5), rel=1e-3)


def test_feeds_above_the_machine_are_clamped_and_reported():
    p = plan("G1 X50 F30000\nG1 X50 Y50 F600\n")
    lim = machine_limits(PARAMS, PlannerConfig())
    assert p.clamped_feeds == ((1, pytest.approx(0.5), pytest.approx(lim.speed_m_s[0])),)
    assert p.reference.speed_m_s.max() <= lim.speed_m_s[0] * (1 + 1e-12)
    assert p.to_dict()["clamped_feeds"][0]["line"] == 1


# --- limits and tolerance over random programs ----------------------------------------------


@st.composite
def programs(draw):
    lines = [draw(st.sampled_from(["G64 P0.02", "G64 P0.005 Q0.002", "G61", "G61.1", "G64 P0.1"]))]
    x, y = 0.0, 0.0
    for _ in range(draw(st.integers(2, 7))):
        feed = draw(st.sampled_from([300, 1200, 3000, 9000]))
        if draw(st.booleans()):
            ang = draw(st.floats(0, 2 * math.pi))
            L = draw(st.floats(0.2, 15.0))
            x, y = x + L * math.cos(ang), y + L * math.sin(ang)
            lines.append(f"G1 X{x:.6f} Y{y:.6f} F{feed}")
        else:
            r = draw(st.floats(0.5, 10.0))
            a0 = draw(st.floats(0, 2 * math.pi))
            sweep = draw(st.floats(0.2, 5.5))
            cw = draw(st.booleans())
            i, j = -r * math.cos(a0), -r * math.sin(a0)  # centre relative to the start (G91.1)
            cx, cy = x + i, y + j
            a1 = a0 - sweep if cw else a0 + sweep
            x, y = cx + r * math.cos(a1), cy + r * math.sin(a1)
            lines.append(f"{'G2' if cw else 'G3'} X{x:.6f} Y{y:.6f} I{i:.6f} J{j:.6f} F{feed}")
        if draw(st.integers(0, 5)) == 0:
            lines.append("G4 P0.01")
    return "\n".join(lines) + "\n"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=programs(), kind=st.sampled_from(["trapezoid", "scurve"]))
# Two lines collinear up to the 6th decimal: a corner of ~1e-8 rad (1 - cos underflowed once).
@example(text="G64 P0.02\nG1 X2.581987 Y-3.055052 F300\nG1 X4.155385 Y-4.916724 F1200\nG4 P0.01\n", kind="trapezoid")
def test_random_programs_stay_within_the_limits_and_the_tolerance(text, kind):
    p = plan(text, kind=kind)
    ref = p.reference
    lim = p.limits
    V, A, J = np.array(lim.speed_m_s), np.array(lim.accel_m_s2), np.array(lim.jerk_m_s3)
    assert np.all(np.abs(ref.v_m_s) <= V * (1 + 1e-9))
    assert np.all(np.abs(ref.a_m_s2) <= A * (1 + 1e-9))
    # What the servo loop sees: the velocity change per period.
    dv = np.abs(np.diff(ref.v_m_s, axis=0)) / T
    assert np.all(dv <= A * (1 + 1e-6) + 1e-9)
    if kind == "scurve":
        # The speed along the path is C1 with bounded jerk: its second difference is a mean of the
        # tangential jerk, at most J / max|u_i| <= sqrt(2) J on a line and J on an arc.
        sp = ref.speed_m_s
        d2 = np.abs(sp[2:] - 2 * sp[1:-1] + sp[:-2]) / T**2
        assert np.all(d2 <= math.sqrt(2) * J.min() * (1 + 1e-6) + 1e-6)
        # Where the path is straight, each axis's jerk is within its limit.
        v = ref.v_m_s
        straight = np.abs(v[:-2, 0] * v[2:, 1] - v[:-2, 1] * v[2:, 0]) <= 1e-15
        d2v = np.abs(v[2:] - 2 * v[1:-1] + v[:-2]) / T**2
        assert np.all(d2v[straight] <= J * (1 + 1e-6) + 1e-6)
    # Within the G64 tolerance (P, or Q for merged lines) of the programmed path; on it in G61 / G61.1.
    first = text.split("\n")[0]
    tol = 0.0
    if first.startswith("G64"):
        words = dict((w[0], float(w[1:])) for w in first.split()[1:])
        tol = max(words.get("P", 0.0), words.get("Q", 0.0)) * 1e-3
    dev = contour_error(ref.geometry, ref.xy_m).distance_m
    assert dev.max() <= tol + 1e-9
    # It starts at rest at the start and ends at rest at the programmed end.
    assert np.all(ref.xy_m[0] == ref.start_xy_m) and np.allclose(ref.xy_m[-1], p.program.end_xy_m, atol=1e-12)
    assert ref.speed_m_s[0] == 0.0 and ref.speed_m_s[-1] == 0.0


# --- modes ------------------------------------------------------------------------------------


SQUARE = "G1 X20 F1800\nY20\nX0\nY0\n"


def test_exact_stop_stops_at_every_block_and_blending_does_not():
    stop = plan("G61.1\n" + SQUARE)
    blend = plan("G64 P0.05\n" + SQUARE)
    exact_path = plan("G61\n" + SQUARE)
    for p in (stop, exact_path):  # square corners are not tangent: both stop
        changes = np.flatnonzero(np.diff(p.block_index) != 0)
        assert np.all(p.reference.speed_m_s[changes[1:-1]] < 0.5 * 0.5 * T * 2)
    assert blend.cycle_time_s < stop.cycle_time_s
    corner_speed = blend.reference.speed_m_s[np.argmin(np.hypot(*(blend.reference.xy_m - [0.02, 0.0]).T))]
    # The blend through a 90 deg corner within 0.05 mm: radius 0.05 cos45/(1-cos45) mm, speed sqrt(0.866 a r).
    r = 0.05e-3 * math.cos(math.pi / 4) / (1 - math.cos(math.pi / 4))
    assert corner_speed == pytest.approx(math.sqrt(math.sqrt(0.75) * 0.5 * r), rel=0.02)
    assert stop.cycle_time_s == pytest.approx(4 * trapezoid_time_s(0.02, 0.03, 0.5), rel=0.01)


def test_tangent_line_arc_junctions_do_not_stop_even_in_g61():
    p = plan("G61\nG1 X10 F600\nG3 X15 Y5 I0 J5\nG1 Y15\n")  # tangent: no stop in exact-path mode
    v = p.reference.speed_m_s
    for corner in ([0.01, 0.0], [0.015, 0.005]):
        k = np.argmin(np.hypot(*(p.reference.xy_m - corner).T))
        assert v[k] == pytest.approx(0.01, rel=1e-6)
    assert p.cycle_time_s == pytest.approx(trapezoid_time_s(0.02 + math.pi * 0.0025, 0.01, 0.5), rel=1e-3)


def test_arc_speed_is_limited_by_the_centripetal_acceleration():
    p = plan("G2 X0 Y0 I1 J0 F6000\n")  # R = 1 mm at 100 mm/s requested
    v_arc = math.sqrt(math.sqrt(0.75) * 0.5 * 1e-3)
    assert p.reference.speed_m_s.max() == pytest.approx(v_arc, rel=1e-9)
    acc = np.hypot(*p.reference.a_m_s2.T)
    assert acc.max() <= 0.5 * (1 + 1e-9)


def test_dwell_holds_for_its_time():
    a = plan("G1 X10 F600\nG4 P0.5\nG1 X20\n")
    b = plan("G1 X10 F600\nG1 X20\n")
    assert a.cycle_time_s > b.cycle_time_s + 0.5  # and the stop at the dwell costs time too
    at = np.all(a.reference.xy_m == [0.01, 0.0], axis=1)
    assert at.sum() * T == pytest.approx(0.5, abs=2 * T)
    assert a.cycle_time_s == pytest.approx(2 * trapezoid_time_s(0.01, 0.01, 0.5) + 0.5, rel=1e-6)


def test_a_shallow_look_ahead_queue_slows_a_run_of_short_segments():
    # 400 segments of 0.1 mm, each turning 0.2 deg (a polygonised arc), at 50 mm/s. The blends
    # join into arcs, where the tangential acceleration is half the limit (0.25 m/s^2): stopping
    # from 50 mm/s takes 5 mm, 50 segments; a queue of 4 pieces sees 0.4 mm ahead.
    pts, x, y, ang = [], 0.0, 0.0, 0.0
    for _ in range(400):
        ang += math.radians(0.2)
        x, y = x + 0.1 * math.cos(ang), y + 0.1 * math.sin(ang)
        pts.append(f"X{x:.6f} Y{y:.6f}")
    text = "G64 P0.01 Q0\nG1 F3000 " + "\n".join(pts) + "\n"
    deep = plan(text, lookahead=200)
    shallow = plan(text, lookahead=4)
    assert deep.reference.speed_m_s.max() == pytest.approx(0.05, rel=1e-6)
    assert shallow.reference.speed_m_s.max() <= math.sqrt(2 * 0.25 * 4 * 0.1e-3) * 1.01
    assert shallow.cycle_time_s > 3 * deep.cycle_time_s


def test_naive_cam_merge_within_q():
    # Collinear-ish small segments within Q merge into one line: no slow-downs at the joints.
    pts = "\n".join(f"X{i * 0.5:.3f} Y{(0.001 if i % 2 else 0.0):.4f}" for i in range(1, 41))
    merged = plan("G64 P0.01 Q0.005\nG1 F1800\n" + pts + "\n")
    assert merged.n_pieces == 1
    assert merged.cycle_time_s == pytest.approx(trapezoid_time_s(0.02, 0.03, 0.5), rel=1e-3)
    assert contour_error(merged.reference.geometry, merged.reference.xy_m).distance_m.max() <= 0.005e-3 + 1e-12


def test_placement_and_travel_refusal():
    prog = load_program("p.ngc", text="G0 X0 Y0\nG1 X140 F600\nG1 Y10\n", origin_xy_m=(0.02, 0.0))
    assert prog.blocks[0].start_m == pytest.approx([0.0, 0.0]) and prog.blocks[0].end_m == pytest.approx([0.02, 0.0])
    with pytest.raises(PathError, match=r"^p\.ngc:2: G1 leaves the X travel \[-150, 150\] mm by 10 mm \(reaches 160 mm\)$"):
        plan_program(prog, PARAMS)
    # The arc's end points are inside; its bulge is not.
    with pytest.raises(PathError, match=r"^q\.ngc:3: G2 leaves the Y travel \[-100, 100\] mm by 2 mm \(reaches 102 mm\)"):
        plan_program(load_program("q.ngc", text="G0 X0 Y97\nG1 X10 F600\nG2 X20 Y97 I5 J0\n"), PARAMS)


def test_bad_planner_settings_are_refused():
    with pytest.raises(TwinError, match="unknown planner 'spline'"):
        PlannerConfig(kind="spline")
    with pytest.raises(TwinError, match="planner accel must be a positive finite number of mm/s\\^2; got -1000"):
        PlannerConfig(accel_m_s2=-1.0)
    for bad in (1, 100_001, 10**12, True, 2.5):
        with pytest.raises(TwinError, match="lookahead must be a whole number of pieces from 2 to 100,000"):
            PlannerConfig(lookahead=bad)
    with pytest.raises(TwinError, match="program origin must be a finite pair"):
        load_program("x.ngc", text="G1 X1 F100\n", origin_xy_m=(math.nan, 0.0))
    with pytest.raises(TwinError, match=r"x\.ngc:1: the program has no XY motion"):
        plan_program(load_program("x.ngc", text="G4 P1\n"), PARAMS)


@settings(max_examples=200, deadline=None)
@given(v0=st.floats(0.0, 0.3), L=st.floats(1e-7, 0.1), a=st.floats(0.05, 5.0), j=st.floats(1.0, 500.0))
@example(v0=9.678127336160148e-283, L=0.0625, a=1.0, j=1.0)  # a speed so small that p**3 underflows
@example(v0=0.0, L=1e-7, a=0.5, j=20.0)
def test_the_closed_form_reach_covers_exactly_its_distance(v0, L, a, j):
    from twin.gcode.profile import reach_m_s, scurve_change_distance_m

    v1 = reach_m_s(v0, L, a, j)
    assert v1 >= v0
    # Recomputing the distance from v1 - v0 loses what rounding v1 lost (one ulp of v1 in dv).
    slack = (v0 + v1) * math.sqrt(4 * math.ulp(v1) / j)
    assert scurve_change_distance_m(v0, v1, a, j) == pytest.approx(L, rel=1e-9, abs=slack + 1e-15)


def test_the_drive_s_current_limit_caps_the_acceleration():
    from twin.gcode import drive_limits

    speed, accel = drive_limits(PARAMS)
    d = PARAMS.derived().x
    # Independently: K_t I_peak from the parameters, the friction torques and the inertia from the parts.
    ax = PARAMS.x
    r = ax.lead_m / (2 * math.pi)
    torque = ax.torque_constant_n_m_per_a * ax.peak_current_a
    friction = ax.coulomb_n * r + ax.nut_drag_torque_n_m
    assert accel[0] == pytest.approx((torque - friction) / d.inertia_kg_m2 * r, rel=1e-9)
    assert accel[0] > 10.0 and speed[0] == pytest.approx(0.2053, abs=1e-4)
    # A peak current low enough to bind (0.4 m/s^2 left after friction): an X line takes the trapezoid time at 0.4.
    scale = 0.4 / accel[0]
    weak = PARAMS.replace_axis("x", peak_current_a=ax.peak_current_a * scale
                               + friction / ax.torque_constant_n_m_per_a * (1 - scale))
    _, a_weak = drive_limits(weak)
    assert a_weak[0] == pytest.approx(0.4, rel=1e-6)
    p = plan_program(load_program("w.ngc", text="G1 X20 F1800\n"), weak, PlannerConfig())
    assert p.limits.accel_m_s2 == (pytest.approx(0.4, rel=1e-6), 0.5)
    assert p.cycle_time_s == pytest.approx(trapezoid_time_s(0.02, 0.03, 0.4), rel=1e-6)
    assert p.to_dict()["planner"]["drive_accel_mm_s2"]["x"] == pytest.approx(400.0, rel=1e-6)
