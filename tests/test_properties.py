"""Property-based tests (hypothesis): the paths as the twin builds them, the metrics of whole runs,
and the parsers of every file the twin reads, which must answer any input with a result or one
TwinError, never another exception.

(tests/test_paths.py and tests/test_metrics.py hold the properties of the path generators and the
metric functions themselves; these go through the twin's entry points: ``build_path`` with the
machine's travel in edge units, ``path_metrics`` of a whole run, ``load_params``, ``read_csv``,
``load_model_file``, ``load_experiment``.)
"""

import json
import math
import re
import string
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from twin.api import build_path
from twin.errors import DataError, ParamsError, PathError, TwinError
from twin.machine.params import GantryParams, load_params, params_from_dict
from twin.metrics import path_metrics
from twin.paths import make_path

T = 1e-3
REL = 1e-9
SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# --------------------------------------------------------------------- paths


@st.composite
def machines(draw):
    """The paper's machine with random travel limits, m."""
    p = GantryParams()
    for ax in ("x", "y"):
        lo = draw(st.floats(-0.2, -0.002))
        hi = draw(st.floats(0.002, 0.2))
        p = p.replace_axis(ax, travel_min_m=lo, travel_max_m=hi)
    return p


def _inside_travel(p, path):
    for i, ax in enumerate((p.x, p.y)):
        assert np.all(path.xy_m[:, i] >= ax.travel_min_m - 1e-12)
        assert np.all(path.xy_m[:, i] <= ax.travel_max_m + 1e-12)


@SETTINGS
@given(p=machines(), kind=st.sampled_from(["circle", "square"]), size_mm=st.floats(0.5, 60.0),
       feed_mm_s=st.floats(10.0, 120.0), accel_mm_s2=st.floats(20.0, 5000.0))
def test_contour_paths_are_continuous_within_feed_acceleration_and_travel_or_refused(p, kind, size_mm, feed_mm_s,
                                                                                    accel_mm_s2):
    try:
        path = build_path(p, kind, size_mm, feed_mm_s, accel_mm_s2)
    except PathError as exc:
        assert re.search(r"leaves the [XY] travel \[", str(exc)), exc
        event("refused: outside travel")
        return
    event("built")
    v, a = feed_mm_s * 1e-3, accel_mm_s2 * 1e-3
    _inside_travel(p, path)
    np.testing.assert_array_equal(path.xy_m[0], (0.0, 0.0))  # starts where the carriage rests
    # Continuous: no sample moves farther than the feed allows in one servo period.
    assert np.hypot(*np.diff(path.xy_m, axis=0).T).max() <= v * T * (1 + REL)
    assert path.speed_m_s.max() <= v * (1 + REL)
    # Tangential acceleration (along the velocity) within the limit; on a circle the normal part is v^2/R.
    speed = np.diff(path.speed_m_s)
    assert np.abs(speed).max() <= a * T * (1 + REL)
    if kind == "square":
        assert np.hypot(*path.a_m_s2.T).max() <= a * (1 + REL)
    assert path.speed_m_s[0] == 0.0 and path.speed_m_s[-1] == 0.0


@SETTINGS
@given(p=machines(), size_mm=st.floats(1e-3, 200.0), negative=st.booleans(), axis=st.sampled_from(["x", "y", "both"]))
def test_steps_stay_inside_the_travel_or_are_refused(p, size_mm, negative, axis):
    size_mm = -size_mm if negative else size_mm
    try:
        path = make_path("step", size_mm * 1e-3, 0.03, 0.5, (0.0, 0.0), T,
                         travel_m=((p.x.travel_min_m, p.x.travel_max_m), (p.y.travel_min_m, p.y.travel_max_m)), axis=axis)
    except PathError as exc:
        assert re.search(r"leaves the [XY] travel", str(exc)), exc
        event("refused: outside travel")
        return
    event("built")
    _inside_travel(p, path)
    assert path.t_s[0] == 0.0 and np.all(np.diff(path.t_s) > 0)


# --------------------------------------------------------------------- metrics

PATHS = {
    "circle": make_path("circle", 0.01, 0.03, 0.5, (0.0, 0.0), T),
    "square": make_path("square", 0.02, 0.03, 0.5, (0.0, 0.0), T),
}


@st.composite
def runs(draw):
    """A reference path and a plausible actual trajectory: lag, offset, smooth ripple and noise, m."""
    kind = draw(st.sampled_from(sorted(PATHS)))
    path = PATHS[kind]
    n = path.n_samples
    lag = draw(st.integers(0, 40))
    offset = np.array([draw(st.floats(-2e-3, 2e-3)), draw(st.floats(-2e-3, 2e-3))])
    amp = draw(st.floats(0.0, 1e-3))
    freq = draw(st.floats(0.1, 20.0))
    seed = draw(st.integers(0, 2**16))
    noise = draw(st.floats(0.0, 1e-4))
    t = path.t_s
    act = np.vstack([np.repeat(path.xy_m[:1], lag, axis=0), path.xy_m[: n - lag]]) + offset
    act = act + amp * np.column_stack([np.sin(2 * np.pi * freq * t), np.cos(2 * np.pi * freq * t)])
    act = act + noise * np.random.default_rng(seed).standard_normal(act.shape)
    return kind, act


def _shifted(kind, shift):
    return make_path(kind, PATHS[kind].size_m, 0.03, 0.5, tuple(shift), T)


@SETTINGS
@given(run=runs(), shift=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)))
def test_run_metrics_fit_at_most_100_contour_non_negative_and_translation_invariant(run, shift):
    kind, act = run
    m = path_metrics(PATHS[kind], act)
    for ax in ("x", "y"):
        assert m["fit_percent"][ax] <= 100.0
        assert 0.0 <= m["rms_error_m"][ax] <= m["max_error_m"][ax] * (1 + 1e-12)  # equal for a constant error
    assert 0.0 <= m["rms_contour_error_m"] <= m["max_contour_error_m"] * (1 + 1e-12)
    assert m["max_contour_error_m"] <= m["max_tracking_error_m"] * (1 + 1e-12) + 1e-15
    moved = _shifted(kind, shift)
    mm = path_metrics(moved, act + np.asarray(shift))
    for ax in ("x", "y"):
        assert mm["fit_percent"][ax] == pytest.approx(m["fit_percent"][ax], rel=1e-6, abs=1e-6)
        assert mm["rms_error_m"][ax] == pytest.approx(m["rms_error_m"][ax], rel=1e-6, abs=1e-12)
    for key in ("max_contour_error_m", "rms_contour_error_m", "max_tracking_error_m"):
        assert mm[key] == pytest.approx(m[key], rel=1e-6, abs=1e-11)


@SETTINGS
@given(run=runs())
def test_a_perfect_run_fits_100_with_no_contour_error(run):
    kind, _ = run
    path = PATHS[kind]
    m = path_metrics(path, path.xy_m)
    assert m["fit_percent"] == {"x": 100.0, "y": 100.0}
    assert m["max_contour_error_m"] == pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------- parsers

SECTIONS = {"x": [], "y": [], "coupling": ["k_wx_uy", "k_wy_ux"], "drive": ["command_limit_v"],
            "sim": ["timestep_s", "servo_period_s", "noslip_iterations"]}
AXIS_KEYS = ["K_M", "T_M", "lead_m", "carriage_mass_kg", "motor_mass_kg", "screw_mass_kg", "rotor_inertia_kg_m2",
             "screw_inertia_kg_m2", "coulomb_n", "coulomb_neg_n", "static_n", "stribeck_velocity_m_s", "viscous_n_s_m",
             "travel_min_m", "travel_max_m", "encoder_counts_per_rev", "encoder_noise_counts"]
SECTIONS["x"] = SECTIONS["y"] = AXIS_KEYS

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.floats(1e-7, 1.0),
    st.integers(-10, 10**7),
    st.sampled_from([0, 1, -1, 0.0, -0.0, 1e-300, 1e300, 2**26, 4000, 1e-4, 1e-3, 0.0003]),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=5), st.none())
values = st.one_of(scalars, st.lists(scalars, max_size=3), st.dictionaries(st.text(max_size=3), scalars, max_size=2))


@st.composite
def param_mappings(draw):
    """Mostly the real sections and keys (so the physics checks are reached), some junk."""
    out = {}
    for section in draw(st.lists(st.sampled_from(sorted(SECTIONS) + ["z", "X"]), max_size=4, unique=True)):
        if draw(st.integers(0, 20)) == 0:
            out[section] = draw(scalars)
            continue
        keys = SECTIONS.get(section, ["K_M"])
        table = {}
        for key in draw(st.lists(st.sampled_from(keys + ["junk"]), max_size=5, unique=True)):
            table[key] = draw(numbers) if draw(st.integers(0, 9)) else draw(values)
        out[section] = table
    return out


@settings(max_examples=300, deadline=None)
@given(data=param_mappings())
@example(data={"x": {"K_M": 1.1125369292536007e-308}})  # found by a random search: a vanishing K_M overflows
@example(data={"x": {"carriage_mass_kg": 2.64e156, "K_M": 2.64e156}})  # found in a fresh clone's run
@example(data={"x": {"K_M": 5e-324}})  # found by hand: a K_M that rounds the torque per volt to 0 divided by zero
# extreme but finite combinations: tiny masses against huge stiffness, huge leads, inertias, gains, frictions
@example(data={"y": {"carriage_mass_kg": 1e-300, "nut_stiffness_n_m": 1e300}})
@example(data={"y": {"carriage_mass_kg": 1e-300, "rigid_screw": True}})
@example(data={"x": {"rotor_inertia_kg_m2": 1e-300, "screw_inertia_kg_m2": 0.0, "carriage_mass_kg": 1e-300}})
@example(data={"x": {"lead_m": 0.1, "carriage_mass_kg": 1e300}})
@example(data={"x": {"rotor_inertia_kg_m2": 1e300, "screw_inertia_kg_m2": 1e300}})
@example(data={"x": {"equivalent_inertia_kg_m2": 1e300}})
@example(data={"x": {"coulomb_n": 1e300, "K_M": 1e-300}})
@example(data={"x": {"K_M": 1e300, "T_M": 1e-4}})
@example(data={"x": {"T_M": 99999999.0, "K_M": 1e-300}})
@example(data={"x": {"viscous_n_s_m": 1e300, "lead_m": 0.1}})
@example(data={"x": {"K_M": 1e200}, "y": {"carriage_mass_kg": 1e200, "motor_mass_kg": 1e200}})
@example(data={"x": {"peak_current_a": 1e300, "torque_constant_n_m_per_a": 1e300}})
@example(data={"x": {"drive_mode": "velocity", "torque_constant_n_m_per_a": 1e300, "velocity_gain_a_s_per_rad": 1e300,
                     "speed_scale_rad_s_per_v": 1.0, "peak_current_a": 1.0}})
@example(data={"x": {"drive_mode": "voltage", "torque_constant_n_m_per_a": 1e-300, "winding_resistance_ohm": 1e300,
                     "amplifier_gain_v_per_v": 1.0, "peak_current_a": 1.0}})
@example(data={"x": {"drive_mode": "current", "torque_constant_n_m_per_a": 1e-300, "amplifier_gain_a_per_v": 1e-300,
                     "motor_damping_n_m_s_per_rad": 1e-300, "peak_current_a": 1.0}})
def test_the_parameter_parser_answers_anything_with_a_machine_or_one_params_error(data):
    try:
        p = params_from_dict(data)
    except ParamsError as exc:
        assert "\n" not in str(exc) and str(exc)
        event("refused")
        return
    event("accepted")
    # A machine it accepts is one the twin can derive (finite physics, no overflow, positive where physics says).
    d = p.derived()
    for ad in (d.x, d.y):
        assert all(math.isfinite(v) for v in vars(ad).values())
        assert all(getattr(ad, k) > 0 for k in POSITIVE_DERIVED)


POSITIVE_DERIVED = ("moving_mass_kg", "rotating_inertia_kg_m2", "inertia_kg_m2", "m_per_rad", "torque_per_volt_n_m_v",
                    "torque_limit_n_m", "axial_stiffness_n_m", "axial_mode_hz", "K_M", "T_M")


@pytest.mark.parametrize("data, pattern", [
    ({"x": {"carriage_mass_kg": 2.64e156, "K_M": 2.64e156}},
     r"^\[x\] K_M = 2\.64e\+156 and carriage_mass_kg = 2\.64e\+156 give the axis a non-finite torque_per_volt_n_m_v "
     r"\(inf\); expected physically sized values$"),
    ({"x": {"K_M": 5e-324}}, r"^\[x\] K_M = 5e-324 gives the axis no physics it can derive \(float division by zero\)"),
    ({"x": {"coulomb_n": 1e300, "K_M": 1e-300, "T_M": 0.03}},  # T_M changed too, but not to blame
     r"^\[x\] K_M = 1e-300 and coulomb_n = 1e\+300 give the axis a non-finite breakaway_v"),
    ({"x": {"K_M": 1e200}, "y": {"carriage_mass_kg": 1e200, "motor_mass_kg": 1e200}},
     r"^\[x\] K_M = 1e\+200 gives the axis a non-finite torque_per_volt_n_m_v"),
    ({"x": {"peak_current_a": 1e300, "torque_constant_n_m_per_a": 1e300}},
     r"^\[x\] torque_constant_n_m_per_a = 1e\+300 and peak_current_a = 1e\+300 give the axis a non-finite "
     r"torque_limit_n_m"),
    ({"x": {"drive_mode": "voltage", "torque_constant_n_m_per_a": 1e-300, "winding_resistance_ohm": 1e300,
            "amplifier_gain_v_per_v": 1.0, "peak_current_a": 1.0}},
     r"^\[x\] the drive is too slow for the physics step to resolve \(one step multiplies the speed by 1\.0: it "
     r"never decays\)"),
], ids=["mass-and-gain", "vanishing-gain", "friction-over-gain", "gain-over-the-y-axis", "torque-limit", "no-decay"])
def test_a_machine_whose_physics_cannot_be_derived_is_refused_naming_its_keys(data, pattern):
    with pytest.raises(ParamsError, match=pattern):
        params_from_dict(data)


def test_the_property_tests_are_derandomised_unless_asked_for_a_wide_search():
    """CI draws the same examples every run (conftest's default profile); TWIN_HYPOTHESIS=wide searches afresh."""
    import os

    if os.environ.get("TWIN_HYPOTHESIS", "default") != "default":
        pytest.skip("a wide search was asked for")
    assert settings().derandomize and settings().database is None
    own = test_the_parameter_parser_answers_anything_with_a_machine_or_one_params_error
    assert own._hypothesis_internal_use_settings.derandomize


def _tmp_file(data: bytes, suffix: str) -> Path:
    f = tempfile.NamedTemporaryFile(suffix=suffix, delete=False)
    f.write(data)
    f.close()
    return Path(f.name)


toml_text = st.one_of(
    st.text(alphabet=string.printable, max_size=80),
    st.builds(lambda a, b: f"[{a}]\n{b} = {{}}\n".replace("{}", "1"), st.sampled_from(list(SECTIONS)), st.text(max_size=8)),
    st.builds(lambda s, k, v: f"[{s}]\n{k} = {v}\n", st.sampled_from(list(SECTIONS) + ["sweep", "friction"]),
              st.sampled_from(AXIS_KEYS + ["controller", "size_mm", "seed"]),
              st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e999", "\"a\"", "[]", "[1, \"a\"]", "{a = 1}",
                               "true", "1979-05-27", "0x10", "1_000", "'''x'''", ""])),
)


@settings(max_examples=200, deadline=None)
@given(text=toml_text, binary=st.booleans())
def test_parameter_and_experiment_files_give_a_result_or_one_twin_error(text, binary):
    from twin.sweep import load_experiment, spec_from_mapping

    data = text.encode("utf-16" if binary else "utf-8")
    f = _tmp_file(data, ".toml")
    try:
        for read in (load_params, lambda path: spec_from_mapping(load_experiment(path))):
            try:
                read(f)
            except TwinError as exc:
                assert "\n" not in str(exc).strip(), exc
    finally:
        f.unlink()


CSV_NAMES = ["time_s", "u_x_v", "u_y_v", "theta_x_rad", "theta_y_rad", "theta_x_counts", "theta_y_counts", "other"]
fields = st.one_of(
    st.floats(-1e3, 1e3).map(repr),
    st.sampled_from(["", "nan", "inf", "-inf", "1e999", "x", " 1 ", '"2"', "1,2", "0x1", "1e-320", "--1", "NaN"]),
)


@st.composite
def csv_headers(draw):
    """The columns of a log in any order and case, sometimes spoilt: one dropped, one twice, both units, junk."""
    angles = draw(st.sampled_from([["theta_x_rad", "theta_y_rad"], ["theta_x_counts", "theta_y_counts"]]))
    cols = draw(st.permutations(["time_s", "u_x_v", "u_y_v", *angles] + (["other"] if draw(st.booleans()) else [])))
    spoil = draw(st.sampled_from(["none"] * 6 + ["drop", "twice", "both units", "upper"]))
    if spoil == "drop":
        cols.pop(draw(st.integers(0, len(cols) - 1)))
    elif spoil == "twice":
        cols.append(draw(st.sampled_from(cols)))
    elif spoil == "both units":
        cols.append("theta_x_rad" if "theta_x_counts" in cols else "theta_x_counts")
    elif spoil == "upper":
        cols = [c.upper() for c in cols]
    return cols


@st.composite
def csv_texts(draw):
    """A CSV log: a header (:func:`csv_headers`), comment lines, and either a long, mostly valid record
    (so the checks on time, size and excitation are reached) or a few rows of odd fields."""
    cols = draw(csv_headers())
    lines = ["# a comment"] if draw(st.booleans()) else []
    lines.append(",".join(cols))
    if draw(st.integers(0, 3)):
        n = draw(st.integers(150, 320))
        dt = draw(st.sampled_from([1e-3, 1e-3, 1e-3, 2e-3, -1e-3, 0.0]))
        jitter_at = draw(st.integers(0, n))
        jitter = draw(st.sampled_from([0.0, 0.0, 5e-6, 5e-4]))
        constant_input = draw(st.sampled_from([None, None, "u_x_v", "u_y_v"]))
        bad_at = draw(st.one_of(st.none(), st.tuples(st.integers(0, n - 1), st.integers(0, len(cols) - 1), fields)))
        rng = np.random.default_rng(draw(st.integers(0, 1000)))
        long_row = draw(st.integers(0, 9 * n))  # now and then one row with a field too many
        for k in range(n):
            row = []
            for j, c in enumerate(cols):
                c = c.lower()
                if bad_at is not None and bad_at[:2] == (k, j):
                    row.append(bad_at[2])
                elif c == "time_s":
                    row.append(repr(k * dt + (jitter if k == jitter_at else 0.0)))
                elif c == constant_input:
                    row.append("0.5")
                else:
                    row.append(repr(float(rng.standard_normal())))
            if k == long_row:
                row.append("1")
            lines.append(",".join(row))
    else:
        for _ in range(draw(st.integers(0, 5))):
            lines.append(",".join(draw(fields) for _ in range(draw(st.integers(0, len(cols) + 1)))))
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(text=csv_texts(), counts=st.sampled_from([None, 4000, 4000, (4000, 2000)]), bom=st.booleans())
def test_the_csv_reader_answers_anything_with_a_record_or_one_data_error(text, counts, bom):
    from twin.identification import read_csv

    f = _tmp_file((b"\xef\xbb\xbf" if bom else b"") + text.encode(), ".csv")
    try:
        e = read_csv(f, counts_per_rev=counts)
    except DataError as exc:
        assert "\n" not in str(exc), exc
        event("refused: " + re.sub(r"'[^']*'|\d+|-?[\d.e+-]+", "_", str(exc))[:60])
        return
    finally:
        f.unlink()
    event("accepted")
    assert e.n_samples >= 200 and np.all(np.isfinite(e.theta_rad)) and np.all(np.diff(e.t_s) > 0)


json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5),
              st.text(max_size=3)),
    lambda children: st.one_of(st.lists(children, max_size=5), st.dictionaries(
        st.sampled_from(["A", "B", "C", "D", "x", "y", "coupling", "K_M", "T_M", "k_wx_uy", "k_wy_ux", "q"]),
        children, max_size=5)),
    max_leaves=30,
)




def _spoil(draw, node):
    """Replace one leaf or entry of a model mapping (or drop it) with an odd JSON value."""
    if isinstance(node, dict) and node:
        key = draw(st.sampled_from(sorted(node)))
        choice = draw(st.integers(0, 3))
        if choice == 0:
            return {k: v for k, v in node.items() if k != key}
        if choice == 1:
            return {**node, key: draw(json_values)}
        return {**node, key: _spoil(draw, node[key])}
    if isinstance(node, list) and node:
        i = draw(st.integers(0, len(node) - 1))
        return node[:i] + [_spoil(draw, node[i])] + node[i + 1:]
    return draw(json_values)


@st.composite
def model_objects(draw):
    """The model file 'twin identify --out' writes (parameters, matrices or both), often spoilt in one place."""
    from twin.machine import linear

    A, B, _, _ = linear.paper_model()
    params = {"x": {"K_M": linear.PAPER_K_M_X, "T_M": linear.PAPER_T_M_X},
              "y": {"K_M": linear.PAPER_K_M_Y, "T_M": linear.PAPER_T_M_Y},
              "coupling": {"k_wx_uy": linear.PAPER_K_WX_UY, "k_wy_ux": linear.PAPER_K_WY_UX}}
    form = draw(st.sampled_from(["params", "matrices", "both"]))
    obj = {**(params if form != "matrices" else {}),
           **({"A": A.tolist(), "B": B.tolist()} if form != "params" else {})}
    for _ in range(draw(st.integers(0, 2))):
        obj = _spoil(draw, obj)
    return obj


@settings(max_examples=200, deadline=None)
@given(obj=st.one_of(json_values, model_objects(), model_objects()))
def test_the_model_file_reader_answers_anything_with_a_model_or_one_data_error(obj):
    from twin.identification import load_model_file

    f = _tmp_file(json.dumps(obj).encode(), ".json")
    try:
        A, B, C, D = load_model_file(f)
    except DataError as exc:
        assert "\n" not in str(exc), exc
        event("refused")
        return
    finally:
        f.unlink()
    event("accepted")
    assert A.shape == (4, 4) and B.shape == (4, 2) and np.all(np.isfinite(A)) and np.all(np.isfinite(B))


GRID_VALUES = {
    "controller": st.sampled_from(["pole-placement", "servo-designed", "pid", "", "lqr-energy"]),
    "path": st.sampled_from(["circle", "square", "step", "oval"]),
    "size_mm": numbers, "feed_mm_s": numbers, "accel_mm_s2": numbers, "ff_smooth_rad_s": numbers,
    "friction_comp": st.sampled_from(["on", "off", True, False, "maybe", 1]), "seed": numbers,
}
FRICTION = ["coulomb_n", "coulomb_neg_n", "static_n", "stribeck_velocity_m_s", "viscous_n_s_m", "coulomb"]


@st.composite
def experiment_mappings(draw):
    out = {}
    for key in draw(st.lists(st.sampled_from(sorted(GRID_VALUES) + ["friction", "bogus"]), max_size=5, unique=True)):
        if key == "friction":
            table = {}
            for k in draw(st.lists(st.sampled_from(FRICTION + ["x", "y"]), max_size=3, unique=True)):
                if k in ("x", "y"):
                    table[k] = draw(st.one_of(st.dictionaries(st.sampled_from(FRICTION), st.lists(numbers, max_size=3),
                                                              max_size=2), scalars))
                else:
                    table[k] = draw(st.one_of(st.lists(numbers, max_size=3), numbers, values))
            out[key] = draw(st.one_of(st.just(table), scalars)) if draw(st.integers(0, 9)) == 0 else table
        else:
            strat = GRID_VALUES.get(key, scalars)
            out[key] = draw(st.one_of(strat, st.lists(strat, max_size=3), values))
    return out


@settings(max_examples=300, deadline=None)
@given(data=experiment_mappings())
def test_the_sweep_grid_parser_answers_anything_with_a_grid_or_one_data_error(data):
    from twin.sweep import spec_from_mapping

    try:
        spec = spec_from_mapping(data, where="the test grid")
    except DataError as exc:
        assert "\n" not in str(exc), exc
        event("refused")
        return
    event("accepted")
    assert spec.n_points >= 1 and len({p.point_id for p in spec.points()}) == spec.n_points


# --------------------------------------------------------------------- the sweep store under faults

# A study whose points cost 20 ms each, written by real processes: the store is what is tested here (the real
# closed-loop sweep through it: tests/test_sweep.py, test_faults.py).
STORE_WRITER = '''
import sys, time
from dataclasses import dataclass
from twin.engine.run import run_points  # the engine alone: a writer starts in a third of the time of twin.sweep
from twin.errors import TwinError

COLS = (("point_id", "string"), ("index", "int64"), ("error", "string"), ("sweep", "string"),
        ("value", "float64"), ("flag", "bool"))


@dataclass(frozen=True)
class Point:
    index: int

    @property
    def point_id(self):
        return f"p{self.index:03d}"


@dataclass(frozen=True)
class Ctx:
    sweep_id: str


DELAY_S = 0.02


def task(ctx, p):
    time.sleep(DELAY_S)
    return {"point_id": p.point_id, "index": p.index, "error": None, "sweep": ctx.sweep_id,
            "value": p.index * 0.1 + 1.0 / 3.0 + len(ctx.sweep_id), "flag": p.index % 3 == 0}


def failed(ctx, p, message):
    return {"point_id": p.point_id, "index": p.index, "error": message, "sweep": ctx.sweep_id}


def run(sweep, n, force):
    return run_points([Point(i) for i in range(n)], Ctx(sweep), "t.csv", spec={"sweep": sweep, "n": n},
                         task=task, failed=failed, columns=COLS, workers=0, force=force)


if __name__ == "__main__":
    DELAY_S = float(sys.argv[4])
    try:
        run(sys.argv[1], int(sys.argv[2]), sys.argv[3] == "force")
    except KeyboardInterrupt:
        sys.exit(130)
    except TwinError as exc:
        print(f"twin: error: {exc}", file=sys.stderr)
        sys.exit(2)
'''
STORE_N = {"A": 10, "B": 3}
WRITER: dict = {"__name__": "store_writer"}
exec(compile(STORE_WRITER, "store_writer", "exec"), WRITER)  # the same study in this process, for the reference


def _store_rows(folder: Path) -> dict[str, dict[str, dict]]:
    """Every finished row anywhere in the folder (the database and the kept databases), by sweep and point."""
    from twin import sweep as sw

    found: dict[str, dict[str, dict]] = {}
    for db in [folder / "t.csv.sqlite", *sorted(folder.glob("t.csv.kept-*.sqlite"))]:
        if not db.exists():
            continue
        meta, rows = sw.read_store(db)
        for r in rows:
            assert r["sweep"] == meta["sweep_id"]
            found.setdefault(meta["sweep_id"], {}).setdefault(r["point_id"], r)
    return found


def _wait_rows(proc, folder: Path, n: int, timeout_s: float = 60.0) -> None:
    import time

    from twin import sweep as sw

    t_end = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < t_end:
        try:
            if len(sw.read_store(folder / "t.csv.sqlite")[1]) >= n:
                return
        except DataError:
            pass
        time.sleep(0.005)


def _lock_holder(folder: Path) -> int | None:
    """The process the store's writer lock names, if one is held."""
    try:
        return json.loads((folder / "t.csv.sqlite.lock").read_text()).get("pid")
    except (OSError, ValueError):
        return None


store_actions = st.lists(st.one_of(
    st.tuples(st.just("kill"), st.integers(0, 6)),       # SIGKILL after k more rows
    st.tuples(st.just("interrupt"), st.integers(0, 6)),  # SIGINT after k more rows
    st.tuples(st.just("second"), st.integers(0, 3)),     # while one writes, a second and a --force writer come
    st.tuples(st.just("other"), st.just(0)),             # another sweep with --force, to its end
    st.tuples(st.just("resume"), st.just(0)),            # this sweep, to its end (without --force)
), min_size=1, max_size=5)


@pytest.mark.slow
@settings(max_examples=int(__import__("os").environ.get("TWIN_FAULT_EXAMPLES", "6")), deadline=120_000, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(actions=store_actions)
def test_store_fault_injection_rows_only_grow_and_a_finished_sweep_equals_an_uninterrupted_run(actions):
    """Random writers, kills (SIGKILL of a real writer process), interrupts, concurrent and --force writers and
    resumes on one store: the finished rows only grow (moved aside by --force, never lost or changed), no one
    writes beside a running writer, and the finished sweep's table equals an uninterrupted run's. Six examples
    in the suite (about 30 s); TWIN_FAULT_EXAMPLES=50 for a longer hunt."""
    import os
    import signal
    import subprocess
    import sys

    from twin import sweep as sw

    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": str(root)}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "writer.py").write_text(STORE_WRITER)

        def start(sweep, force=False, delay_s=0.02):
            return subprocess.Popen([sys.executable, "writer.py", sweep, str(STORE_N[sweep]), "force" if force else "-",
                                     str(delay_s)], cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)

        def finish(proc):
            _, err = proc.communicate(timeout=60)
            return proc.returncode, err.decode()

        def count():
            return len(_store_rows(folder).get("A", {}))

        seen: dict[str, dict[str, dict]] = {}
        for kind, k in actions:
            if kind in ("kill", "interrupt", "second"):
                # A slow writer when others come: they start (about a second) while it still writes.
                slow = kind == "second" and count() <= STORE_N["A"] - 6
                proc = start("A", force=False, delay_s=0.5 if slow else 0.02)
                _wait_rows(proc, folder, count() + (max(k, 1) if slow else k))
                if slow and _lock_holder(folder) == proc.pid:  # it writes: nobody may write beside it
                    for sweep, force in (("A", False), ("B", True)):  # --force must not get past the writer
                        code, err = finish(start(sweep, force=force))
                        assert code == 2 and err.startswith(f"twin: error: another twin sweep is writing 't.csv' "
                                                            f"(sweep A, process {proc.pid} on "), err
                if proc.poll() is None:
                    proc.send_signal(signal.SIGKILL if kind != "interrupt" else signal.SIGINT)
                code, err = finish(proc)
                # -SIGINT: the interrupt came while the interpreter started or ended, before or after any store work
                assert code in (0, 2, 130, -signal.SIGKILL, -signal.SIGINT), err
                if code == 2:  # the store held the other sweep: refused without --force, in one line
                    assert err.count("\n") == 1 and "holds a different sweep (sweep B" in err, err
                if code == 130 and (folder / "t.csv.sqlite").exists():  # after Ctrl-C the table holds every row
                    assert sw.read_table(folder / "t.csv", WRITER["COLS"]) == sw.read_store(folder / "t.csv.sqlite")[1]
                elif code == 130:  # interrupted before any row: no files left behind
                    assert sorted(p.name for p in folder.iterdir() if not p.name.startswith("t.csv.kept-")) == \
                        ["writer.py"]
            else:
                code, err = finish(start("B" if kind == "other" else "A", force=kind == "other"))
                assert code in (0, 2), err
            now = _store_rows(folder)
            for sweep, rows in seen.items():  # finished rows only grow: kept aside, never lost
                assert set(rows) <= set(now.get(sweep, {})), (kind, sweep)
                for pid, row in rows.items():
                    assert now[sweep][pid] == row
            seen = now

        # Finish the sweep (with --force if the store holds the other one: its rows are kept aside too).
        code, err = finish(start("A", force=False))
        if code == 2:
            code, err = finish(start("A", force=True))
        assert code == 0, err
        with tempfile.TemporaryDirectory() as ref_dir:  # one uninterrupted run, in this process
            cwd = os.getcwd()
            os.chdir(ref_dir)
            try:
                reference = WRITER["run"]("A", STORE_N["A"], False).rows
            finally:
                os.chdir(cwd)
        assert sw.read_table(folder / "t.csv", WRITER["COLS"]) == reference
        assert sw.read_store(folder / "t.csv.sqlite")[1] == reference
        for sweep, rows in _store_rows(folder).items():  # and whatever was kept aside is intact
            assert set(seen.get(sweep, {})) <= set(rows)
        assert not (folder / "t.csv.sqlite.lock").exists()
