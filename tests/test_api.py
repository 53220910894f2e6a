"""The public API: the README's Python block and examples/quickstart.py run as they stand, and the
typed objects say what they are (units in their names, JSON only through to_dict)."""

import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

import twin


def _readme_python_block() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## In Python", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.slow
def test_the_readmes_python_block_runs_as_it_stands(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(_readme_python_block(), "README.md", "exec"), scope)
    fit = scope["result"].metrics.fit_percent
    assert 90 < fit.x <= 100 and 90 < fit.y <= 100
    assert (tmp_path / "circle.rrd").stat().st_size > 0
    # The identified model is the one designed from: the discrete designs are the machine's servo period's.
    assert scope["design"].pole_placement.servo_period_s == scope["machine"].servo_period_s
    np.testing.assert_allclose(scope["design"].designs.A, scope["model"].A)
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("XY(x=") and len(printed) == 2


@pytest.mark.slow
def test_the_quickstart_example_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "pole-placement: fit X" in proc.stdout and (tmp_path / "quickstart_circle.rrd").is_file()


def test_importing_twin_is_light():
    code = "import sys, twin; print(sorted(m for m in ('mujoco', 'rerun', 'control', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_every_public_name_resolves_and_is_listed():
    for name in twin.__all__:
        assert getattr(twin, name) is not None, name
    with pytest.raises(AttributeError, match="module 'twin' has no attribute 'nothing'"):
        twin.nothing  # noqa: B018


def test_a_path_spec_is_placed_on_the_machine_in_si():
    machine = twin.Machine()
    ref = twin.circle(radius_mm=10, feed_mm_s=30).build(machine.params)
    assert ref.radius_m == pytest.approx(0.010) and ref.feed_m_s == pytest.approx(0.030)
    assert ref.servo_period_s == machine.servo_period_s


def test_run_by_name_designs_from_the_papers_model_and_reports_si_and_edge_units():
    machine = twin.Machine()
    result = twin.run(machine, "pole-placement", twin.step(1.0, axis="x"))
    m = result.metrics
    d = result.to_dict()
    assert m.step.x is not None and m.step.y is None and m.fit_percent.x is None  # a step's reference is constant
    assert d["step"]["x"]["final_error_mm"] == pytest.approx(m.step.x.final_error_m * 1e3)
    assert d["max_tracking_error_mm"] == pytest.approx(m.max_tracking_error_m * 1e3)
    assert result.stability.stable and d["stability"]["stable"]
    np.testing.assert_allclose(result.trajectory.xy_mm, result.trajectory.xy_m * 1e3)


def test_an_unstable_design_is_refused_by_the_library_not_only_the_cli():
    machine = twin.Machine()
    with pytest.raises(twin.TwinError, match=r"^poles: 10 rad/s is not in the left half-plane"):
        twin.design(None, machine=machine, poles=(10, -80, -120, -120))
    design = twin.design(None, machine=machine, poles=(10, -80, -120, -120), allow_unstable=True)
    assert design.warning.startswith("the pole-placement design is unstable")
    with pytest.raises(twin.TwinError, match=r"unstable on the twin: closed-loop poles .*pass allow_unstable=True"):
        twin.run(machine, design.controller("pole-placement"), twin.step(0.001))


def test_the_baseline_needs_a_machine():
    with pytest.raises(twin.TwinError, match=r"servo-baseline is tuned on a machine"):
        twin.design(None).controller("servo-baseline")


@pytest.mark.slow
def test_the_machine_shop_api_converts_the_edge_units_and_runs_the_same_work(tmp_path):
    from twin.gcode import plan_file
    from twin.iso230 import ballbar_test

    machine = twin.Machine()
    prog = tmp_path / "l.ngc"
    prog.write_text("G21 G90 G17\nG1 X5 Y0 F600\nG2 X10 Y5 I0 J5\nG1 Y8\nM2\n")
    plan = twin.plan(machine, prog, origin_mm=(1.0, 2.0))
    direct = plan_file(prog, machine.params, origin_xy_m=(1e-3, 2e-3))
    np.testing.assert_array_equal(plan.reference.xy_m, direct.reference.xy_m)
    assert plan.reference.xy_m[-1] == pytest.approx([11e-3, 10e-3], abs=1e-12)  # placed at the origin
    run = twin.run_program(machine, "pole-placement", plan)
    assert [b.kind for b in run.blocks if b.kind != "G4"][:3] == ["G1", "G2", "G1"]
    assert 0 < run.max_contour_error_m < 1e-3
    test = twin.ballbar(machine, radius_mm=10, feeds_mm_s=(20,)).tests[0].to_dict()
    same = ballbar_test(machine.params, radius_m=0.010, feeds_m_s=(0.020,)).tests[0].to_dict()
    assert test["G_b_um"] == same["G_b_um"] and test["feed_mm_s"] == pytest.approx(20.0)


def test_a_controller_is_taken_in_any_of_its_forms_and_a_wrong_one_is_refused():
    machine = twin.Machine()
    by_name = twin.resolve_controller("pole-placement", machine)
    designed = twin.Design.of(None, machine.params).controller("pole-placement")
    np.testing.assert_array_equal(by_name.state_feedback.K, designed.state_feedback.K)  # the machine's own model, as the CLI designs
    from_file = twin.resolve_controller(ROOT / "examples" / "controllers" / "lab_pid.toml", machine)
    assert type(from_file).__name__ == "ControllerFile"
    assert twin.resolve_controller(from_file, machine) is from_file
    with pytest.raises(twin.TwinError, match=r"unknown controller 'pole_placement'"):
        twin.resolve_controller("pole_placement", machine)
    with pytest.raises(twin.TwinError, match=r"controller= got 3; expected a twin.Controller, a controller file"):
        twin.resolve_controller(3, machine)


@pytest.mark.parametrize("call, message", [
    (lambda m: twin.ballbar(m, radius=10), r"twin.ballbar: got an unexpected keyword argument 'radius'.*radius_mm"),
    (lambda m: twin.ballbar(m.params), r"^twin.ballbar: machine= got a GantryParams; expected a twin.Machine \(twin.Machine"),
    (lambda m: twin.identify(m, seed=-1), r"^twin.identify: seed= got -1; expected a whole number from 0 to 2\*\*63 - 1$"),
    (lambda m: twin.identify(m, seed=1.5), r"seed= got 1.5; expected a whole number"),
    (lambda m: twin.ballbar(m, friction_comp="no"), r"^twin.ballbar: friction_comp= got 'no'; expected True or False$"),
    (lambda m: twin.ballbar(m, radius_mm=True), r"radius_mm= got True; expected a positive finite number of mm$"),
    (lambda m: twin.ballbar(m, feeds_mm_s=(10, float("nan"))), r"feeds_mm_s= got a tuple \(10, nan\); .*\(item 2 is nan\)"),
    (lambda m: twin.ballbar(m, center_mm=(1,)), r"center_mm= got a tuple \(1,\); expected a pair .* \(it holds 1\)"),
    (lambda m: twin.plan(m, "x.ngc", lookahead=2.5), r"lookahead= got 2.5; expected None or a whole number of pieces"),
    (lambda m: twin.design(None, machine=m, poles="-1,-2"), r"poles= got '-1,-2'; expected None or a sequence of 4"),
])
def test_the_api_refuses_a_wrong_argument_in_one_twin_error(call, message):
    with pytest.raises(twin.TwinError, match=message):
        call(twin.Machine())


def test_the_plan_takes_its_limits_in_edge_units():
    from twin.gcode import PlannerConfig, plan_file

    machine = twin.Machine()
    prog = ROOT / "examples" / "gcode" / "contour.ngc"
    edge = twin.plan(machine, prog, accel_mm_s2=1500, rapid_mm_s=40)
    si = plan_file(prog, machine.params, PlannerConfig(accel_m_s2=1.5, rapid_m_s=0.040))
    np.testing.assert_array_equal(edge.reference.xy_m, si.reference.xy_m)
    assert edge.reference.duration_s > twin.plan(machine, prog).reference.duration_s  # gentler than the default


def test_a_results_json_keys_are_its_attributes_and_its_rows_a_table():
    machine = twin.Machine()
    result = twin.run(machine, "pole-placement", twin.step(1.0, axis="x"))
    d = result.to_dict()
    assert result.max_tracking_error_mm == d["max_tracking_error_mm"]
    assert result.max_tracking_error_mm == pytest.approx(result.metrics.max_tracking_error_m * 1e3)
    assert "max_tracking_error_mm" in dir(result)
    with pytest.raises(AttributeError, match="nor a --json key of that name"):
        result.max_tracking_error_inches  # noqa: B018
    table = result.to_arrow()
    assert table.num_rows == len(result.trajectory.t_s)
    np.testing.assert_allclose(table.column("x_mm").to_numpy(), result.trajectory.xy_mm[:, 0])
    err = table.column("error_x_um").to_numpy()
    np.testing.assert_allclose(err, (result.trajectory.xy_m[:, 0] - result.trajectory.ref_xy_m[:, 0]) * 1e6)


def test_the_library_names_its_keywords_and_the_command_line_its_flags_in_the_same_sentence():
    with pytest.raises(twin.TwinError) as err:
        twin.design(None, machine=twin.Machine(), poles=(10, -80, -120, -120))
    assert str(err.value).startswith("poles: 10 rad/s is not in the left half-plane")
    assert str(err.value).endswith("pass allow_unstable=True to design it anyway")
    proc = subprocess.run([sys.executable, "-m", "twin", "design", "--poles", "10,-80,-120,-120"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr == f"twin: error: {err.value.cli_message()}\n"
    assert proc.stderr.startswith("twin: error: --poles: 10 rad/s") and "pass --allow-unstable to" in proc.stderr


def test_models_go_to_python_control_and_back_and_python_control_agrees_with_the_designs():
    import control
    import scipy.linalg

    machine = twin.Machine()
    model = machine.linear_model()
    system = model.to_control()
    assert isinstance(system, control.StateSpace) and system.isctime(strict=True)
    assert system.state_labels == list(twin.STATES) and system.output_labels == list(twin.OUTPUTS)
    back = twin.LinearModel.from_control(system, source="round trip")
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    # Named signals are taken by name: a system with its states in another order is the same model.
    perm = [3, 1, 0, 2]
    shuffled = control.ss(model.A[np.ix_(perm, perm)], model.B[perm], model.C[:, perm], model.D,
                          states=[twin.STATES[i] for i in perm], inputs=list(twin.INPUTS), outputs=list(twin.OUTPUTS))
    np.testing.assert_array_equal(twin.LinearModel.from_control(shuffled).A, model.A)

    # A design made from the exported model is the same design; python-control's own tools agree with it.
    design = twin.design(back, machine=machine)
    np.testing.assert_array_equal(design.model.A, model.A)
    again = twin.design(twin.LinearModel.from_control(design.model.to_control()), machine=machine)
    np.testing.assert_array_equal(again.lqr_energy.K, design.lqr_energy.K)
    pp = design.pole_placement
    closed = control.ss(model.A - model.B @ pp.K, model.B @ pp.N, model.C, 0)
    np.testing.assert_allclose(np.sort_complex(closed.poles()), np.sort_complex(np.asarray(pp.poles)), rtol=1e-8)
    np.testing.assert_allclose(closed.dcgain(), np.eye(2), atol=1e-9)  # the pre-filter of eq. 19: unit DC gain
    lq = design.lqr_energy
    P = scipy.linalg.solve_continuous_are(system.A, system.B, lq.Q, lq.R)  # a second solver of the Riccati equation
    np.testing.assert_allclose(np.linalg.solve(lq.R, system.B.T @ P), lq.K, rtol=1e-6)


def test_an_identified_model_exports_and_a_wrong_system_is_refused():
    import control

    ident = twin.identify(twin.Machine(), seed=3, duration_s=2.0)
    exported = ident.linear_model.to_control()
    np.testing.assert_array_equal(exported.A, ident.A)
    np.testing.assert_array_equal(twin.LinearModel.from_control(exported).B, ident.B)
    with pytest.raises(twin.TwinError, match=r"continuous system; this one is discrete \(dt = 0.001\)"):
        twin.LinearModel.from_control(control.c2d(exported, 1e-3))
    with pytest.raises(twin.TwinError, match=r"4 states, 2 inputs and 2 outputs .*got 1, 1 and 1"):
        twin.LinearModel.from_control(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
    with pytest.raises(twin.TwinError, match=r"takes a control.StateSpace .*got TransferFunction"):
        twin.LinearModel.from_control(control.tf([1], [1, 1]))
    renamed = control.ss(ident.A, ident.B, ident.C, 0, states=["a", "b", "c", "d"])
    with pytest.raises(twin.TwinError, match=r"states are named a, b, c, d; expected omega_x, theta_x"):
        twin.LinearModel.from_control(renamed)


def test_compare_takes_a_controller_file_by_path_as_by_object():
    machine = twin.Machine.from_toml(ROOT / "examples" / "params" / "lab_table.toml")
    log = twin.read_log(ROOT / "examples" / "logs" / "lab_table_circles.csv")
    path = ROOT / "examples" / "controllers" / "lab_lead_lag.toml"
    by_path = twin.compare(machine, path, log, window_s=(0.0, 1.0))
    by_object = twin.compare(machine, twin.load_controller_file(path), log, window_s=(0.0, 1.0))
    assert by_path.to_dict()["tracking_error_fit_percent"] == by_object.to_dict()["tracking_error_fit_percent"]
    with pytest.raises(twin.TwinError, match=r"unknown controller 'lead-lag'"):
        twin.compare(machine, "lead-lag", log)
