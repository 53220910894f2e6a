"""The physical drive train: each part against an independent reference (an analytic formula, a second method).

Payload and the identified T_M, the current limit and the peak acceleration, the axial mode, backlash,
lead, pitch and squareness errors, scale feedback, the three drive modes, the reduced model against the
full one, and the parameter file's refusals.
"""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from conftest import STATED_MODEL_MACHINES

from twin.errors import ParamsError
from twin.identification import identify, run_experiment
from twin.machine.linearise import full_model, linearise
from twin.machine.params import (
    GantryParams,
    GeometryParams,
    LoadParams,
    load_params,
    params_from_dict,
)
from twin.machine.sim import Twin


def _lumped_inertia(p: GantryParams, axis: str, payload_kg: float) -> float:
    """Rotor + screw + every translating mass the screw drives, times (lead/2π)², from the parts."""
    x, y = p.x, p.y
    r = p.axis(axis).lead_m / (2 * math.pi)
    if axis == "x":
        m = x.carriage_mass_kg + y.carriage_mass_kg + y.motor_mass_kg + y.screw_mass_kg + payload_kg
        return x.rotor_inertia_kg_m2 + x.screw_inertia_kg_m2 + m * r * r
    return y.rotor_inertia_kg_m2 + y.screw_inertia_kg_m2 + (y.carriage_mass_kg + payload_kg) * r * r


# ------------------------------------------------------------------ masses and drives


def test_payload_slows_the_identified_drive_by_the_inertia_ratio():
    """A velocity-loop drive: T_M = J/(K_p K_t) grows with the inertia, K_M (the speed scale) stays."""
    base = GantryParams()
    loaded = dataclasses.replace(base, load=LoadParams(payload_kg=20.0))
    m0 = identify(run_experiment(base, "prbs", 10.0, seed=1), params=base)
    m1 = identify(run_experiment(loaded, "prbs", 10.0, seed=1), params=loaded)
    for i, ax in enumerate("xy"):
        ratio = _lumped_inertia(base, ax, 20.0) / _lumped_inertia(base, ax, 0.0)
        assert ratio > 1.3  # a real change: 1.38 on X, 1.49 on Y
        assert m1.T_M[i] / m0.T_M[i] == pytest.approx(ratio, rel=0.02)
        assert m1.K_M[i] / m0.K_M[i] == pytest.approx(1.0, abs=0.01)
    # The twin's own first-order model says the same.
    d0, d1 = base.derived(), loaded.derived()
    assert d1.x.T_M / d0.x.T_M == pytest.approx(_lumped_inertia(base, "x", 20.0) / _lumped_inertia(base, "x", 0.0),
                                                 rel=1e-3)


def test_current_limit_caps_the_acceleration_at_torque_limit_over_inertia():
    """A 0 → 10 V step asks more torque than 3 A × 0.07 N m/A: the carriage accelerates at τ_max r / J."""
    p = GantryParams().without_friction().without_noise()
    limited = p.replace_axis("x", peak_current_a=3.0).replace_axis("y", peak_current_a=3.0)
    tw, free = Twin(limited, seed=0), Twin(p, seed=0)
    v, vf = [], []
    for _ in range(1500):  # 15 ms at the physics rate, where the axial modes' ringing averages out
        tw.step((10.0, 10.0), 1)
        free.step((10.0, 10.0), 1)
        v.append(tw.carriage_speed_m_s().copy())
        vf.append(free.carriage_speed_m_s().copy())
    t = np.arange(1, 1501) * 1e-4
    window = (t > 0.003) & (t < 0.013)
    a = np.polyfit(t[window], np.array(v)[window], 1)[0]  # least-squares slope per axis
    a_free = np.polyfit(t[window], np.array(vf)[window], 1)[0]
    for i, ax in enumerate("xy"):
        tau_max = 3.0 * 0.07
        r = p.axis(ax).lead_m / (2 * math.pi)
        expected = tau_max / _lumped_inertia(p, ax, 0.0) * r
        assert a[i] == pytest.approx(expected, rel=0.01)
        assert a_free[i] > 1.2 * a[i]  # without the limit the same step accelerates harder


# ------------------------------------------------------------------ the screw


def _free_vibration(p: GantryParams, axis: int, deflection_m=1e-6, duration_s=0.02):
    """Screw deflection after releasing the carriage 1 µm off its nut, sampled every physics step."""
    tw = Twin(p, seed=0)
    tw.data.qpos[tw.carriage_qpos_index[axis]] += deflection_m
    mujoco.mj_forward(tw.model, tw.data)
    out = []
    for _ in range(int(round(duration_s / tw.timestep_s))):
        tw.step((0.0, 0.0), 1)
        out.append(tw.screw_deflection_m()[axis])
    return np.array(out), tw.timestep_s


@pytest.mark.parametrize("axis", [0, 1], ids=["x", "y"])
def test_axial_mode_rings_at_the_analytic_two_mass_frequency(axis):
    """Free vibration: the carriage against the rotor on the screw's spring, f = sqrt(K (1/m + r²/J_rot))/2π."""
    p = GantryParams().without_friction().without_noise()
    ax = p.axis("xy"[axis])
    # The analytic reference from the parts: E·A/L of the root section, nut and bearing in series.
    shaft = 206e9 * math.pi * ax.screw_root_diameter_m**2 / 4 / ax.screw_loaded_length_m
    K = 1 / (1 / shaft + 1 / ax.nut_stiffness_n_m + 1 / ax.bearing_stiffness_n_m)
    x, y = p.x, p.y
    m = (x.carriage_mass_kg + y.carriage_mass_kg + y.motor_mass_kg + y.screw_mass_kg) if axis == 0 else y.carriage_mass_kg
    r = ax.lead_m / (2 * math.pi)
    f_analytic = math.sqrt(K * (1 / m + r * r / (ax.rotor_inertia_kg_m2 + ax.screw_inertia_kg_m2))) / (2 * math.pi)
    assert 300 < f_analytic < 1000  # a few hundred Hz
    z, h = _free_vibration(p, axis)
    crossings = np.flatnonzero(np.diff(np.sign(z)) != 0)
    # Linear interpolation of the zero crossings; half a period between neighbours.
    t = (crossings + z[crossings] / (z[crossings] - z[crossings + 1])) * h
    f_measured = 1.0 / (2.0 * np.mean(np.diff(t)))
    assert f_measured == pytest.approx(f_analytic, rel=0.05)
    assert f_measured == pytest.approx(f_analytic, rel=0.005)  # much closer than asked: the step is pre-warped
    # It decays: damped by the screw (ζ = 0.03) and the drive's velocity loop on the rotor.
    peaks = np.array([np.max(np.abs(z[i:j])) for i, j in zip(crossings[:-2:2], crossings[2::2])])
    zeta = -np.log(peaks[-1] / peaks[0]) / (2 * math.pi * (len(peaks) - 1))
    assert ax.axial_damping_ratio < zeta < 3 * ax.axial_damping_ratio


def test_backlash_is_lost_motion_at_the_carriage_and_invisible_at_the_motor_encoder():
    """A motor-encoder position loop on a slow back-and-forth: the carriage lags by the backlash on reversal."""
    beta = 20e-6
    base = GantryParams().without_noise()
    loose = base.replace_axis("x", backlash_m=beta)
    r = base.x.m_per_rad
    n = 1200
    t = np.arange(n) * 1e-3
    ref_m = np.where(t < 0.6, 0.01 * t, 0.01 * (1.2 - t))  # 10 mm/s out for 6 mm, then back
    runs = {}
    for name, p in (("tight", base), ("loose", loose)):
        tw = Twin(p, seed=0)
        enc, carriage, nut = [], [], []
        for k in range(n):
            th = tw.read_feedback()
            tw.tick((20.0 * (ref_m[k] / r - th[0]), 0.0))  # P loop, 20 V/rad, on the motor encoder
            enc.append(th[0])
            carriage.append(tw.carriage_position_m()[0])
            nut.append(tw.nut_position_m()[0])
        runs[name] = np.array(enc), np.array(carriage), np.array(nut)
    enc_l, car_l, nut_l = runs["loose"]
    enc_t, car_t, _ = runs["tight"]
    going, back = slice(400, 580), slice(1000, 1180)  # steady travel in each direction
    gap_going, gap_back = np.mean((car_l - nut_l)[going]), np.mean((car_l - nut_l)[back])
    lost = gap_back - gap_going
    assert lost == pytest.approx(beta, rel=0.05)
    # The same reversal seen by the tool against the machine without backlash: β/2 behind each way.
    assert np.mean((car_l - car_t)[going]) == pytest.approx(-beta / 2, rel=0.05)
    assert np.mean((car_l - car_t)[back]) == pytest.approx(beta / 2, rel=0.05)
    # The motor encoder does not see it: in steady travel its readings match the tight machine's to a count.
    count = 2 * math.pi / base.x.encoder_counts_per_rev
    for seg in (going, back):
        assert np.max(np.abs(enc_l[seg] - enc_t[seg])) <= count + 1e-12
    assert beta / r > 15 * count  # while the backlash is 16 counts


def test_lead_error_scales_the_travel_and_a_scale_feedback_removes_it():
    """Actual lead = lead (1 + ppm 1e-6): a motor-encoder loop lands long by the ppm, a linear-scale loop does not."""
    ppm = 200.0
    target_m = 0.05
    ends = {}
    for feedback in ("motor", "scale"):
        p = GantryParams().without_friction().without_noise().replace_axis("x", lead_error_ppm=ppm, feedback=feedback)
        tw = Twin(p, seed=0)
        goal = target_m / p.x.m_per_rad  # the controller works at the nominal lead
        for _ in range(1500):
            th = tw.read_feedback()
            tw.tick((np.clip(5.0 * (goal - th[0]), -9.0, 9.0), 0.0))
        ends[feedback] = tw.tool_position_m()[0], tw.rotor_angle_rad()[0] * p.x.m_per_rad
    tool, nominal = ends["motor"]
    assert tool / nominal - 1.0 == pytest.approx(ppm * 1e-6, rel=0.01)  # travel scaled by the ppm
    assert tool - target_m == pytest.approx(target_m * ppm * 1e-6, abs=1.5e-6)  # 10 µm long, to a count
    assert ends["scale"][0] == pytest.approx(target_m, abs=1.5e-6)  # the scale reads the true position


def test_pitch_error_is_a_cyclic_error_of_one_period_per_screw_turn():
    e = 5e-6
    p = GantryParams().without_friction().without_noise().replace_axis("x", pitch_error_m=e)
    tw = Twin(p, seed=0)
    theta, err = [], []
    for _ in range(400):  # 1 V: 25.8 rad/s, about 1.5 screw turns
        tw.tick((1.0, 0.0))
        theta.append(tw.rotor_angle_rad()[0])
        err.append(tw.carriage_position_m()[0] - tw.rotor_angle_rad()[0] * p.x.m_per_rad - tw.screw_deflection_m()[0])
    theta, err = np.array(theta), np.array(err)
    np.testing.assert_allclose(err, e * np.sin(theta), atol=1e-12)
    assert theta[-1] > 2 * math.pi


def test_squareness_skews_the_tool_path_by_the_angle():
    """Positive squareness leans Y toward +X: a pure Y move shifts the tool in X by y sin α (MuJoCo's site agrees)."""
    alpha = 1e-3
    p = dataclasses.replace(GantryParams().without_noise(), geometry=GeometryParams(squareness_rad=alpha))
    tw = Twin(p, seed=0)
    site = tw.model.site("tool_tip").id
    home = tw.data.site_xpos[site].copy()
    goal = 0.05 / p.y.m_per_rad
    for _ in range(1500):
        th = tw.read_feedback()
        tw.tick((np.clip(5.0 * (0.0 - th[0]), -9, 9), np.clip(5.0 * (goal - th[1]), -9, 9)))
    mujoco.mj_forward(tw.model, tw.data)
    xy = tw.tool_position_m()
    carriage = tw.carriage_position_m()
    assert abs(carriage[0]) < 2e-6 and carriage[1] == pytest.approx(0.05, abs=2e-6)  # X held, Y moved 50 mm
    assert xy[0] - carriage[0] == pytest.approx(carriage[1] * math.sin(alpha), rel=1e-9)  # 50 µm toward +X
    assert xy[1] == pytest.approx(carriage[1] * math.cos(alpha), rel=1e-12)
    np.testing.assert_allclose(xy, (tw.data.site_xpos[site] - home)[:2], atol=1e-12)


def test_closed_loop_trajectory_scores_the_tool_and_keeps_the_carriage():
    import twin

    p = dataclasses.replace(GantryParams(), geometry=GeometryParams(squareness_rad=2e-3))
    machine = twin.Machine(p)
    traj = twin.run(machine, twin.design(None, machine=machine).controller("pole-placement"), twin.circle(10.0)).trajectory
    skew = traj.carriage_m[:, 1] * math.sin(2e-3)
    np.testing.assert_allclose(traj.xy_m[:, 0] - traj.carriage_m[:, 0], skew, atol=1e-15)
    assert np.max(np.abs(skew)) > 10e-6  # the tool is 20 µm off the carriage at the top of the circle


# ------------------------------------------------------------------ drive modes


def _with_mode(mode: str) -> GantryParams:
    p = GantryParams()
    return p.replace_axis("x", drive_mode=mode).replace_axis("y", drive_mode=mode)


@pytest.mark.parametrize("mode", ["velocity", "voltage", "current"])
def test_each_drive_mode_with_K_M_and_T_M_realises_the_stated_model(mode):
    p = _with_mode(mode)
    A, B, _, _ = linearise(p)
    A_ref, B_ref, _, _ = p.linear_model()
    assert p.x.K_M == GantryParams().x.K_M and A_ref[0, 0] == pytest.approx(-1 / p.x.T_M)
    nz = A_ref != 0
    np.testing.assert_allclose(A[nz], A_ref[nz], rtol=2e-4)
    nz = B_ref != 0
    np.testing.assert_allclose(B[nz], B_ref[nz], rtol=2e-4)


def test_a_voltage_drive_stated_by_its_constants_has_T_M_J_R_over_Kt_Ke():
    R, Kt, Ke, g = 3.0, 0.07, 0.065, 2.0
    p = GantryParams().replace_axis("x", drive_mode="voltage", winding_resistance_ohm=R, amplifier_gain_v_per_v=g,
                                    torque_constant_n_m_per_a=Kt, back_emf_v_s_per_rad=Ke)
    assert p.x.K_M is None and p.x.T_M is None
    A, B, _, _ = linearise(p.without_friction())
    J = _lumped_inertia(p, "x", 0.0)
    assert -1 / A[0, 0] == pytest.approx(J * R / (Kt * Ke), rel=0.003)  # T_M = J R/(K_t K_e)
    assert B[0, 0] * -1 / A[0, 0] == pytest.approx(g / Ke, rel=0.003)  # K_M = g/K_e: the no-load speed per volt
    heavy = dataclasses.replace(p, x=dataclasses.replace(p.x, carriage_mass_kg=30.0))
    A2, _, _, _ = linearise(heavy.without_friction())
    assert A[0, 0] / A2[0, 0] == pytest.approx(_lumped_inertia(heavy, "x", 0.0) / J, rel=0.003)


def test_a_current_drive_stated_by_its_constants_has_T_M_J_over_b():
    b, gi, Kt = 2e-4, 0.5, 0.07
    p = GantryParams().replace_axis("y", drive_mode="current", amplifier_gain_a_per_v=gi,
                                    motor_damping_n_m_s_per_rad=b, torque_constant_n_m_per_a=Kt)
    A, B, _, _ = linearise(p)
    J = _lumped_inertia(p, "y", 0.0)
    assert -1 / A[2, 2] == pytest.approx(J / b, rel=0.003)
    assert B[2, 1] == pytest.approx(Kt * gi / J, rel=0.003)


def test_the_reduced_model_is_the_full_one_below_fifty_hertz():
    """Modal truncation against the full physical linearisation: the same frequency response to 0.5 %."""
    full = full_model()
    A, B, C, _ = linearise()
    for w in (1.0, 10.0, 80.0, 300.0):  # rad/s; the designs' closed loops sit at 80-120 rad/s
        s = 1j * w
        G_full = full.C @ np.linalg.solve(s * np.eye(len(full.A)) - full.A, full.B)
        G_red = C @ np.linalg.solve(s * np.eye(4) - A, B)
        assert np.max(np.abs(G_red / G_full - 1)) < 5e-3
    assert full.states[:4] == ("theta_x_rad", "x_carriage_m", "theta_y_rad", "y_carriage_m")


@pytest.mark.parametrize("path", [None, *STATED_MODEL_MACHINES], ids=lambda p: "paper" if p is None else p.stem)
def test_identification_finds_the_stated_model_within_two_percent(path):
    """The issue's bar on every file that states K_M and T_M: 2 % on K_M, T_M; 5 % on the coupling."""
    from twin.identification import identify_twin

    params = load_params(path)
    res = identify_twin(params, seed=0, duration_s=10.0)
    rel = res["twin"]["relative_error"]
    for ax in ("x", "y"):
        assert abs(rel[ax]["K_M"]) < 0.02 and abs(rel[ax]["T_M"]) < 0.02, rel
    assert all(abs(v) < 0.05 for v in rel["coupling"].values()), rel


# ------------------------------------------------------------------ refusals

BAD = [
    ({"x": {"backlash_m": -1e-5}}, r"^\[x\] backlash_m must be a non-negative finite number \(m\); got -1e-05$"),
    ({"x": {"backlash_m": 0.01}}, r"^\[x\] backlash_m must be between 0 and 0.001 m; got 0.01$"),
    ({"y": {"feedback": "encoder"}}, r"^\[y\] feedback must be 'motor' or 'scale'; got 'encoder'$"),
    ({"y": {"feedback": 1}}, r"^\[y\] feedback must be a string; got int 1$"),
    ({"x": {"drive_mode": "torque"}},
     r"^\[x\] drive_mode must be one of 'velocity', 'voltage', 'current'; got 'torque'$"),
    ({"x": {"winding_resistance_ohm": 2.0}},
     r"^\[x\] winding_resistance_ohm belongs to drive_mode 'voltage'; this axis is in drive_mode 'velocity'"),
    ({"x": {"speed_scale_rad_s_per_v": 25.0}},
     r"^\[x\] drive_mode 'velocity' needs both speed_scale_rad_s_per_v and velocity_gain_a_s_per_rad, or neither"),
    ({"x": {"K_M": 25.0, "speed_scale_rad_s_per_v": 25.0, "velocity_gain_a_s_per_rad": 0.02}},
     r"^\[x\] states K_M and T_M and the velocity drive's speed_scale_rad_s_per_v and velocity_gain_a_s_per_rad; "
     r"expected one of the two"),
    ({"x": {"peak_current_a": 0.0}}, r"^\[x\] peak_current_a must be a positive finite number \(A\); got 0.0$"),
    ({"x": {"lead_error_ppm": 2e4}}, r"^\[x\] lead_error_ppm must be between -10000 and 10000 ppm; got 20000.0$"),
    ({"geometry": {"squareness_rad": 0.1}}, r"^\[geometry\] squareness_rad must be between -0.01 and 0.01 rad"),
    ({"load": {"payload_kg": -1.0}}, r"^\[load\] payload_kg must be a non-negative finite number \(kg\); got -1.0$"),
    ({"x": {"axial_damping_ratio": 1.5}}, r"^\[x\] axial_damping_ratio must be between 0 and 1"),
    ({"y": {"nut_stiffness_n_m": 1e13, "bearing_stiffness_n_m": 1e13, "screw_root_diameter_m": 0.1},
      "sim": {"timestep_s": 1e-4}},
     r"^\[sim\] timestep_s = 0.0001 s under-resolves the Y axial mode at .* Hz \(omega\*h = .*, at most 2 is "
     r"accepted\); expected timestep_s <= .* s or leave it out to let the twin choose$"),
    ({"x": {"drive_mode": "voltage", "motor_damping_n_m_s_per_rad": 0.01}},
     r"^\[x\] T_M = 0.02447\d* s is longer than the motor damping alone gives \(J/b = 0.003365 s with "
     r"motor_damping_n_m_s_per_rad = 0.01\)"),
]


@pytest.mark.parametrize("data,message", BAD, ids=[m[3:40] for _, m in BAD])
def test_bad_drive_train_keys_are_refused_in_one_line(data, message):
    with pytest.raises(ParamsError, match=message) as exc:
        params_from_dict(data)
    assert "\n" not in str(exc.value)


def test_a_file_stating_the_drive_round_trips(tmp_path):
    from twin.machine.params import dump_params

    p = params_from_dict({"x": {"drive_mode": "current", "amplifier_gain_a_per_v": 0.5,
                                "motor_damping_n_m_s_per_rad": 2e-4, "backlash_m": 1e-5, "feedback": "scale"},
                          "geometry": {"squareness_rad": 1e-4}, "load": {"payload_kg": 3.0}})
    f = tmp_path / "p.toml"
    f.write_text(dump_params(p))
    assert load_params(f) == p
    assert p.x.K_M is None and p.drive_constants("x").derived_from_K_M_T_M is False


def test_a_pi_velocity_loop_removes_the_speed_droop_of_friction():
    """At a steady 2 V the P loop droops by the Coulomb torque over K_v; the PI loop's integral removes it."""
    p = GantryParams().without_noise().replace_axis("x", viscous_n_s_m=0.0)
    pi = p.replace_axis("x", velocity_integral_gain_a_per_rad=0.2)
    d = p.derived().x
    speeds = {}
    for name, machine in (("P", p), ("PI", pi)):
        tw = Twin(machine, seed=0)
        tw.set_state((1.0, 0.0))  # the integral starts balanced wherever the axis is placed
        for _ in range(1500):
            tw.tick((2.0, 0.0))
        speeds[name] = tw.rotor_speed_rad_s()[0]
    demand = d.speed_scale_rad_s_per_v * 2.0
    droop = d.friction_torque_n_m / d.velocity_feedback_n_m_s_rad  # rad/s, the P loop's steady error
    assert speeds["P"] == pytest.approx(demand - droop, rel=1e-6)
    assert speeds["PI"] == pytest.approx(demand, rel=1e-4)
    assert droop > 0.02 * demand  # a visible droop: 7.5 rad/s of 51.6


def test_twin_model_reports_the_drive_train(run_cli):
    import json

    code, out, err = run_cli("model", "--json")
    assert code == 0 and err == ""
    res = json.loads(out)
    p = GantryParams()
    assert res["moving_mass_kg"]["x"] == pytest.approx(
        p.x.carriage_mass_kg + p.y.carriage_mass_kg + p.y.motor_mass_kg + p.y.screw_mass_kg)
    assert res["moving_mass_kg"]["y"] == pytest.approx(p.y.carriage_mass_kg)
    assert 3e7 < res["axial_stiffness_n_m"]["x"] < 1e8
    for ax in ("x", "y"):  # the mode of the linearisation against the analytic two-mass value
        assert res["axial_mode_hz_linearised"][ax] == pytest.approx(res["axial_mode_hz"][ax], rel=0.005)
    full = res["full"]
    n = len(full["states"])
    assert np.array(full["A"]).shape == (n, n) and np.array(full["B"]).shape == (n, 2)
    assert full["states"][4:8] == ["omega_x_rad_s", "v_x_m_s", "omega_y_rad_s", "v_y_m_s"]
    assert res["drive"]["x"]["drive_mode"] == "velocity" and res["drive"]["x"]["derived_from_K_M_T_M"]
    assert res["friction"]["x"]["total_coulomb_n_m"] == pytest.approx(
        p.x.nut_drag_torque_n_m + p.x.coulomb_n * p.x.m_per_rad)
