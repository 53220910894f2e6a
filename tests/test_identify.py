"""Identification: known parameters recovered from twin data, validation, CSV logs, the model file, the CLI."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twin.cli import main
from twin.errors import DataError, SimulationError, TwinError
from twin.identification import (
    MIN_SAMPLES,
    Experiment,
    identify,
    identify_data,
    identify_twin,
    load_model_file,
    prbs_pair,
    read_csv,
    residual_tests,
    run_experiment,
    simulate,
    validate,
    write_csv,
)
from twin.machine.linearise import linearise
from twin.machine.params import GantryParams, load_params

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
LOG = DATA / "identify_log_counts.csv"
FILES = {
    "paper": None,
    "heavy_table": ROOT / "examples" / "params" / "heavy_table.toml",
    "fast_router": ROOT / "examples" / "params" / "fast_router.toml",
}
NAMES = ("K_M_x", "T_M_x", "K_M_y", "T_M_y", "k_wx_uy", "k_wy_ux")


def machine(name: str) -> GantryParams:
    return load_params(FILES[name])


def truth(p: GantryParams) -> np.ndarray:
    return np.array([p.x.K_M, p.x.T_M, p.y.K_M, p.y.T_M, p.coupling.k_wx_uy, p.coupling.k_wy_ux])


def estimates(m) -> np.ndarray:
    return np.array([m.K_M[0], m.T_M[0], m.K_M[1], m.T_M[1], m.coupling[0], m.coupling[1]])


def rel_errors(m, p: GantryParams) -> dict[str, float]:
    return dict(zip(NAMES, (estimates(m) / truth(p) - 1.0).tolist()))


def assert_within(m, p: GantryParams, tol: float) -> None:
    errs = rel_errors(m, p)
    bad = {k: f"{v:+.3%}" for k, v in errs.items() if abs(v) > tol}
    assert not bad, f"relative errors above {tol:.1%}: {bad}"


# ------------------------------------------------------------------ shared records


@pytest.fixture(scope="module")
def clean_paper():
    p = GantryParams().without_friction().without_noise()
    return p, run_experiment(p, "prbs", 10.0, seed=1)


@pytest.fixture(scope="module")
def paper_job():
    return identify_twin(GantryParams(), seed=0)


@pytest.fixture(scope="module")
def small_job():
    return identify_twin(GantryParams(), seed=3, duration_s=3.0)


# ------------------------------------------------------------------ accuracy


def test_clean_twin_recovered_within_half_percent(clean_paper):
    p, e = clean_paper
    m = identify(e, params=p)
    assert_within(m, p, 0.005)
    # No friction to find; the fitted term stays at the noise level.
    assert np.all(np.abs(m.coulomb_v) < 1e-3)


def test_clean_twin_timing_offset_is_the_half_physics_step(clean_paper):
    # Semi-implicit Euler staggers the measured angle by about h/2 (twin.machine.linearise.linearise's C).
    p, e = clean_paper
    m = identify(e)
    C = linearise(p)[2]
    assert m.timing_offset_s == pytest.approx([C[0, 0], C[1, 2]], rel=0.05)


def test_least_squares_start_is_reported_and_close(clean_paper):
    p, e = clean_paper
    ls = identify(e).ls
    assert ls["x"]["K_M"] == pytest.approx(p.x.K_M, rel=0.05)
    assert ls["y"]["T_M"] == pytest.approx(p.y.T_M, rel=0.05)
    assert set(ls["coupling"]) == {"k_wx_uy", "k_wy_ux"}


def test_default_twin_within_five_percent(paper_job):
    rel = paper_job["twin"]["relative_error"]
    values = [rel["x"]["K_M"], rel["x"]["T_M"], rel["y"]["K_M"], rel["y"]["T_M"],
              rel["coupling"]["k_wx_uy"], rel["coupling"]["k_wy_ux"]]
    assert max(abs(v) for v in values) < 0.05, rel


def test_default_twin_friction_estimate_in_newtons(paper_job):
    # One Coulomb force per axis at the carriage: the guides' friction and the nut's drag torque over lead/2π.
    p = GantryParams()
    f = paper_job["friction"]
    for ax in (("x", p.x), ("y", p.y)):
        total_n = ax[1].coulomb_n + ax[1].nut_drag_torque_n_m / ax[1].m_per_rad
        assert f[ax[0]]["coulomb_n"] == pytest.approx(total_n, rel=0.2)


@pytest.mark.parametrize("name", ["heavy_table", "fast_router"])
def test_other_machines_clean_within_half_percent(name):
    p = machine(name).without_friction().without_noise()
    assert_within(identify(run_experiment(p, "prbs", 10.0, seed=1)), p, 0.005)


@pytest.mark.parametrize("name", ["heavy_table", "fast_router"])
def test_other_machines_default_within_five_percent(name):
    p = machine(name)
    m = identify(run_experiment(p, "prbs", 10.0, seed=1), params=p)
    assert_within(m, p, 0.05)
    assert m.coulomb_n == pytest.approx([p.x.coulomb_n, p.y.coulomb_n], rel=0.2)


@pytest.mark.parametrize("kind", ["multisine", "max_speed_path"])
def test_other_excitations_clean_within_half_percent(kind):
    p = GantryParams().without_friction().without_noise()
    assert_within(identify(run_experiment(p, kind, 10.0, seed=2)), p, 0.005)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "heavy_table", "fast_router"])
def test_max_speed_path_default_within_five_percent(name):
    # The paper's experiment; every other stroke at half speed separates friction from K_M.
    p = machine(name)
    assert_within(identify(run_experiment(p, "max_speed_path", 10.0, seed=0)), p, 0.05)


def test_per_axis_records_identified_together():
    p = GantryParams().without_friction().without_noise()
    ex = run_experiment(p, "prbs", 5.0, seed=3, axes="x")
    ey = run_experiment(p, "prbs", 5.0, seed=4, axes="y")
    assert np.ptp(ex.u_v[:, 1]) < 0.5  # only the position loop acts on the idle axis
    assert_within(identify([ex, ey]), p, 0.005)


def test_friction_regressor_is_what_keeps_the_coupling():
    p = GantryParams().without_noise()
    e = run_experiment(p, "prbs", 10.0, seed=5)
    with_term = rel_errors(identify(e), p)
    without = rel_errors(identify(e, friction=False), p)
    assert max(abs(v) for v in with_term.values()) < 0.05
    assert abs(without["k_wy_ux"]) > 0.1  # Coulomb friction left out biases the small gains


@pytest.mark.slow
def test_weak_position_loop_bias_is_negligible():
    # Identification from the total command under the loop, against open loop.
    p = GantryParams().without_friction()
    closed = identify(run_experiment(p, "prbs", 5.0, seed=6, amplitude_v=3.0))
    opened = identify(run_experiment(p, "prbs", 5.0, seed=6, amplitude_v=3.0, loop_crossover_rad_s=0.0))
    assert np.max(np.abs(estimates(closed) / estimates(opened) - 1.0)) < 5e-4


# ------------------------------------------------------------------ experiments


def test_experiment_records_servo_rate_quantised_encoders(clean_paper):
    p, e = clean_paper
    assert e.sample_period_s == pytest.approx(p.sim.servo_period_s)
    assert e.u_v.shape == e.theta_rad.shape == (e.n_samples, 2)
    counts = e.theta_rad * p.x.encoder_counts_per_rev / (2 * math.pi)
    assert np.allclose(counts, np.rint(counts), atol=1e-6)
    assert np.all(np.abs(e.u_v) <= p.drive.command_limit_v)
    travel = np.array([p.x.travel_max_m, p.y.travel_max_m]) / np.array([p.x.m_per_rad, p.y.m_per_rad])
    assert np.all(np.abs(e.theta_rad).max(axis=0) < 0.9 * travel)


def test_prbs_pair_is_orthogonal_at_every_lag():
    x, y, clock = prbs_pair(2 * 63 * 4, 4, np.random.default_rng(0))
    assert clock == 4
    assert set(np.unique(x)) == {-1.0, 1.0}
    for lag in range(-100, 101):
        assert abs(np.dot(x, np.roll(y, lag))) < 1e-9


def test_same_seed_same_record_bit_for_bit():
    p = GantryParams()
    a = run_experiment(p, "prbs", 1.0, seed=11)
    b = run_experiment(p, "prbs", 1.0, seed=11)
    c = run_experiment(p, "prbs", 1.0, seed=12)
    assert np.array_equal(a.theta_rad, b.theta_rad) and np.array_equal(a.u_v, b.u_v)
    assert not np.array_equal(a.u_v, c.u_v)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(kind="chirp"), r"experiment kind must be one of prbs, multisine, max_speed_path; got 'chirp'"),
        (dict(axes="z"), r"experiment axes must be one of x, y, xy; got 'z'"),
        (dict(duration_s=0.0), r"experiment duration must be a positive number of seconds; got 0.0"),
        (dict(amplitude_v=12.0), r"excitation amplitude must be in \(0, 10\] V \(the command limit\); got 12.0"),
        (dict(loop_crossover_rad_s=-1.0), r"loop crossover must be a non-negative number of rad/s; got -1.0"),
    ],
)
def test_experiment_refuses_bad_settings(kwargs, match):
    args = dict(kind="prbs", duration_s=1.0)
    args.update(kwargs)
    with pytest.raises(TwinError, match=match):
        run_experiment(GantryParams(), **args)


def test_experiment_stops_before_the_travel_limit():
    with pytest.raises(SimulationError, match=r"outside 90% of its travel; expected it to stay inside"):
        run_experiment(GantryParams(), "prbs", 10.0, seed=0, amplitude_v=10.0, loop_crossover_rad_s=0.0, clock_s=1.0)


# ------------------------------------------------------------------ validation


def test_job_has_the_design_keys(paper_job):
    for key in ("x", "y", "coupling", "A", "B", "fit_percent", "residual_tests"):
        assert key in paper_job
    assert set(paper_job["x"]) == {"K_M", "T_M"} and set(paper_job["coupling"]) == {"k_wx_uy", "k_wy_ux"}
    A, B = np.array(paper_job["A"]), np.array(paper_job["B"])
    assert A[0, 0] == pytest.approx(-1.0 / paper_job["x"]["T_M"])
    assert B[0, 0] == pytest.approx(paper_job["x"]["K_M"] / paper_job["x"]["T_M"])
    assert B[0, 1] == paper_job["coupling"]["k_wx_uy"] and B[2, 0] == paper_job["coupling"]["k_wy_ux"]
    json.dumps(paper_job, allow_nan=False)


def test_validation_fit_on_fresh_data_above_95(paper_job):
    assert paper_job["fit_percent"]["x"] > 95.0 and paper_job["fit_percent"]["y"] > 95.0
    assert paper_job["experiments"]["identification"]["seed"] != paper_job["experiments"]["validation"]["seed"]


def test_residual_tests_report_pass_fail_and_worst_lag(paper_job):
    rt = paper_job["residual_tests"]
    n = rt["n_samples"]
    assert rt["confidence"] == 0.99 and rt["max_lag"] == 25
    for ax in ("x", "y"):
        w = rt["whiteness"][ax]
        assert 1 <= w["worst_lag"] <= 25 and w["bound"] == pytest.approx(2.5758 / math.sqrt(n), rel=1e-4)
        assert w["pass"] == (abs(w["worst_value"]) <= w["bound"])
        for u in ("u_x", "u_y"):
            c = rt["independence"][ax][u]
            assert -25 <= c["worst_lag"] <= 25 and isinstance(c["pass"], bool)
    assert "simulation_error" in rt


def test_residual_tests_on_white_noise_pass_and_on_a_ramp_fail():
    rng = np.random.default_rng(0)
    e = rng.standard_normal((5000, 2))
    u = rng.standard_normal((5000, 2))
    t = residual_tests(e, u)
    tests = [*t["whiteness"].values(), *(c for d in t["independence"].values() for c in d.values())]
    assert all(c["n_outside"] <= 3 and abs(c["worst_value"]) < 1.6 * c["bound"] for c in tests)
    assert t["whiteness"]["x"]["n_lags"] == 25 and t["independence"]["x"]["u_y"]["n_lags"] == 51
    drift = np.cumsum(e, axis=0)
    t = residual_tests(drift, u)
    assert not t["whiteness"]["x"]["pass"] and t["whiteness"]["x"]["worst_lag"] == 1
    leak = e + 0.5 * np.roll(u, 3, axis=0)
    t = residual_tests(leak, u)
    assert not t["independence"]["x"]["u_x"]["pass"] and t["independence"]["x"]["u_x"]["worst_lag"] == 3


def test_clean_validation_fits_nearly_perfectly(clean_paper):
    p, e = clean_paper
    m = identify(e)
    fresh = run_experiment(p, "prbs", 3.0, seed=9)
    report = validate(m, fresh)
    assert min(report["fit_percent"].values()) > 99.9
    assert simulate(m, fresh).shape == fresh.theta_rad.shape


def test_same_seed_same_numbers_bit_for_bit(small_job):
    again = identify_twin(GantryParams(), seed=3, duration_s=3.0)
    assert json.dumps(again) == json.dumps(small_job)


# ------------------------------------------------------------------ identification errors


def _record(n=1000, T=1e-3, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.choice([-5.0, 5.0], size=(n, 2))
    th = np.cumsum(np.cumsum(u, axis=0), axis=0) * 1e-5
    return Experiment(t_s=np.arange(n) * T, u_v=u, theta_rad=th)


def test_identify_refuses_short_constant_nonuniform_and_mixed_records():
    e = _record()
    with pytest.raises(DataError, match=rf"the record has 50 samples; at least {MIN_SAMPLES} are needed"):
        identify(Experiment(t_s=e.t_s[:50], u_v=e.u_v[:50], theta_rad=e.theta_rad[:50]))
    u = e.u_v.copy()
    u[:, 1] = 0.0
    with pytest.raises(DataError, match=r"input u_y is constant \(0.0 V\) in the record; both inputs must be excited"):
        identify(Experiment(t_s=e.t_s, u_v=u, theta_rad=e.theta_rad))
    t = e.t_s.copy()
    t[500:] += 0.5e-3
    with pytest.raises(DataError, match=r"time steps must be constant \(within 1 %\)"):
        identify(Experiment(t_s=t, u_v=e.u_v, theta_rad=e.theta_rad))
    slow = _record(T=2e-3)
    with pytest.raises(DataError, match=r"all records must share one sample period"):
        identify([e, slow])
    with pytest.raises(DataError, match=r"no experiment given"):
        identify([])


def test_identify_says_when_there_is_no_drive():
    e = _record()
    noise = np.random.default_rng(1).standard_normal(e.theta_rad.shape)
    with pytest.raises(DataError, match=r"least squares found no first-order drive on axis x"):
        identify(Experiment(t_s=e.t_s, u_v=e.u_v, theta_rad=noise))


# ------------------------------------------------------------------ CSV


def test_csv_round_trip_rad_and_counts(tmp_path, clean_paper):
    _, e = clean_paper
    write_csv(e, tmp_path / "rad.csv")
    back = read_csv(tmp_path / "rad.csv")
    assert np.array_equal(back.t_s, e.t_s) and np.array_equal(back.u_v, e.u_v)
    assert np.array_equal(back.theta_rad, e.theta_rad)
    write_csv(e, tmp_path / "counts.csv", counts=True, comment="two\nlines")
    text = (tmp_path / "counts.csv").read_text()
    assert text.startswith("# two\n# lines\ntime_s,u_x_v,u_y_v,theta_x_counts,theta_y_counts\n")
    back = read_csv(tmp_path / "counts.csv", counts_per_rev=4000)
    assert np.allclose(back.theta_rad, e.theta_rad, atol=1e-12)


def test_stored_log_identifies_within_five_percent():
    r = identify_data(LOG, counts_per_rev=4000)
    p = GantryParams()
    got = [r["x"]["K_M"], r["x"]["T_M"], r["y"]["K_M"], r["y"]["T_M"], r["coupling"]["k_wx_uy"], r["coupling"]["k_wy_ux"]]
    assert np.max(np.abs(np.array(got) / truth(p) - 1.0)) < 0.05
    assert min(r["fit_percent"].values()) > 95.0
    assert r["experiments"]["validation"]["part"] == "last third"
    assert r["friction"]["x"]["coulomb_n"] is None  # no mechanics given


def test_stored_log_with_params_gives_friction_in_newtons():
    r = identify_data(LOG, counts_per_rev=(4000, 4000), params=GantryParams())
    assert r["friction"]["x"]["coulomb_n"] == pytest.approx(10.0, rel=0.3)


HEADER = "time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad"


def _good_rows(n=400):
    rng = np.random.default_rng(0)
    u = rng.choice([-5.0, 5.0], size=(n, 2))
    th = (np.cumsum(np.cumsum(u, axis=0), axis=0) * 1e-5).tolist()
    u = u.tolist()
    return [f"{k * 1e-3!r},{u[k][0]},{u[k][1]},{th[k][0]!r},{th[k][1]!r}" for k in range(n)]


def _write(tmp_path, header, rows, name="log.csv"):
    path = tmp_path / name
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def _edit(rows, k, col, value):
    rows = list(rows)
    fields = rows[k].split(",")
    fields[col] = value
    rows[k] = ",".join(fields)
    return rows


def test_csv_good_file_reads(tmp_path):
    e = read_csv(_write(tmp_path, "# comment\n" + HEADER.upper() + ",extra", [r + ",1" for r in _good_rows()]))
    assert e.n_samples == 400 and e.counts_per_rev is None


@pytest.mark.parametrize(
    "header, edit, kwargs, match",
    [
        ("time_s,u_x_v,theta_x_rad,theta_y_rad", None, {},
         r"has no column 'u_y_v'; expected the columns time_s, u_x_v, u_y_v and theta_x_rad, theta_y_rad \(rad\)"),
        ("time_s,u_x_v,u_y,theta_x_rad,theta_y_rad", None, {},
         r"has no column 'u_y_v' \(is 'u_y' a misspelling of it\?\)"),
        ("time,u_x_v,u_y_v,theta_x_rad,theta_y_rad", None, {},
         r"has no column 'time_s' \(is 'time' a misspelling of it\?\)"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", (5, 3, "nan"), {},
         r"line 7 of data file '.*log.csv', column 'theta_x_rad' is 'nan'; expected finite numbers"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", (9, 1, "inf"), {},
         r"line 11 of data file '.*log.csv', column 'u_x_v' is 'inf'; expected finite numbers"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", (9, 2, "-Infinity"), {},
         r"column 'u_y_v' is '-Infinity'; expected finite numbers"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", (3, 1, "5 V"), {},
         r"line 5 of data file '.*log.csv', column 'u_x_v': '5 V' is not a number"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", (100, 0, "0.05"), {},
         r"time must increase: line 102 of data file '.*log.csv' has time_s = 0.05 after 0.099"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", (100, 0, "0.1005"), {},
         r"time steps must be constant \(within 1 %\): line 102"),
        ("time_s,u_x_v,u_y_v,theta_x_counts,theta_y_counts", None, {},
         r"gives the angles in encoder counts; expected the counts per rev \(--counts-per-rev"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_counts", None, {},
         r"has angles both in rad and in counts; expected either theta_x_rad, theta_y_rad or theta_x_counts"),
        ("time_s,u_x_v,u_x_v,theta_x_rad,theta_y_rad", None, {}, r"has the column 'u_x_v' twice"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", (3, 4, "1,2"), {},
         r"line 5 of data file '.*log.csv' has 6 fields; expected 5 as in the header"),
        ("time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad", None, {"counts_per_rev": 0},
         r"counts per rev must be a positive whole number; got 0"),
    ],
)
def test_bad_csv_one_clear_error(tmp_path, header, edit, kwargs, match):
    rows = _good_rows()
    if edit is not None:
        rows = _edit(rows, *edit)
    with pytest.raises(DataError, match=match):
        read_csv(_write(tmp_path, header, rows), **kwargs)


def test_bad_csv_too_short(tmp_path):
    path = _write(tmp_path, HEADER, _good_rows()[:50])
    with pytest.raises(DataError, match=rf"has 50 rows; at least {MIN_SAMPLES} samples are needed to identify the model"):
        read_csv(path)


def test_bad_csv_constant_input(tmp_path):
    rows = [",".join(r.split(",")[:2] + ["0.0"] + r.split(",")[3:]) for r in _good_rows()]
    with pytest.raises(DataError, match=r"column 'u_y_v' of data file '.*' is constant \(0.0 V\); expected both inputs excited"):
        read_csv(_write(tmp_path, HEADER, rows))


def test_bad_csv_file_missing_empty_or_binary(tmp_path):
    with pytest.raises(DataError, match=r"data file '.*nope.csv' not found; expected a CSV file"):
        read_csv(tmp_path / "nope.csv")
    with pytest.raises(DataError, match=r"is a folder; expected a CSV file"):
        read_csv(tmp_path)
    (tmp_path / "empty.csv").write_text("# only a comment\n\n")
    with pytest.raises(DataError, match=r"data file '.*empty.csv' is empty; expected a header line and rows of numbers"):
        read_csv(tmp_path / "empty.csv")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(DataError, match=r"is not UTF-8 text; expected a CSV file"):
        read_csv(tmp_path / "bin.csv")


def test_csv_too_short_to_split_for_validation(tmp_path):
    path = _write(tmp_path, HEADER, _good_rows(400))
    with pytest.raises(DataError, match=r"too few to keep the last third for validation"):
        identify_data(path)


# ------------------------------------------------------------------ model file


def test_model_file_round_trip(tmp_path, paper_job):
    path = tmp_path / "model.json"
    path.write_text(json.dumps(paper_job))
    A, B, C, D = load_model_file(path)
    assert np.array_equal(A, np.array(paper_job["A"])) and np.array_equal(B, np.array(paper_job["B"]))
    assert C.tolist() == [[0, 1, 0, 0], [0, 0, 0, 1]] and not D.any()


def test_model_file_from_parameters_alone(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"x": {"K_M": 25.8, "T_M": 0.02448}, "y": {"K_M": 24.918, "T_M": 0.011388},
                                "coupling": {"k_wx_uy": 26.65, "k_wy_ux": 24.46}}))
    A, B, _, _ = load_model_file(path)
    assert A[0, 0] == pytest.approx(-1 / 0.02448) and B[0, 1] == 26.65


@pytest.mark.parametrize(
    "content, match",
    [
        ("{not json", r"model file '.*m.json' is not valid JSON"),
        ("[1, 2]", r"must hold a JSON object; got list"),
        ("{}", r"has neither A and B nor x, y and coupling; expected the output of 'twin identify'"),
        ('{"A": [[0,0,0,0],[1,0,0,0],[0,0,0,0],[0,0,1,0]]}', r"has A but no B; expected both"),
        ('{"A": [[1,2],[3,4]], "B": [[0,0],[0,0],[0,0],[0,0]]}', r"A must be 4x4; got shape \(2, 2\)"),
        ('{"A": [[0,0,0,0],[1,0,0,0],[0,0,0,0],[0,0,1,0]], "B": [[0,"a"],[0,0],[0,0],[0,0]]}', r"B must be a 4x2 array of numbers"),
        ('{"A": [[NaN,0,0,0],[1,0,0,0],[0,0,0,0],[0,0,1,0]], "B": [[0,0],[0,0],[0,0],[0,0]]}', r"A must hold finite numbers"),
        ('{"x": {"K_M": 25.8}, "y": {"K_M": 1, "T_M": 1}, "coupling": {"k_wx_uy": 0, "k_wy_ux": 0}}', r"has no x.T_M"),
        ('{"x": {"K_M": -1, "T_M": 1}, "y": {"K_M": 1, "T_M": 1}, "coupling": {"k_wx_uy": 0, "k_wy_ux": 0}}',
         r"x.K_M must be a positive finite number; got -1"),
        ('{"x": {"K_M": 1, "T_M": 1}, "y": {"K_M": 1, "T_M": 1}, "coupling": {"k_wx_uy": 0, "k_wy_ux": 0},'
         ' "A": [[0,0,0,0],[1,0,0,0],[0,0,0,0],[0,0,1,0]], "B": [[0,0],[0,0],[0,0],[0,0]]}',
         r"A and B disagree with x, y and coupling"),
    ],
)
def test_bad_model_file_one_clear_error(tmp_path, content, match):
    path = tmp_path / "m.json"
    path.write_text(content)
    with pytest.raises(DataError, match=match):
        load_model_file(path)


def test_model_file_missing():
    with pytest.raises(DataError, match=r"model file 'nowhere.json' not found; expected the JSON that 'twin identify --out' writes"):
        load_model_file("nowhere.json")


# ------------------------------------------------------------------ command line


def test_cli_json_equals_model_file_and_is_seeded(tmp_path, capsys, small_job):
    out = tmp_path / "model.json"
    assert main(["identify", "--json", "--seed", "3", "--duration-s", "3", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text())
    assert json.dumps(printed) == json.dumps(small_job)  # the library and the CLI agree, bit for bit
    A, B, _, _ = load_model_file(out)
    assert np.array_equal(B, np.array(printed["B"]))
    # Refused before any work if it exists, unless --force.
    assert main(["identify", "--seed", "3", "--duration-s", "3", "--out", str(out)]) == 2
    assert "already exists; pass --force to overwrite it" in capsys.readouterr().err


def test_cli_data_in_counts(capsys):
    assert main(["identify", "--data", str(LOG), "--counts-per-rev", "4000"]) == 0
    text = capsys.readouterr().out
    assert "Identified from logged data" in text and "validation fit" in text and "whiteness" in text


@pytest.mark.parametrize(
    "argv, message",
    [
        (["identify", "--data", "missing.csv"], "twin: error: data file 'missing.csv' not found; expected a CSV file"),
        (["identify", "--data", str(LOG)], "gives the angles in encoder counts; expected the counts per rev"),
        (["identify", "--data", str(LOG), "--counts-per-rev", "4k"], "--counts-per-rev: item 1 of '4k': '4k' is not a whole number"),
        (["identify", "--data", str(LOG), "--kind", "prbs"], "--kind and --duration-s describe a twin experiment"),
        (["identify", "--duration-s", "-1"], "--duration-s must be a positive number of seconds; got -1.0"),
        (["identify", "--counts-per-rev", "4000"], "--validation-data and --counts-per-rev apply to --data only"),
    ],
)
def test_cli_bad_input_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_module_imports_neither_rerun_nor_control():
    code = "import sys, twin.identification; print('rerun' in sys.modules, 'control' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
