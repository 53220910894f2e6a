"""Faults: a diverging run stops at once with its time and last good state; an unstable design is
refused or reported with its closed-loop poles; saturation is flagged; a sweep survives failing
points and dying worker processes without losing a row."""

import dataclasses
import json
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from twin import sweep as sw
from twin.api import build_path
from twin.errors import SimulationError, TwinError
from twin.loop.closedloop import run_closed_loop
from twin.loop.lineartwin import sampled_loop_poles
from twin.loop.registry import CONTROLLERS, Design, loop_stability
from twin.machine import ticks
from twin.machine.params import GantryParams
from twin.machine.sim import _FATAL_WARNINGS, Twin
from twin.paths import step_path

STATE = r"theta = \((\S+), (\S+)\) rad, omega = \((\S+), (\S+)\) rad/s"


@pytest.fixture(scope="module")
def designs():
    return Design.of(None, GantryParams())


def _one_error_line(code, out, err):
    assert code == 2 and out == "", (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("twin: error: "), err
    return lines[0]


# ------------------------------------------------------------------ divergence


class _Fault:
    """Wraps a runtime controller; at tick ``k`` it spoils the command or the twin's state with NaN."""

    def __init__(self, inner, k, *, twin=None):
        self.inner, self.k, self.twin, self.calls = inner, k, twin, 0

    def reset(self):
        self.inner.reset()
        self.calls = 0

    def __call__(self, *args, out=None, **kw):
        u = self.inner(*args, out=out, **kw)
        if self.calls == self.k:
            if self.twin is None:
                u[:] = np.nan
            else:
                self.twin.data.qvel[0] = np.nan
        self.calls += 1
        return u


class _CountingTwin(Twin):
    def __init__(self, *a, **kw):
        self.ticks = 0
        super().__init__(*a, **kw)

    def tick(self, u_v):
        self.ticks += 1
        super().tick(u_v)


@pytest.mark.parametrize("spoil, warning", [("command", "mjWARN_BADCTRL"), ("state", "mjWARN_BADQVEL")])
def test_nan_stops_the_run_in_that_tick_with_the_last_good_state(designs, spoil, warning, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo's default warning handler writes MUJOCO_LOG.TXT here
    p = GantryParams()
    path = build_path(p, "circle", 5.0)
    good = run_closed_loop(p, designs.controller("pole-placement").runtime(p), path, seed=0)
    k = 300
    tw = _CountingTwin(p, seed=0)
    ctrl = _Fault(designs.controller("pole-placement").runtime(p), k, twin=tw if spoil == "state" else None)
    with pytest.raises(SimulationError) as info:
        run_closed_loop(p, ctrl, path, name="pole-placement", seed=0, twin=tw)
    msg = str(info.value)
    assert re.search(rf"diverged between t = 0\.3000 s and 0\.3010 s \(MuJoCo warning {warning}\)", msg), msg
    # Stopped at once: no tick, no controller call after the bad one.
    assert tw.ticks == k + 1 and ctrl.calls == k + 1
    m = re.search(r"last good state at t = 0\.3000 s: " + STATE, msg)
    assert m, msg
    th_x, th_y, w_x, w_y = (float(v) for v in m.groups())
    # The reported state is the undisturbed run's at that tick (6 significant digits).
    np.testing.assert_allclose([th_x, th_y], good.theta_rad[k], rtol=1e-5)
    np.testing.assert_allclose([w_x, w_y], good.omega_rad_s[k], rtol=1e-5)


class _WarnAt:
    """Wraps a runtime controller; at tick ``k`` it raises one of MuJoCo's warning counters, as MuJoCo does
    when it finds a bad state or runs out of constraint memory (which the gantry's few constraints never do)."""

    def __init__(self, inner, k, twin, kind):
        self.inner, self.k, self.twin, self.kind, self.calls = inner, k, twin, kind, 0

    def reset(self):
        self.inner.reset()
        self.calls = 0

    def __call__(self, *args, out=None, **kw):
        if self.calls == self.k:
            self.twin.data.warning[self.kind].number += 1
        self.calls += 1
        return self.inner(*args, out=out, **kw)


@pytest.mark.parametrize("kind", _FATAL_WARNINGS, ids=lambda k: mujoco.mjtWarning(k).name)
def test_every_fatal_mujoco_warning_stops_the_run_in_its_tick(designs, kind):
    p = GantryParams()
    path = build_path(p, "circle", 2.0)
    tw = _CountingTwin(p, seed=0)
    ctrl = _WarnAt(designs.controller("servo-designed").runtime(p), 50, tw, kind)
    with pytest.raises(SimulationError, match=rf"between t = 0\.0500 s and 0\.0510 s \(MuJoCo warning "
                                              rf"{mujoco.mjtWarning(kind).name}\).*last good state at t = 0\.0500 s"):
        run_closed_loop(p, ctrl, path, name="servo-designed", twin=tw)
    assert tw.ticks == 51


def _warning_on_floats(base, tw, events):
    """``base`` (a runtime controller with ``step_floats``) made to raise MuJoCo's warning counter ``kind`` at
    each tick ``k`` of ``events`` (k, kind) inside its ``step_floats``: the fused loop on floats runs it."""

    class WarnOnFloats(type(base)):
        calls = 0

        def reset(self):
            super().reset()
            self.calls = 0

        def step_floats(self, *args):
            for k, kind in events:
                if self.calls == k:
                    tw.data.warning[kind].number += 1
            self.calls += 1
            return super().step_floats(*args)

    base.__class__ = WarnOnFloats
    return base


@pytest.mark.parametrize("loop, chunk", [("arrays", None), ("floats", None), ("arrays", 7), ("floats", 7)])
@pytest.mark.parametrize("kind", _FATAL_WARNINGS, ids=lambda k: mujoco.mjtWarning(k).name)
def test_the_fused_servo_loop_runs_through_a_warning_that_is_not_fatal_and_stops_at_a_fatal_one(designs, kind,
                                                                                               loop, chunk,
                                                                                               monkeypatch):
    """The plain twin's fused loops (Twin.tick is never called: it would raise here), on arrays (a wrapping
    controller) and on floats (the runtime loop's own step_floats), which look at the fatal counters only
    when some warning counter moved: an inertia warning at tick 10 does not stop them, the fatal warning at
    tick 50 does, in that tick. With chunks of 7 ticks the failing tick is inside the eighth chunk: the
    message's time and last good state are still the undisturbed run's at tick 50."""
    def no_generic_tick(self, u_v):
        raise AssertionError("the generic tick ran: the fused loop was not used")

    if chunk is not None:
        monkeypatch.setattr(ticks, "_CHUNK", chunk)
    monkeypatch.setattr(Twin, "tick", no_generic_tick)
    p = GantryParams()
    path = build_path(p, "circle", 2.0)
    tw = Twin(p, seed=0)
    base = designs.controller("servo-designed").runtime(p)
    if loop == "arrays":
        ctrl = _WarnAt(_WarnAt(base, 10, tw, mujoco.mjtWarning.mjWARN_INERTIA), 50, tw, kind)
    else:
        ctrl = _warning_on_floats(base, tw, [(10, mujoco.mjtWarning.mjWARN_INERTIA), (50, kind)])
    with pytest.raises(SimulationError, match=rf"between t = 0\.0500 s and 0\.0510 s \(MuJoCo warning "
                                              rf"{mujoco.mjtWarning(kind).name}\).*last good state at t = 0\.0500 s"
                       ) as info:
        run_closed_loop(p, ctrl, path, name="servo-designed", twin=tw)
    assert tw.data.warning[mujoco.mjtWarning.mjWARN_INERTIA].number == 1 and ctrl.calls == 51
    good = run_closed_loop(p, designs.controller("servo-designed").runtime(p), path, seed=0)
    th_x, th_y, w_x, w_y = (float(v) for v in re.search(STATE, str(info.value)).groups())
    np.testing.assert_allclose([th_x, th_y], good.theta_rad[50], rtol=1e-5)
    np.testing.assert_allclose([w_x, w_y], good.omega_rad_s[50], rtol=1e-5)


@pytest.mark.parametrize("loop", ["arrays", "floats"])
@pytest.mark.parametrize("chunk", [None, 7])
def test_a_controller_that_raises_in_a_tick_is_reported_at_that_tick_by_either_fused_loop(designs, loop, chunk,
                                                                                          monkeypatch):
    """The controller itself raises (a SimulationError, as a loop of its own might) at tick 50, inside a
    chunk of 7: the message gives that tick's time and the undisturbed run's state there, on both loops."""
    if chunk is not None:
        monkeypatch.setattr(ticks, "_CHUNK", chunk)
    p = GantryParams()
    path = build_path(p, "circle", 2.0)
    good = run_closed_loop(p, designs.controller("pole-placement").runtime(p), path, seed=0)
    base = designs.controller("pole-placement").runtime(p)
    calls = [0]

    def fail_at_50():
        calls[0] += 1
        if calls[0] == 51:
            raise SimulationError("the controller's own loop failed")

    class RaiseOnFloats(type(base)):
        def step_floats(self, *args):
            fail_at_50()
            return super().step_floats(*args)

    class RaiseOnArrays(type(base)):
        def __call__(self, *args, **kw):
            fail_at_50()
            return super().__call__(*args, **kw)

    base.__class__ = RaiseOnFloats if loop == "floats" else RaiseOnArrays
    with pytest.raises(SimulationError, match=r"controller's own loop failed; last good state at t = 0\.0500 s"
                       ) as info:
        run_closed_loop(p, base, path, name="pole-placement", seed=0)
    th_x, th_y, w_x, w_y = (float(v) for v in re.search(STATE, str(info.value)).groups())
    np.testing.assert_allclose([th_x, th_y], good.theta_rad[50], rtol=1e-5)
    np.testing.assert_allclose([w_x, w_y], good.omega_rad_s[50], rtol=1e-5)


@pytest.mark.parametrize("chunk", [None, 7])
@pytest.mark.parametrize("name", ["pole-placement", "servo-designed"])
def test_the_loop_on_floats_repeats_the_loop_on_arrays_and_the_generic_one_bit_for_bit(designs, name, chunk,
                                                                                      monkeypatch):
    """One run, three loops: the fused one on floats (the runtime controller's step_floats), the fused one
    on arrays (a subclass with its own __call__, which is then what runs) and the generic one (a Twin
    subclass with its own tick). Encoder noise is on: its stream is drawn alike in all three. The fused
    loops write their logs into the arrays in chunks (4,096 ticks, and 7 here: a path is not a whole
    number of them)."""
    if chunk is not None:
        monkeypatch.setattr(ticks, "_CHUNK", chunk)
    p = GantryParams()
    path = build_path(p, "circle", 2.0)
    calls = {"floats": 0, "call": 0}
    base_cls = type(designs.controller(name).runtime(p))

    class CountFloats(base_cls):
        def step_floats(self, *args):
            calls["floats"] += 1
            return super().step_floats(*args)

    class OwnCall(base_cls):
        def __call__(self, *args, **kw):
            calls["call"] += 1
            return super().__call__(*args, **kw)

    class OwnTick(Twin):
        def tick(self, u_v):
            super().tick(u_v)

    def not_this_loop(*args):
        raise AssertionError("the fused loop on arrays ran for a controller with step_floats")

    runs = {}
    for label, cls, tw in (("floats", CountFloats, Twin(p, seed=3)), ("arrays", OwnCall, Twin(p, seed=3)),
                           ("generic", base_cls, OwnTick(p, seed=3))):
        ctrl = designs.controller(name).runtime(p)
        ctrl.__class__ = cls
        with monkeypatch.context() as mp:
            if label == "floats":
                mp.setattr(ticks, "_fused", not_this_loop)
            runs[label] = run_closed_loop(p, ctrl, path, name=name, twin=tw)
    assert calls == {"floats": path.n_samples, "call": path.n_samples}
    for label in ("arrays", "generic"):
        for field in ("xy_m", "theta_rad", "theta_meas_rad", "omega_rad_s", "u_v", "u_demand_v", "carriage_m"):
            np.testing.assert_array_equal(getattr(runs[label], field), getattr(runs["floats"], field), err_msg=field)
    assert np.ptp(runs["floats"].theta_meas_rad - runs["floats"].theta_rad) > 0  # the noise and counts were read


# An unstable servo drive: a PI velocity loop of 1e9 A/rad with no current limit to stop it (1e9 A).
UNSTABLE_DRIVE = {"velocity_integral_gain_a_per_rad": 1e9, "peak_current_a": 1e9}
# Bristles whose damping (sigma_1 = 1e12 N s/m, applied explicitly once per physics step) no step resolves.
DIVERGING_BRISTLES = {"friction_model": "lugre", "presliding_stiffness_n_m": 1e5, "presliding_damping_n_s_m": 1e12}


def _toml(values: dict, axes: str = "xy") -> str:
    return "".join(f"[{ax}]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in values.items()) for ax in axes)


def test_a_drive_loop_no_step_resolves_is_refused_before_any_run_naming_its_mode(run_cli, tmp_path):
    f = tmp_path / "unstable_drive.toml"
    f.write_text(_toml(UNSTABLE_DRIVE))
    before = sorted(tmp_path.iterdir())
    line = _one_error_line(*run_cli("run", "--params", f, "--size-mm", "2", "--rrd", tmp_path / "run.rrd"))
    assert re.search(r"velocity loop's integral at \d+ Hz needs a physics step of at most \S+ s", line), line
    assert sorted(tmp_path.iterdir()) == before


def test_a_machine_that_diverges_in_mujoco_is_one_line_with_time_and_state_and_no_file(run_cli, tmp_path):
    # The bristles' explicit damping diverges as soon as the axis moves.
    f = tmp_path / "diverging_bristles.toml"
    f.write_text(_toml(DIVERGING_BRISTLES, "x"))
    rrd = tmp_path / "run.rrd"
    before = sorted(tmp_path.iterdir())
    line = _one_error_line(*run_cli("run", "--params", f, "--size-mm", "2", "--rrd", rrd))
    m = re.search(r"the simulation diverged between t = (\S+) s and (\S+) s \(MuJoCo warning mjWARN_BADQACC\)", line)
    assert m, line
    t0, t1 = float(m.group(1)), float(m.group(2))
    assert 0.0 < t1 - t0 <= 1e-3 + 1e-12 and t0 > 0.0  # within one servo tick (the bristles step per physics step)
    k = re.search(r"last good state at t = (\S+) s: " + STATE + r", command = \(", line)
    assert k and float(k.group(1)) <= t0 < float(k.group(1)) + 1e-3, line  # the tick it diverged in
    assert "unstable" not in line  # the design is stable on the twin's first-order model: the physics diverged
    assert sorted(tmp_path.iterdir()) == before


# ------------------------------------------------------------------ unstable designs


def test_sampled_loop_poles_predict_the_twins_growth_rate():
    """The unstable mode of a forced design grows on the physics exactly as the predicted |z| per tick."""
    p = GantryParams().without_friction().without_noise()
    p = p.replace_axis("x", encoder_counts_per_rev=2**26).replace_axis("y", encoder_counts_per_rev=2**26)
    d = Design.of(None, p, poles=(10, -80, -120, -120), allow_unstable=True)
    path = step_path("x", 1e-7, (0.0, 0.0), p.sim.servo_period_s, settle_s=0.5)
    T = p.sim.servo_period_s
    for delay in (0, 1):
        ctrl = d.controller("pole-placement").runtime(p)
        late = p.replace_axis("x", command_delay_s=delay * T).replace_axis("y", command_delay_s=delay * T)
        z_max = float(np.max(np.abs(sampled_loop_poles(late, ctrl))))
        traj = run_closed_loop(late, ctrl, path, name="forced")
        e = np.abs(traj.theta_rad[:, 0] - path.xy_m[:, 0] / p.x.m_per_rad)
        growth = (e[400] / e[200]) ** (1 / 200)  # the commands are still below 0.01 V at tick 400
        assert z_max > 1.0
        assert growth == pytest.approx(z_max, abs=1e-4)


def test_sampled_loop_poles_of_a_servo_loop_with_integral_gain_match_its_simulation():
    """A P/I/OV servo loop on the exact ZOH model: the predicted slowest |z| is the decay seen tick by tick."""
    from controllers.design import zoh
    from controllers.runtime import ServoLoop

    p = GantryParams().without_friction().without_noise()
    T = p.sim.servo_period_s
    for I_gain in (50.0, 10000.0):  # stable, and unstable: too much integral action
        ctrl = ServoLoop({"P_GAIN": 9.21, "OV_GAIN": 0.21, "I_GAIN": I_gain},
                         {"P_GAIN": 4.55, "OV_GAIN": 0.13, "I_GAIN": I_gain}, T, u_limit_v=float("inf"))
        z = np.abs(sampled_loop_poles(p, ctrl))
        A, B, C, _ = p.linear_model()
        A_d, B_d = zoh(A, B, T)
        x = np.array([0.0, 1e-3, 0.0, -1e-3])
        ctrl.reset()
        norms = []
        for _ in range(3000):
            u = ctrl(C @ x, np.zeros(2))
            x = A_d @ x + B_d @ u
            norms.append(np.linalg.norm(x))
        rate = (norms[2999] / norms[1999]) ** (1 / 1000)
        assert rate == pytest.approx(z.max(), abs=2e-3)
        assert (z.max() < 1.0) == (I_gain == 50.0)


def test_default_designs_are_stable_on_the_twin(designs):
    p = GantryParams()
    for c in CONTROLLERS:
        if c == "servo-baseline":
            continue
        for delay in (0, 1):
            T = p.sim.servo_period_s
            late = p.replace_axis("x", command_delay_s=delay * T).replace_axis("y", command_delay_s=delay * T)
            st = loop_stability(late, designs.controller(c))
            assert st.stable and st.max_abs_z < 1.0, (c, delay, st.max_abs_z)


def test_right_half_plane_poles_are_refused_unless_forced(run_cli):
    line = _one_error_line(*run_cli("design", "--poles=10,-80,-120,-120"))
    assert "--poles: 10 rad/s is not in the left half-plane (Re < 0)" in line and "--allow-unstable" in line
    line = _one_error_line(*run_cli("run", "--no-rrd", "--poles=10,-80,-120,-120"))
    assert "not in the left half-plane" in line
    code, out, err = run_cli("design", "--json", "--poles=10,-80,-120,-120", "--allow-unstable")
    assert code == 0, err
    res = json.loads(out)
    assert res["pole_placement"]["stable"] is False
    assert res["warning"].startswith("the pole-placement design is unstable: closed-loop poles s = ")
    assert max(re for re, _ in res["pole_placement"]["closed_loop_poles"]) == pytest.approx(10.0)


def test_a_forced_unstable_design_runs_and_reports_unstable_with_its_poles(run_cli):
    code, out, err = run_cli("run", "--json", "--no-rrd", "--poles=10,-80,-120,-120", "--allow-unstable",
                             "--path", "circle", "--size-mm", "5")
    assert code == 0, err
    res = json.loads(out)
    st = res["stability"]
    assert st["stable"] is False and st["max_abs_z"] > 1.0
    s_max = max(re for re, _ in st["closed_loop_poles_s"])
    assert s_max == pytest.approx(10.0, abs=0.1)  # the forced pole, moved a little by the speed estimate
    assert re.search(r"the pole-placement design is unstable on the twin: closed-loop poles s = .*10\.0\d", res["warning"])
    assert res["fit_percent"]["x"] < 0  # and the run shows it


def test_a_design_for_another_machine_that_is_unstable_on_the_twin_is_refused(run_cli, tmp_path):
    # An identified model 100 times weaker than the twin: its gains are 100 times too high here.
    model = tmp_path / "weak.json"
    model.write_text(json.dumps({"x": {"K_M": 0.258, "T_M": 0.02448}, "y": {"K_M": 0.249, "T_M": 0.011388},
                                 "coupling": {"k_wx_uy": 0.2665, "k_wy_ux": 0.2446}}))
    before = sorted(tmp_path.iterdir())
    line = _one_error_line(*run_cli("run", "--model", model, "--rrd", tmp_path / "r.rrd"))
    assert re.search(r"the pole-placement design is unstable on the twin: closed-loop poles s = .* rad/s "
                     r"\(\d with Re >= 0; largest \|z\| = [\d.]+ >= 1 at the servo period\); "
                     r"pass --allow-unstable to run it anyway$", line), line
    assert sorted(tmp_path.iterdir()) == before


# ------------------------------------------------------------------ saturation


def test_a_command_saturated_for_most_of_the_run_is_flagged(run_cli, tmp_path):
    weak = tmp_path / "weak_drive.toml"
    weak.write_text("[drive]\ncommand_limit_v = 0.5\n")
    code, out, err = run_cli("run", "--json", "--no-rrd", "--params", weak, "--size-mm", "5")
    assert code == 0, err
    res = json.loads(out)
    assert res["saturated_fraction"] > 0.5
    # a drive that weak also leaves the carriage behind, which the warning adds
    assert re.fullmatch(r"the command was at the ±0\.5 V limit for \d+% of the run"
                        r"(; the carriage did not follow the circle: .*)?", res["warning"])
    assert res["stability"]["stable"] is True
    code, out, _ = run_cli("run", "--json", "--no-rrd", "--size-mm", "5")
    res = json.loads(out)
    assert res["saturated_fraction"] < 0.5 and "warning" not in res


# ------------------------------------------------------------------ sweeps


@dataclass(frozen=True, kw_only=True)
class JammingParams(GantryParams):
    """A machine whose points with an absurd guide viscosity (x.viscous_n_s_m > 1e3) also carry the
    diverging bristles above, so that they diverge for real in MuJoCo as the axis moves (a stiff guide alone
    does not: the screw's spring and the current limit keep it bounded)."""

    def __post_init__(self):
        if self.x.viscous_n_s_m > 1e3:
            # (the bristles carry the Coulomb force: at least 1 N of it, so that they move at all)
            object.__setattr__(self, "x", dataclasses.replace(self.x, **DIVERGING_BRISTLES,
                                                              coulomb_n=max(self.x.coulomb_n, 1.0)))
        super().__post_init__()


@dataclass(frozen=True, kw_only=True)
class CrashingParams(JammingParams):
    """A machine whose points with ``x.coulomb_n == crash_coulomb_n`` kill their worker process
    (``os._exit``) when they are built there; with ``crash_marker`` only until that file exists."""

    crash_coulomb_n: float = -1.0
    crash_marker: str = ""

    def __post_init__(self):
        super().__post_init__()
        if multiprocessing.parent_process() is None or self.x.coulomb_n != self.crash_coulomb_n:
            return
        if self.crash_marker:
            if os.path.exists(self.crash_marker):
                return
            open(self.crash_marker, "w").close()
        os._exit(3)


# Four points: one diverges for real in its worker (viscous 5e3 N s/m, JammingParams), one pair has the crashing
# Coulomb value.
GRID = {"controller": ["servo-designed"], "size_mm": [2.0],
        "friction": {"coulomb_n": [0.0, 7.0], "viscous_n_s_m": [20.0, 5e3]}}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in sw.NON_DETERMINISTIC} for r in rows]


def _journal_ids(res):
    """The point ids in the sweep's database, in the order they were stored."""
    import sqlite3

    db = sqlite3.connect(res.database)
    try:
        return [r[0] for r in db.execute("SELECT point_id FROM rows ORDER BY rowid")]
    finally:
        db.close()


@pytest.fixture(scope="module")
def inline_rows(tmp_path_factory):
    spec = sw.spec_from_mapping(GRID)
    p = JammingParams()
    ctx = sw.prepare_context(spec, p, sw.prepare_designs(p, spec.controller))
    return sw.run_sweep(spec, ctx, tmp_path_factory.mktemp("inline") / "s.csv", workers=0).rows


def _sweep(tmp_path, marker):
    spec = sw.spec_from_mapping(GRID)
    p = CrashingParams(crash_coulomb_n=7.0, crash_marker=marker)
    ctx = sw.prepare_context(spec, p, sw.prepare_designs(p, spec.controller))
    return sw.run_sweep(spec, ctx, tmp_path / "s.parquet", workers=2)


def test_a_failing_point_is_a_row_with_its_error_and_the_others_go_on(inline_rows):
    errors = {(r["x_coulomb_n"], r["x_viscous_n_s_m"]): r["error"] for r in inline_rows}
    for (coulomb, viscous), error in errors.items():
        if viscous > 1e3:
            assert re.search(r"servo-designed on the circle path: the simulation diverged between t = \S+ s and "
                             r"\S+ s \(MuJoCo warning mjWARN_BADQACC\).*last good state", error), error
        else:
            assert error is None
    assert all((r["fit_x_percent"] is None) == (r["error"] is not None) for r in inline_rows)


def test_a_worker_that_dies_once_is_retried_and_nothing_is_lost(tmp_path, inline_rows):
    marker = tmp_path / "crashed"
    res = _sweep(tmp_path, str(marker))
    assert marker.exists()  # a worker really died
    # Every point once, in the journal and the table, exactly the rows of an undisturbed run in one process.
    assert sorted(_journal_ids(res)) == sorted(r["point_id"] for r in inline_rows)
    assert _strip(sw.read_table(res.out)) == _strip(inline_rows)
    assert res.ran == 4 and res.skipped == 0


def test_a_point_whose_worker_dies_again_is_a_failed_row_and_the_others_go_on(tmp_path, inline_rows):
    res = _sweep(tmp_path, "")  # the points with Coulomb 7 N kill their worker every time
    rows = sw.read_table(res.out)
    assert sorted(_journal_ids(res)) == sorted(r["point_id"] for r in inline_rows)
    for row, ref in zip(_strip(rows), _strip(inline_rows)):
        if row["x_coulomb_n"] == 7.0:
            assert row["error"] == ("its worker process died twice running this point (killed, or out of memory); "
                                    "the other points went on")
            assert row["fit_x_percent"] is None and row["x_viscous_n_s_m"] == ref["x_viscous_n_s_m"]
        else:
            assert row == ref


@pytest.mark.slow
def test_on_a_dask_cluster_a_point_that_kills_every_worker_is_a_failed_row(tmp_path):
    distributed = pytest.importorskip("distributed", reason="Dask distributed is not installed (pip install '.[cluster]')")
    import dask

    spec = sw.spec_from_mapping({**GRID, "friction": {"coulomb_n": [0.0, 7.0]}})
    p = CrashingParams(crash_coulomb_n=7.0)
    ctx = sw.prepare_context(spec, p, sw.prepare_designs(p, spec.controller))
    # Dask retries a task whose worker died (3 times by default) before it gives up with KilledWorker.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=":0") as cluster:
            res = sw.run_sweep(spec, ctx, tmp_path / "dask.parquet", scheduler=cluster.scheduler_address)
    rows = sw.read_table(res.out)
    assert len(_journal_ids(res)) == len(rows) == 2
    ok, failed = sorted(rows, key=lambda r: r["x_coulomb_n"])
    assert ok["error"] is None and ok["fit_x_percent"] is not None
    assert failed["error"].startswith("every Dask worker that ran this point died") and failed["fit_x_percent"] is None


# ------------------------------------------------------------------ any exception of a point is its row


def test_any_exception_in_a_run_is_that_points_failed_row_and_the_sweep_goes_on(tmp_path, monkeypatch):
    import twin.loop.closedloop

    spec = sw.spec_from_mapping({"controller": ["pole-placement"], "size_mm": [2.0], "friction": {"coulomb_n": [0.0, 7.0]}})
    p = GantryParams()
    ctx = sw.prepare_context(spec, p, sw.prepare_designs(p, spec.controller))
    real = twin.loop.closedloop.run_closed_loop

    def overflow_at_7_n(params, *a, **kw):  # what absurd encoder noise did in the quantiser
        if params.x.coulomb_n == 7.0:
            raise OverflowError("cannot convert float infinity to integer")
        return real(params, *a, **kw)

    monkeypatch.setattr(twin.loop.closedloop, "run_closed_loop", overflow_at_7_n)
    res = sw.run_sweep(spec, ctx, tmp_path / "s.csv", workers=0)
    ok, bad = res.rows
    assert ok["error"] is None and ok["fit_x_percent"] > 50
    assert bad["error"] == "OverflowError during the run: cannot convert float infinity to integer"
    assert bad["fit_x_percent"] is None and bad["x_coulomb_n"] == 7.0  # the row still names its point
    assert sw.read_table(tmp_path / "s.csv") == res.rows


@dataclass(frozen=True)
class _Point:
    index: int

    @property
    def point_id(self) -> str:
        return f"p{self.index}"


@dataclass(frozen=True)
class _Ctx:
    sweep_id: str = "faults-any-exception"


COLS = (("point_id", "string"), ("index", "int64"), ("error", "string"), ("value", "float64"))


def _task_failing_in_odd_points(ctx, point):
    """A study's task run in spawned workers: odd points raise, one of them a ZeroDivisionError."""
    if point.index % 2:
        1 / (point.index - 1 - point.index % 2 * (point.index - 1))  # ZeroDivisionError
    return {"point_id": point.point_id, "index": point.index, "error": None, "value": point.index * 0.5}


def _failed(ctx, point, message):
    return {"point_id": point.point_id, "index": point.index, "error": message, "value": None}


def test_a_task_that_raises_in_a_worker_process_is_a_failed_row_of_that_point(tmp_path):
    res = sw.run_points([_Point(i) for i in range(6)], _Ctx(), tmp_path / "t.parquet", spec={"test": 1},
                        task=_task_failing_in_odd_points, failed=_failed, columns=COLS, workers=2)
    assert [r["value"] for r in res.rows] == [0.0, None, 1.0, None, 2.0, None]
    assert [r["error"] for r in res.rows[1::2]] == ["ZeroDivisionError during the run: division by zero"] * 3
    assert sw.read_table(tmp_path / "t.parquet", COLS) == res.rows


def _task_pid(ctx, point):
    """The worker process a point ran in, as its value."""
    return {"point_id": point.point_id, "index": point.index, "error": None, "value": float(os.getpid())}


def test_inside_keep_pools_runs_of_points_share_one_pool_and_outside_each_starts_its_own(tmp_path):
    from twin.engine.executors import keep_pools

    def pids(name):
        res = sw.run_points([_Point(i) for i in range(4)], _Ctx(name), tmp_path / f"{name}.parquet", spec={"t": name},
                            task=_task_pid, failed=_failed, columns=COLS, workers=2)
        return {int(r["value"]) for r in res.rows}

    with keep_pools():
        first, second = pids("a"), pids("b")
        assert second <= first and os.getpid() not in first  # the first run's workers ran the second run too
    third = pids("c")
    assert not third & first  # the block shut its pool down: a run after it starts its own
    for pid in first:  # and those workers are gone
        assert not os.path.exists(f"/proc/{pid}") or "zombie" in open(f"/proc/{pid}/status").read().lower()


# ------------------------------------------------------------------ signals

_SWEEP = [sys.executable, "-m", "twin", "sweep", "--controller", "pole-placement", "--size-mm", "2", "--quiet",
          "--no-plots", "--no-rrd", "--json"]


def _rows_in(db) -> int:
    try:
        return len(sw.read_store(db)[1])
    except TwinError:
        return 0


def _group_alive(pgid: int) -> bool:
    """Whether a process of the group still runs (a zombie waiting for init to reap it has ended)."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":  # fields after the name: state, ppid, pgrp, ...
            return True
    return False


@pytest.mark.slow
def test_any_sequence_of_ctrl_c_or_sigterm_ends_a_sweep_with_its_workers_and_every_row_saved(tmp_path):
    # Before: two SIGINTs to the process group 10-200 ms apart printed "interrupted" and never exited.
    trials = {"int-int-10ms": ([signal.SIGINT, signal.SIGINT], 0.01, 130),
              "int-int-200ms": ([signal.SIGINT, signal.SIGINT], 0.2, 130),
              "term-int-term": ([signal.SIGTERM, signal.SIGINT, signal.SIGTERM], 0.05, 143)}
    coulomb = ",".join(str(v) for v in range(400))  # none ends before its turn comes
    procs = {}
    for name in trials:  # all at once: the test waits for three start-ups, not one after the other
        out = tmp_path / f"{name}.parquet"
        procs[name] = subprocess.Popen([*_SWEEP, "--coulomb-n", coulomb, "--workers", "2", "--out", out.name],
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                                       cwd=tmp_path)
    for name, (sigs, gap_s, code) in trials.items():
        proc, db = procs[name], tmp_path / f"{name}.parquet.sqlite"
        t0 = time.monotonic()
        while _rows_in(db) < 2 and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.02)
        assert proc.poll() is None, proc.communicate()
        for k, s in enumerate(sigs):  # to the process group, as a terminal's Ctrl-C does
            os.killpg(proc.pid, s)
            if k < len(sigs) - 1:
                time.sleep(gap_s)
        _, err = proc.communicate(timeout=10)  # a hang fails here
        assert proc.returncode == code, (name, err)
        lines = err.decode().splitlines()
        assert lines == [f"twin: sweep interrupted; the finished points are saved in '{name}.parquet' and its database "
                         f"(run the same command again to finish it)", "twin: interrupted"], (name, err)
        t_end = time.monotonic() + 5
        while _group_alive(proc.pid) and time.monotonic() < t_end:  # the workers went with it, not waited for
            time.sleep(0.05)
        assert not _group_alive(proc.pid), name
        finished = sw.read_store(db)[1]
        assert 2 <= len(finished) < 400
        table = sw.read_table(tmp_path / f"{name}.parquet")
        assert table == finished, (name, len(table), len(finished))  # the table holds every finished row
        assert not (tmp_path / f"{name}.parquet.sqlite.lock").exists()
