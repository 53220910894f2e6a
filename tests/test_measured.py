"""The twin against a measured machine: synthetic logs from a hidden twin, compared and calibrated (issue #19's bar)."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

import twin
from twin.errors import DataError, PathError, TwinError
from twin.machine.params import SimParams, load_params, params_from_dict
from twin.measured import (
    MeasuredLog,
    calibrate,
    compare,
    load_controller_file,
    read_log,
    read_reference,
    write_log,
)

LOGS = ROOT / "examples" / "logs"
FREE = ["x.coulomb_n", "x.rotor_inertia_kg_m2", "y.torque_constant_n_m_per_a", "y.coulomb_n"]


def _generator():
    spec = importlib.util.spec_from_file_location("make_lab_log", LOGS / "make_lab_log.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


gen = _generator()


@pytest.fixture(scope="module")
def lab():
    params = load_params(gen.PARAMS)
    return {"params": params, "truth": gen.truth_params(params), "controller": load_controller_file(gen.CONTROLLER),
            "log": read_log(gen.LOG)}


# ------------------------------------------------------------------ the machine: current mode at 10 kHz


def test_the_lab_table_is_a_current_mode_drive_at_10_khz_with_the_physics_step_following():
    p = load_params(gen.PARAMS)
    assert p.x.drive_mode == "current" and p.x.K_M is None and p.sim.servo_period_s == 1e-4
    assert p.sim.timestep_s == 1e-4 and p.sim.steps_per_tick == 1  # the file states no step: it follows the servo
    d = p.derived().x
    r = p.x.lead_m / (2 * math.pi)
    J = 0.586e-4 + 6.2e-5 + (12.0 + 6.0 + 1.2 + 0.98) * r * r  # rotor + screw + what X carries, at the motor
    assert d.inertia_kg_m2 == pytest.approx(J, rel=1e-12)
    assert d.torque_per_volt_n_m_v == pytest.approx(0.544 * 0.93, rel=1e-12)  # K_t g_i
    assert d.torque_limit_n_m == pytest.approx(0.544 * 9.3, rel=1e-12)
    assert (d.K_M, d.T_M) == (pytest.approx(0.544 * 0.93 / 1e-4, rel=1e-9), pytest.approx(J / 1e-4, rel=1e-3))
    # Servo periods that 0.1 ms does not divide get the fewest steps of at most 0.1 ms per tick.
    for T, h in ((1e-3, 1e-4), (2.5e-4, 2.5e-4 / 3), (5e-5, 5e-5)):
        sim = params_from_dict({"sim": {"servo_period_s": T}}).sim
        assert sim.timestep_s == pytest.approx(h, rel=1e-12) and sim.steps_per_tick == round(T / h)
    assert SimParams().timestep_s == 1e-4


# ------------------------------------------------------------------ logs and logged references


def test_the_example_log_is_its_generators_output(tmp_path, lab):
    out = gen.main(tmp_path / "log.csv")
    assert out.read_text() == gen.LOG.read_text()
    log = lab["log"]
    assert log.n_samples == 2456 and log.period_s == pytest.approx(1e-3) and log.u_v is not None


def test_a_1_khz_reference_is_resampled_onto_the_10_khz_grid_through_every_sample(lab):
    params, log = lab["params"], lab["log"]
    ref = log.reference(params)
    assert ref.kind == "logged" and ref.servo_period_s == 1e-4
    np.testing.assert_allclose(ref.xy_m[::10], log.ref_xy_m, rtol=0, atol=1e-15)  # through every logged sample
    # Against the 10 kHz reference the log was decimated from: PCHIP is within 0.1 um, no overshoot at the stops.
    truth = gen.reference(params)
    assert np.max(np.abs(ref.xy_m - truth.xy_m[: ref.n_samples])) < 1e-7
    assert ref.xy_m[:, 0].min() >= log.ref_xy_m[:, 0].min() - 1e-12
    # Its geometry is the traced path: length of two circles (2 pi (10 + 6) mm), arc length monotone.
    assert ref.geometry.length_m == pytest.approx(2 * math.pi * 0.016, rel=1e-5)
    assert np.all(np.diff(ref.s_m) >= 0) and ref.s_m[-1] == pytest.approx(ref.geometry.length_m, rel=1e-9)


def test_a_reference_outside_the_travel_is_refused_naming_its_line(tmp_path):
    f = tmp_path / "ref.csv"
    t = np.arange(50) * 1e-3
    x = np.concatenate([np.linspace(0, 160, 40), np.full(10, 160.0)])  # X travel is +-150 mm
    f.write_text("time_s,x_ref_mm,y_ref_mm\n" + "\n".join(f"{a:.3f},{b:.4f},0" for a, b in zip(t, x)) + "\n")
    with pytest.raises(PathError, match=r"^.*ref.csv:\d+: reference leaves the X travel \[-150, 150\] mm by 10 mm "
                                        r"\(reaches 160 mm\)$"):
        read_reference(f, load_params(None))


def _csv(rows, header="time_s,x_ref_mm,y_ref_mm,x_mm,y_mm"):
    return header + "\n" + "\n".join(rows) + "\n"


GOOD = [f"{k * 1e-3:.3f},{k * 0.01:.3f},0,{k * 0.01:.3f},0" for k in range(20)]
BAD_LOGS = [
    (_csv(GOOD, "time_s,x_ref_mm,y_ref_mm,x_mm,y_pos_mm"), r"has no column 'y_mm' \(is 'y_pos_mm' a misspelling of it\?\)"),
    (_csv(GOOD, "time_s,x_ref_mm,y_ref_mm,x_mm,x_mm"), r"has the column 'x_mm' twice"),
    (_csv(GOOD[:5] + ["0.005,abc,0,0,0"] + GOOD[6:]), r"line 7 of log .*, column 'x_ref_mm': 'abc' is not a number"),
    (_csv(GOOD[:5] + ["0.005,nan,0,0,0"] + GOOD[6:]), r"line 7 of log .*, column 'x_ref_mm' is 'nan'; expected finite"),
    (_csv(GOOD[:5] + ["0.003,0,0,0,0"] + GOOD[6:]), r"time must increase: line 7 of log .* has time_s = 0.003 after 0.004"),
    (_csv(GOOD[:5] + ["0.0057,0,0,0,0"] + GOOD[6:]), r"time steps must be constant \(within 1 %\): line 7 of log"),
    (_csv(GOOD[:4]), r"has 4 rows; expected at least 10"),
    (_csv(GOOD[:5] + ["0.005,0,0,0"] + GOOD[6:]), r"line 7 of log .* has 4 fields; expected 5 as in the header"),
    ("# nothing\n", r"is empty; expected a header line"),
]


@pytest.mark.parametrize("text, message", BAD_LOGS, ids=[f"bad{i}" for i in range(len(BAD_LOGS))])
def test_bad_logs_are_refused_in_one_sentence(tmp_path, text, message):
    f = tmp_path / "log.csv"
    f.write_text(text)
    with pytest.raises(DataError, match=message):
        read_log(f)


def test_a_mat_capture_with_a_column_map_reads_as_the_csv(tmp_path, lab):
    from scipy.io import savemat

    log = lab["log"]
    f = tmp_path / "capture.mat"
    # The reference as samples down the rows (N x 2), the positions along them (2 x N), as MATLAB scopes save either.
    savemat(f, {"t": log.clock_s[:, None], "ref": log.ref_xy_m * 1e3, "pos": (log.xy_m * 1e3).T})
    cols = {"time_s": "t", "x_ref_mm": "ref[0]", "y_ref_mm": "ref[1]", "x_mm": "pos[0]", "y_mm": "pos[1]"}
    with pytest.raises(DataError, match=r"variable 'pos' of log .* has shape \(2, 2456\); 'pos\[2\]' asks for signal 2 "
                                        r"\(0-based\) of 2$"):
        read_log(f, columns={**cols, "y_mm": "pos[2]"})
    mat = read_log(f, columns=cols)
    np.testing.assert_array_equal(mat.t_s, log.t_s)
    np.testing.assert_allclose(mat.xy_m, log.xy_m, rtol=0, atol=1e-15)
    assert mat.u_v is None
    with pytest.raises(DataError, match=r"has no variable 'tt' \(for time_s\); expected a column map naming one of pos, ref, t"):
        read_log(f, columns={**cols, "time_s": "tt"})
    with pytest.raises(DataError, match=r"variable 'ref' of log .* is a 2456 x 2 matrix; name one column as ref\[j\]"):
        read_log(f, columns={**cols, "x_ref_mm": "ref"})


def test_a_twin_run_written_as_a_log_reads_back(tmp_path, lab):
    log = lab["log"]
    f = write_log(log, tmp_path / "again.csv", comment="a copy")
    back = read_log(f)
    np.testing.assert_allclose(back.xy_m, log.xy_m, atol=1e-9)
    np.testing.assert_allclose(back.u_v, log.u_v, atol=1e-6)
    with pytest.raises(TwinError, match=r"log .*again.csv' already exists; pass force=True to overwrite it"):
        write_log(log, f)


# ------------------------------------------------------------------ compare: the bar


def test_compare_on_the_true_parameters_fits_the_tracking_error_to_95_percent(lab):
    # The hidden machine differs from the twin run here only in what a real one would: the physics step (half the
    # twin's), the encoder-noise realisation (seed) and the log's 1 kHz, 1 nm-digit record.
    true = compare(twin.Machine(lab["truth"]), lab["controller"], lab["log"], seed=1)
    nominal = compare(twin.Machine(lab["params"]), lab["controller"], lab["log"], seed=1)
    for ax in ("x", "y"):
        assert getattr(true.tracking_error_fit_percent, ax) >= 95.0, true.text()
        # Positions fit almost by themselves; the tracking error tells the machines apart.
        assert getattr(nominal.fit_percent, ax) > 99.9
        assert getattr(nominal.tracking_error_fit_percent, ax) < getattr(true.tracking_error_fit_percent, ax) - 4.0
        assert getattr(true.rms_tracking_error_m.twin, ax) == pytest.approx(getattr(true.rms_tracking_error_m.measured, ax),
                                                                           rel=0.02)
    assert true.t_s.size == lab["log"].n_samples
    assert true.rms_contour_error_m.twin == pytest.approx(true.rms_contour_error_m.measured, rel=0.03)
    d = true.to_dict()
    assert set(d) >= {"fit_percent", "tracking_error_fit_percent", "rms_tracking_error_mm", "time_offset_s"}
    assert set(d["rms_tracking_error_mm"]) == {"measured", "twin"} and d["time_offset_s"] == 0.0
    assert d["rms_tracking_error_mm"]["measured"]["y"] == pytest.approx(
        float(np.sqrt(np.mean((lab["log"].xy_m[:, 1] - lab["log"].ref_xy_m[:, 1]) ** 2))) * 1e3)
    # Where the nominal twin misses most: a reversal of its friction (X's Coulomb is 30 % low there).
    big = nominal.largest_difference["x"]
    assert abs(big.difference_m) == pytest.approx(np.max(np.abs(nominal.twin_error_m[:, 0] - nominal.measured_error_m[:, 0])))


def test_alignment_finds_a_logging_delay_and_reports_its_fit_apart_from_the_real_one(lab):
    log = lab["log"]
    tau = 2.37e-3  # the position channel sampled 2.37 ms late against the reference channel
    late = np.column_stack([np.interp(log.t_s - tau, log.t_s, log.xy_m[:, i]) for i in range(2)])
    shifted = MeasuredLog(t_s=log.t_s, ref_xy_m=log.ref_xy_m, xy_m=late, u_v=log.u_v, source="late", lines=log.lines)
    machine = twin.Machine(lab["truth"])
    plain = compare(machine, lab["controller"], shifted, seed=1)
    aligned = compare(machine, lab["controller"], shifted, seed=1, align=True)
    assert aligned.time_offset_s == pytest.approx(tau, abs=2e-5)  # 1/50 of a log period
    assert min(aligned.aligned_tracking_error_fit_percent) >= 95.0
    # No shift of the measured data enters the fit reported: it is the unaligned one.
    assert aligned.tracking_error_fit_percent == plain.tracking_error_fit_percent
    assert max(plain.tracking_error_fit_percent) < 80.0 and plain.aligned_tracking_error_fit_percent is None


# ------------------------------------------------------------------ calibrate: the bar


@pytest.fixture(scope="module")
def calibration(lab):
    # The local stage alone (the global search has its own test): the start is within its basin here.
    return calibrate(twin.Machine(lab["params"], str(gen.PARAMS)), lab["controller"], lab["log"], FREE,
                     fit_window_s=gen.FIT_WINDOW_S,
                     validate_window_s=gen.VALIDATE_WINDOW_S, global_search=False, workers=1)


def test_calibrate_recovers_the_hidden_parameters_within_5_percent_and_validates_above_90(lab, calibration):
    cal = calibration
    for p in cal.parameters:
        axis, name = p.key.split(".")
        true = getattr(lab["truth"].axis(axis), name)
        start = getattr(lab["params"].axis(axis), name)
        assert abs(start / true - 1) > 0.09  # it started far off
        assert abs(p.value / true - 1) < 0.05, cal.text()
        assert 0 < p.stderr and abs(p.value - true) < 5 * p.stderr + 1e-3 * true  # the error is within its stderr
    for ax in ("x", "y"):
        assert getattr(cal.validate_window.tracking_error_fit_percent, ax) >= 90.0
        assert getattr(cal.validate_window.tracking_error_fit_percent, ax) > \
            getattr(cal.validate_window.start_tracking_error_fit_percent, ax) + 4.0
    assert cal.evaluations <= 100 and not cal.unidentifiable
    d = cal.to_dict()
    assert set(d["parameters"]) == set(FREE) and set(d["parameters"]["x.coulomb_n"]) >= {"value", "stderr"}
    assert set(d["fit"]) == {"fit_window", "validate_window"}
    assert set(d["fit"]["validate_window"]["tracking_error_fit_percent"]) == {"x", "y"}


def test_the_calibrated_parameter_file_is_the_machine_with_the_new_values(tmp_path, lab, calibration):
    out = calibration.write(tmp_path / "cal.toml")
    back = load_params(out)
    assert back == calibration.params
    for p in calibration.parameters:
        assert getattr(back.axis(p.key[0]), p.key[2:]) == pytest.approx(p.value, rel=1e-12)
    assert back.x.carriage_mass_kg == lab["params"].x.carriage_mass_kg
    text = out.read_text()
    assert text.startswith("# calibrated by twin calibrate from ")
    # An edit of the file it started from: every citation of the source kept, each calibrated line beside its old one.
    source = gen.PARAMS.read_text()
    assert all(line in text for line in source.splitlines() if line.startswith("#"))
    assert "# before calibration: coulomb_n = 12.0\ncoulomb_n = " in text
    assert "# calibrated on lab_table_circles.csv: " in text
    with pytest.raises(TwinError, match=r"calibrated parameter file .*cal.toml' already exists; pass force=True"):
        calibration.write(out)


def test_inertia_gain_and_friction_of_one_axis_together_are_flagged_as_inseparable(lab):
    # In current mode the loop sees only J/k_u and F/k_u: the three together are one direction too many.
    cal = calibrate(twin.Machine(lab["params"]), lab["controller"], lab["log"],
                    ["x.rotor_inertia_kg_m2", "x.torque_constant_n_m_per_a", "x.coulomb_n"], fit_window_s=(0.0, 0.5),
                    validate_window_s=gen.VALIDATE_WINDOW_S, max_evaluations=8, global_search=False, workers=1)
    by_key = {p.key: p for p in cal.parameters}
    assert "x.torque_constant_n_m_per_a" in by_key["x.rotor_inertia_kg_m2"].trades_with
    assert not by_key["x.rotor_inertia_kg_m2"].identifiable and not by_key["x.torque_constant_n_m_per_a"].identifiable
    assert any("x.rotor_inertia_kg_m2 is not identifiable" in w and "trades against" in w for w in cal.warnings)


def test_calibration_refusals(lab):
    m, c, log = twin.Machine(lab["params"]), lab["controller"], lab["log"]
    kw = dict(fit_window_s=(0.0, 0.8), validate_window_s=(1.35, 2.45))
    with pytest.raises(TwinError, match=r"free: 'x.travel_max_m' is not a parameter the calibration fits; expected one of"):
        calibrate(m, c, log, ["x.travel_max_m"], **kw)
    with pytest.raises(TwinError, match=r"free: 'z.coulomb_n' is not SECTION.KEY with SECTION one of x, y, coupling"):
        calibrate(m, c, log, ["z.coulomb_n"], **kw)
    with pytest.raises(TwinError, match=r"free: x.friction_profile.coulomb_n\[0\] names a friction profile, but "
                                        r"\[x.friction_profile\] is not in the parameter file"):
        calibrate(m, c, log, ["x.friction_profile.coulomb_n[0]"], **kw)
    with pytest.raises(TwinError, match=r"free names 'x.coulomb_n' twice"):
        calibrate(m, c, log, ["x.coulomb_n", "x.coulomb_n"], **kw)
    with pytest.raises(DataError, match=r"the validation window 0.5:1 s overlaps the fit window 0:0.8 s"):
        calibrate(m, c, log, ["x.coulomb_n"], fit_window_s=(0.0, 0.8), validate_window_s=(0.5, 1.0))
    with pytest.raises(DataError, match=r"the fit window 5:6 s holds 0 rows of the log"):
        calibrate(m, c, log, ["x.coulomb_n"], fit_window_s=(5.0, 6.0), validate_window_s=(0.5, 1.0))


# ------------------------------------------------------------------ the command line


def test_twin_compare_cli_writes_its_recording_and_plot(tmp_path, run_cli, lab):
    from twin.recording.reader import blueprint_view_names, read_back

    truth = tmp_path / "truth.toml"
    from twin.machine.params import dump_params

    truth.write_text(dump_params(lab["truth"]))
    rrd, png = tmp_path / "c.rrd", tmp_path / "c.png"
    code, out, err = run_cli("compare", "--log", gen.LOG, "--params", truth, "--controller-file", gen.CONTROLLER,
                             "--window", "0.1:2.0", "--rrd", rrd, "--png", png, "--seed", "1", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["tracking_error_fit_percent"]["x"] >= 95.0 and res["window_s"][0] == pytest.approx(0.1)
    assert res["rrd"] == str(rrd) and res["png"] == str(png)
    data = read_back(rrd)
    log = lab["log"]
    rows = (log.clock_s >= 0.1 - 1e-9) & (log.clock_s < 2.0 - 1e-9)
    np.testing.assert_allclose(data["x/position/measured"]["Scalars:scalars"], log.xy_m[rows, 0] * 1e3, atol=1e-9)
    np.testing.assert_allclose(data["y/command/measured"]["Scalars:scalars"], log.u_v[rows, 1], atol=1e-12)
    twin_err = data["x/error/twin"]["Scalars:scalars"]
    assert np.max(np.abs(twin_err)) == pytest.approx(res["max_tracking_error_mm"]["twin"]["x"] * 1e3, rel=1e-9)
    assert data["x/error/twin"]["time_s"][0] == pytest.approx(0.1)
    assert "Tracking error X (µm)" in blueprint_view_names(rrd) and "Twin vs measured" in blueprint_view_names(rrd)
    from matplotlib.image import imread

    assert imread(png).shape[:2] == (792, 1210)
    # Existing outputs are refused before any work; a log without measured positions is not compared.
    code, out, err = run_cli("compare", "--log", gen.LOG, "--params", truth, "--controller-file", gen.CONTROLLER,
                             "--rrd", rrd, "--no-png")
    assert code == 2 and "already exists; pass --force" in err
    ref_only = tmp_path / "ref.csv"
    ref_only.write_text("time_s,x_ref_mm,y_ref_mm\n" + "\n".join(f"{k * 1e-4:.4f},0,0" for k in range(20)) + "\n")
    code, out, err = run_cli("compare", "--log", ref_only, "--params", truth, "--controller-file", gen.CONTROLLER)
    assert code == 2 and "has no column 'x_mm'" in err and not (tmp_path / "logs").exists()


def test_twin_calibrate_cli_writes_the_file_and_refuses_before_any_run(tmp_path, run_cli, lab, monkeypatch):
    from twin.machine.params import dump_params

    monkeypatch.chdir(tmp_path)  # the default plot goes to a new run folder here, logs/calibrate/<time>/

    out = tmp_path / "cal.toml"
    start = tmp_path / "start.toml"  # the hidden machine, but for Y's friction (the parameter file's 8 N)
    start.write_text(dump_params(lab["truth"].replace_axis("y", coulomb_n=8.0)))
    base = ("calibrate", "--log", gen.LOG, "--params", start, "--controller-file", gen.CONTROLLER,
            "--fit-window", "0:0.5", "--validate-window", "1.35:2.45")
    code, _, err = run_cli(*base, "--free", "x.colomb_n", "--out", out)
    assert code == 2 and "--free: 'x.colomb_n' is not a parameter the calibration fits" in err and not out.exists()
    code, _, err = run_cli(*base[:-2], "--validate-window", "2:1", "--free", "y.coulomb_n", "--out", out)
    assert code == 2 and "expected T0:T1 in s with T0 < T1" in err
    code, stdout, err = run_cli(*base, "--free", "y.coulomb_n", "--out", out, "--max-evaluations", "6", "--json")
    assert code == 0, err
    res = json.loads(stdout)
    assert set(res["parameters"]) == {"y.coulomb_n"} and res["out"] == str(out)
    assert Path(res["png"]).parent.parent == Path("logs", "calibrate") and Path(res["png"]).name == "calibrate_cal.png"
    v = res["parameters"]["y.coulomb_n"]
    assert v["value"] == pytest.approx(6.0, rel=0.05) and v["stderr"] > 0  # the hidden machine's 6 N, from 8 N
    assert res["fit"]["validate_window"]["tracking_error_fit_percent"]["y"] > \
        res["fit"]["validate_window"]["start_tracking_error_fit_percent"]["y"]
    assert load_params(out).y.coulomb_n == pytest.approx(v["value"], rel=1e-9)
    code, _, err = run_cli(*base, "--free", "y.coulomb_n", "--out", out)
    assert code == 2 and "already exists; pass --force to overwrite it" in err


# ------------------------------------------------------------------ friction along the travel


def _with_profile(params, coulomb_n, positions_mm=(-20.0, -10.0, 0.0)):
    from twin.machine.axis_params import FrictionProfile

    profile = FrictionProfile(position_m=tuple(p * 1e-3 for p in positions_mm), coulomb_n=tuple(coulomb_n))
    return params.replace_axis("x", friction_profile=profile)


@pytest.fixture(scope="module")
def profile_case(lab):
    # A hidden table whose X guide drags three times harder in the middle of its stroke than at its ends.
    truth = _with_profile(lab["truth"], (6.0, 18.0, 8.0))
    run = twin.run(twin.Machine(truth, "hidden"), lab["controller"], gen.reference(lab["params"]), seed=3)
    full = MeasuredLog.from_trajectory(run.trajectory, truth, source="hidden profile")
    rows = np.arange(0, full.n_samples, 10)
    log = MeasuredLog(t_s=full.t_s[rows], ref_xy_m=full.ref_xy_m[rows], xy_m=full.xy_m[rows], u_v=full.u_v[rows],
                      source="hidden profile", lines=np.arange(rows.size) + 1)
    start = _with_profile(lab["truth"], (12.0, 12.0, 12.0))  # flat: the file's Coulomb force everywhere
    return truth, start, log


@pytest.mark.slow
def test_a_friction_profile_is_kept_where_it_predicts_unseen_data_better(lab, profile_case):
    truth, start, log = profile_case
    free = ["x.friction_profile.coulomb_n"]
    cal = calibrate(twin.Machine(start), lab["controller"], log, free, fit_window_s=gen.FIT_WINDOW_S,
                    validate_window_s=gen.VALIDATE_WINDOW_S, global_search=False, workers=1, max_evaluations=40)
    check = cal.to_dict()["friction_profile_check"]
    assert check["points"] == [f"x.friction_profile.coulomb_n[{i}]" for i in range(3)]
    assert check["kept"] and check["validation_fit_percent_with"] > check["validation_fit_percent_without"] + 1.0
    assert cal.params.x.friction_profile.coulomb_n[1] > 1.5 * cal.params.x.friction_profile.coulomb_n[0]
    assert any(w.startswith("friction profile kept: on the data the calibration did not see") for w in cal.warnings)


def test_a_friction_profile_is_refused_where_the_logs_do_not_reach_or_nothing_unseen_judges_it(lab, profile_case):
    _, start, log = profile_case
    far = _with_profile(lab["truth"], (12.0, 12.0, 12.0), positions_mm=(-20.0, 0.0, 80.0))
    with pytest.raises(TwinError, match=r"x.friction_profile.coulomb_n\[2\] sits at 80 mm, but the fitted logs move X "
                                        r"only over -20.\d to 0.\d mm: a profile point is refused where the logs do not "
                                        r"reach \(it would be extrapolated\)"):
        calibrate(twin.Machine(far), lab["controller"], log, ["x.friction_profile.coulomb_n"],
                  fit_window_s=gen.FIT_WINDOW_S, validate_window_s=gen.VALIDATE_WINDOW_S)
    with pytest.raises(TwinError, match=r"kept only where they improve a fit on data the calibration did not see; "
                                        r"give validate_window_s or validate_logs"):
        calibrate(twin.Machine(start), lab["controller"], log, ["x.friction_profile.coulomb_n[1]"])


# ------------------------------------------------------------------ the open-loop replay of the logged command


def test_the_replay_of_the_logged_command_tells_the_hidden_machine_from_the_start():
    from twin.measured.cases import logged_speed, make_case, replay_speed
    from twin.measured.compare import tracking_error_fit
    from twin.measured.solver import ideal_feedback

    params = load_params(gen.PARAMS)
    log, ctrl = read_log(gen.LOG), load_controller_file(gen.CONTROLLER)
    case = make_case(log, ctrl, params, fit_window_s=gen.FIT_WINDOW_S)
    measured = logged_speed(params, case, case.fit_rows)
    fits = {name: tracking_error_fit(measured, replay_speed(ideal_feedback(p), case, case.fit_rows))
            for name, p in (("truth", gen.truth_params(params)), ("start", params))}
    # Driven by the command it logged (held between the 1 kHz rows), the hidden machine replays its own speed.
    assert min(fits["truth"]) > 95.0 and max(fits["start"]) < 90.0


@pytest.mark.slow
def test_calibrating_on_the_replay_alone_finds_the_hidden_machine(lab):
    cal = calibrate(twin.Machine(lab["params"]), lab["controller"], lab["log"], FREE, fit_window_s=gen.FIT_WINDOW_S,
                    validate_window_s=gen.VALIDATE_WINDOW_S, global_search=False, workers=1, max_evaluations=60,
                    target="replay")
    assert cal.to_dict()["target"] == "replay" and "open-loop replay" in cal.text()
    for p in cal.parameters:
        true = getattr(lab["truth"].axis(p.key[0]), p.key[2:])
        assert abs(p.value / true - 1) < 0.1, cal.text()  # started 10 to 30 % off
    # The fits reported are still the closed loop's, on the window the calibration never saw.
    assert min(cal.validate_window.tracking_error_fit_percent) > 85.0


def test_the_replay_needs_the_logged_command(lab):
    log = lab["log"]
    bare = MeasuredLog(t_s=log.t_s, ref_xy_m=log.ref_xy_m, xy_m=log.xy_m, u_v=None, source="bare", lines=log.lines)
    with pytest.raises(DataError, match=r"log 'bare' has no command \(u_x_V\); target replay replays the logged "
                                        r"command: expected logs that carry it, or target tracking"):
        calibrate(twin.Machine(lab["params"]), lab["controller"], bare, ["x.coulomb_n"], target="replay")
    with pytest.raises(TwinError, match=r"target= got 'speed'; expected one of 'tracking', 'replay', 'both'"):
        calibrate(twin.Machine(lab["params"]), lab["controller"], log, ["x.coulomb_n"], target="speed")


def test_a_parameter_file_is_edited_in_place_or_not_at_all():
    from twin.measured.toml_edit import edited_parameter_file

    text = "# head\n[x]\ncoulomb_n = 3.0  # a datasheet\n\n[y]\nK_M = 2.0\n"
    out = edited_parameter_file(text, {"x.coulomb_n": (4.5, "new"), "y.viscous_n_s_m": (1.0, "added"),
                                       "x.friction_profile.coulomb_n": ((1.0, 2.0), "profile")})
    assert out == ("# head\n[x]\n# before calibration: coulomb_n = 3.0  # a datasheet\ncoulomb_n = 4.5  # new\n\n"
                   "[y]\nK_M = 2.0\nviscous_n_s_m = 1.0  # added\n\n\n[x.friction_profile]\ncoulomb_n = [1.0, 2.0]  # profile\n")
    assert edited_parameter_file("[x]\ncoulomb_n = [\n 1.0,\n]\n", {"x.coulomb_n": (2.0, "n")}) is None
