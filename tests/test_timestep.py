"""The physics step follows the model: chosen from the machine's modes, checked when stated, reported by ``twin model``."""

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import EXAMPLES

from twin.errors import ParamsError
from twin.loop.registry import Design
from twin.machine.params import (
    GantryParams,
    SimParams,
    dump_params,
    load_params,
    params_from_dict,
)
from twin.paths import step_path


def _rigid(p: GantryParams) -> GantryParams:
    return p.replace_axis("x", rigid_screw=True).replace_axis("y", rigid_screw=True)


def _stiff(p: GantryParams) -> GantryParams:
    """Screw, nut and bearing each 100 times stiffer: the axial stiffness x100, the modes x10."""
    def axis(a):
        return dataclasses.replace(a, nut_stiffness_n_m=100 * a.nut_stiffness_n_m, screw_loaded_length_m=a.screw_loaded_length_m / 100,
                                   bearing_stiffness_n_m=100 * a.bearing_stiffness_n_m)
    return dataclasses.replace(p, x=axis(p.x), y=axis(p.y))


def _at(p: GantryParams, h: float) -> GantryParams:
    return dataclasses.replace(p, sim=SimParams(timestep_s=h, servo_period_s=p.sim.servo_period_s))


# The step each example machine gets (models/README.md, "The physics step"), and what sets it.
EXAMPLE_STEPS = {
    "fast_router.toml": (2e-4, True),  # stated
    "heavy_table.toml": (1e-4, False),
    "lab_table.toml": (1e-4, False),  # its servo period
    "ubc_single_axis.toml": (1e-4, False),
    "ubc_single_axis_calibrated.toml": (1e-4, False),
    "ubc_xy_table.toml": (1e-4, False),  # its servo period
    "ubc_xy_table_calibrated.toml": (1e-4, False),
}


def test_the_default_machine_keeps_its_step_and_the_examples_theirs():
    p = GantryParams()
    assert p.sim.timestep_s == 1e-4 and not p.sim.timestep_stated and p.sim.steps_per_tick == 10  # bit for bit
    ch = p.timestep()
    # Two modes ask for ten steps a tick: the Y axial mode (omega h = 0.58 at 0.1 ms, 0.64 at 1/9 ms) and the
    # Coulomb friction's smoothing (0.2 ms, kept by h <= 0.1 ms); the friction's bound is the tighter.
    y = next(m for m in ch.modes if m.key == "y.axial")
    assert y.rate_rad_s * 1e-4 == pytest.approx(0.58, abs=0.005) and y.rate_rad_s * 1e-3 / 9 > 0.6
    assert ch.limited_by.key == "coulomb_smoothing"
    for name, (h, stated) in EXAMPLE_STEPS.items():
        q = load_params(EXAMPLES / name)
        assert (q.sim.timestep_s, q.sim.timestep_stated) == (pytest.approx(h, rel=1e-12), stated), name
    assert sorted(EXAMPLE_STEPS) == sorted(f.name for f in EXAMPLES.glob("*.toml"))


def test_the_friction_time_constant_is_the_model_files():
    from twin.machine.mjcf import build_model
    from twin.machine.timestep import FRICTION_TIME_CONSTANT_S

    m = build_model(GantryParams())
    assert set(m.dof_solref[:, 0].tolist()) == {FRICTION_TIME_CONSTANT_S}  # solreffriction of every joint


def test_rigid_and_stiff_machines_get_the_step_their_modes_ask():
    rigid = _rigid(GantryParams())
    assert rigid.sim.timestep_s == 1e-4 and rigid.timestep().limited_by.key == "coulomb_smoothing"  # friction stays
    free = rigid.without_friction()  # no axial mode, no friction constraint: the drive poles alone (1/T_M)
    assert free.sim.timestep_s == 1e-3 and free.timestep().limited_by is None
    stiff = _stiff(GantryParams())
    omega = 2 * math.pi * stiff.derived().y.axial_mode_hz
    assert stiff.sim.timestep_s == pytest.approx(1e-3 / 97, rel=1e-12)  # the largest 1 ms / n with omega h <= 0.6
    assert 0.59 < omega * stiff.sim.timestep_s <= 0.6 < omega * 1e-3 / 96
    assert stiff.timestep().limited_by.key == "y.axial"
    # A changed machine chooses again; a stated step stays.
    half = free.replace_axis("x", rigid_screw=False)  # X's 469 Hz axial mode back, no friction: 1 ms / 5
    assert half.sim.timestep_s == 2e-4 and half.timestep().limited_by.key == "x.axial"
    assert _stiff(_at(GantryParams(), 1e-5)).sim.timestep_s == 1e-5


def test_a_chosen_step_is_not_written_back_and_reads_back_the_same(tmp_path):
    stiff = _stiff(GantryParams())
    text = dump_params(stiff)
    assert "timestep_s" not in text
    (tmp_path / "m.toml").write_text(text)
    assert load_params(tmp_path / "m.toml") == stiff
    assert "timestep_s" in dump_params(_at(stiff, 5e-6))


@pytest.fixture(scope="module")
def design():
    return Design.of(None, GantryParams())


@pytest.mark.parametrize("kind,duration_s", [("default", 0.1), ("rigid", 0.1), ("stiff", 0.04)])
def test_the_chosen_step_runs_within_half_a_step_of_travel_of_a_tenth_of_it(design, kind, duration_s):
    """A 1 mm step of both axes under pole placement: the chosen step against a tenth of it, positions of both axes.

    Every mode is resolved (the rule); what is left is semi-implicit Euler's first-order lead of the position,
    at most h v / 2 with v the peak speed: the tolerance (1 um at least, an encoder count is 1.25 um)."""
    p = {"default": GantryParams(), "rigid": _rigid(GantryParams()).without_friction(),
         "stiff": _stiff(GantryParams())}[kind]
    h = p.sim.timestep_s
    path = step_path("both", 1e-3, (0.0, 0.0), p.sim.servo_period_s, settle_s=duration_s)
    import twin

    runs = [twin.run(twin.Machine(q), design.controller("pole-placement"), path).trajectory for q in (p, _at(p, h / 10))]
    dev = np.max(np.abs(runs[0].xy_m - runs[1].xy_m), axis=0)
    v_peak = np.max(np.abs(np.diff(runs[1].xy_m, axis=0)), axis=0) / p.sim.servo_period_s
    tol = np.maximum(1e-6, h * v_peak / 2)
    print(f"{kind}: h = {h:.4g} s, deviation {dev * 1e6} um, tolerance {tol * 1e6} um")
    assert np.all(dev <= tol), (dev, tol)
    assert np.all(runs[1].xy_m[-1] > 0.8e-3)  # and the step happened


@pytest.mark.parametrize("data,message", [
    ({"sim": {"timestep_s": 5e-4}},
     r"^\[sim\] timestep_s = 0.0005 s under-resolves the Y axial mode at 923.1 Hz \(omega\*h = 2.9, at most 2 is "
     r"accepted\); expected timestep_s <= 0.00034 s or leave it out to let the twin choose$"),
    ({"x": {"T_M": 5e-5}, "sim": {"timestep_s": 1e-4}},
     r"^\[sim\] timestep_s = 0.0001 s under-resolves the X drive pole 1/T_M \(time constant 5e-05 s\) "
     r"\(\|lambda\|\*h = 2, at most 1 is accepted\)"),
    ({"x": {"drive_mode": "current", "amplifier_gain_a_per_v": 1.0, "motor_damping_n_m_s_per_rad": 1e-3,
            "current_loop_bandwidth_hz": 5000.0}, "sim": {"timestep_s": 1e-4}},
     r"^\[sim\] timestep_s = 0.0001 s under-resolves the X current loop \(time constant 3.18e-05 s\) "
     r"\(\|lambda\|\*h = 3.1, at most 1 is accepted\)"),
    ({"y": {"friction_model": "lugre", "presliding_stiffness_n_m": 1e9}, "sim": {"timestep_s": 1e-4}},
     r"^\[sim\] timestep_s = 0.0001 s under-resolves the Y presliding mode \(LuGre sigma_0 = 1e\+09 N/m against "
     r"1.5 kg\) at 4109 Hz \(omega\*h = 2.6, at most 1 is accepted\)"),
])
def test_a_stated_step_that_under_resolves_a_mode_is_refused_naming_it(data, message):
    with pytest.raises(ParamsError, match=message) as exc:
        params_from_dict(data)
    assert "\n" not in str(exc.value)
    unstated = {k: {kk: vv for kk, vv in v.items() if kk != "timestep_s"} for k, v in data.items()}
    p = params_from_dict(unstated)  # left out, the twin chooses a step that resolves it
    assert all(m.rate_rad_s * p.sim.timestep_s <= m.chosen * (1 + 1e-9) for m in p.timestep().modes)


def test_a_stated_step_between_the_bounds_is_the_users_and_reported():
    p = params_from_dict({"sim": {"timestep_s": 2e-4}})  # Y axial omega h = 1.16: accepted
    assert p.sim.timestep_stated and p.timestep().stated
    assert "stretches the Coulomb friction's smoothing to 2 h = 0.4 ms" in p.timestep().reason()


def test_twin_model_reports_the_step_and_why(run_cli, tmp_path):
    code, out, _ = run_cli("model", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["timestep_s"] == 1e-4
    t = d["timestep"]
    assert (t["s"], t["stated"], t["steps_per_tick"], t["limited_by"]) == (1e-4, False, 10, "coulomb_smoothing")
    assert t["rate_h"] == pytest.approx(0.5) and t["mode_hz"] == pytest.approx(1 / (2 * math.pi * 2e-4))
    modes = {m["key"]: m for m in t["modes"]}
    assert set(modes) == {"x.axial", "y.axial", "x.drive_pole", "y.drive_pole", "coulomb_smoothing"}
    assert modes["y.axial"]["hz"] == pytest.approx(923.1, abs=0.1) and modes["y.axial"]["refused_above"] == 2.0
    (tmp_path / "rigid.toml").write_text("[x]\nrigid_screw = true\ncoulomb_n = 0.0\nnut_drag_torque_n_m = 0.0\n"
                                         "[y]\nrigid_screw = true\ncoulomb_n = 0.0\nnut_drag_torque_n_m = 0.0\n")
    code, out, _ = run_cli("model", "--json", "--params", tmp_path / "rigid.toml")
    t = json.loads(out)["timestep"]
    assert (t["s"], t["limited_by"], t["mode_hz"]) == (1e-3, "servo_period", None)
    code, out, _ = run_cli("model")
    lines = [line for line in out.splitlines() if line.startswith("  physics step")]
    assert lines == ["  physics step 0.0001 s (10 per servo period), chosen: the Coulomb friction's smoothing (MuJoCo's "
                     "friction-loss constraint) (time constant 0.0002 s) (|lambda|*h = 0.5; the twin chooses "
                     "|lambda|*h <= 0.5)"]
