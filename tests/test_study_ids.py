"""A study's id sees every input that changes its points' results (issue #28, "sweep ids that see the program").

One function (:func:`twin.engine.ids.study_id`) makes the ids of sweeps, sensitivity studies and tunings;
here each input kind is changed in turn — a part program's content, a log's, a controller file's, the
parameter file's values, the physics step, the servo period, the twin's version — and the id must
change with it and with nothing else (a parameter file of the same values elsewhere, an untouched
re-run). The end-to-end case: a 2-point sweep of a short program, an edit of the program, the same
command: no longer "ran 0, skipped 2" with the old program's rows.
"""

import json

import pytest

import twin.io
from twin.engine.ids import file_digest, study_id
from twin.machine.params import load_params

PROGRAM = "G1 X2 F600\nM2\n"
EDITED = "G1 X2 Y1 F600\nM2\n"


@pytest.fixture(scope="module")
def sweep_bits():
    from twin import sweep as sw

    params = load_params(None)
    designs = sw.prepare_designs(params, ["servo-designed"])
    return sw, params, designs


def _sweep_id(sw, params, designs, program):
    spec = sw.spec_from_mapping({"controller": ["servo-designed"], "path": [f"gcode:trapezoid:{program}"],
                                 "friction": {"coulomb_n": [0.0, 5.0]}})
    return sw.sweep_id_for(spec, params, designs)


def test_a_sweep_id_follows_the_programs_content_not_its_timestamp(tmp_path, sweep_bits):
    sw, params, designs = sweep_bits
    prog = tmp_path / "p.ngc"
    prog.write_text(PROGRAM)
    first = _sweep_id(sw, params, designs, prog)
    prog.write_text(PROGRAM)  # rewritten, same bytes
    assert _sweep_id(sw, params, designs, prog) == first
    prog.write_text(EDITED)
    assert _sweep_id(sw, params, designs, prog) != first
    prog.write_text(PROGRAM)
    assert _sweep_id(sw, params, designs, prog) == first


@pytest.mark.parametrize("toml", [
    "[x]\ncoulomb_n = 3.0\n",            # a parameter's value
    "[sim]\ntimestep_s = 5e-5\n",         # the physics step
    "[sim]\nservo_period_s = 5e-4\n",     # the servo period
    "[load]\npayload_kg = 1.0\n",         # the machine's load
], ids=["value", "timestep", "servo-period", "payload"])
def test_a_sweep_id_follows_the_parameter_files_values(tmp_path, sweep_bits, toml):
    sw, params, designs = sweep_bits
    spec = sw.spec_from_mapping({"controller": ["servo-designed"], "path": ["step"], "size_mm": [1.0]})
    (tmp_path / "a.toml").write_text(toml)
    (tmp_path / "b.toml").write_text("# the same values in another file\n" + toml)
    a, b = load_params(tmp_path / "a.toml"), load_params(tmp_path / "b.toml")
    base = sw.sweep_id_for(spec, params, designs)
    assert sw.sweep_id_for(spec, a, designs) != base
    assert sw.sweep_id_for(spec, a, designs) == sw.sweep_id_for(spec, b, designs)  # values, not the file's name


def test_every_id_carries_the_twins_version(monkeypatch, sweep_bits):
    sw, params, designs = sweep_bits
    spec = sw.spec_from_mapping({"controller": ["servo-designed"], "path": ["step"], "size_mm": [1.0]})
    ids = (sw.sweep_id_for(spec, params, designs), study_id({"a": 1}), study_id({"a": 1}, params=params))
    monkeypatch.setattr(twin.io, "TWIN_VERSION", "99.0.0")
    again = (sw.sweep_id_for(spec, params, designs), study_id({"a": 1}), study_id({"a": 1}, params=params))
    assert all(x != y for x, y in zip(ids, again))


def test_study_id_hashes_each_files_content_under_its_role(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("time_s\n0\n")
    b.write_text("time_s\n0\n")
    assert file_digest(a) == file_digest(b)
    assert study_id({}, files=[("log", a)]) == study_id({}, files=[("log", b)])
    assert study_id({}, files=[("log", a)]) != study_id({}, files=[("program", a)])
    b.write_text("time_s\n1\n")
    assert study_id({}, files=[("log", a)]) != study_id({}, files=[("log", b)])


def test_a_sensitivity_study_id_follows_its_programs_content(tmp_path):
    from twin.gcode.program import sweep_path_name
    from twin.gsa import prepare_twin_study, study_from_sources

    prog = tmp_path / "p.ngc"
    prog.write_text(PROGRAM)
    params = load_params(None)
    study = study_from_sources(None, {"path": sweep_path_name(prog), "n": 4, "controller": ["servo-designed"],
                                      "kpi": ["max_contour_error_um"]}, params=["coulomb_n=0:5"])
    first = prepare_twin_study(study, params).ctx.sweep_id
    assert prepare_twin_study(study, params).ctx.sweep_id == first
    prog.write_text(EDITED)
    assert prepare_twin_study(study, params).ctx.sweep_id != first


@pytest.fixture(scope="module")
def tune_bits():
    from twin.tune.robust import variants
    from twin.tune.run import _start_law
    from twin.tune.spec import constraints_with_defaults, parse_keys

    machines = variants(None)
    law = _start_law("pid-ff", machines[0].params, None)
    return law, parse_keys("x.kp", law), constraints_with_defaults(()), machines


def _tune_id(tune_bits, task, start=None):
    from twin.tune.run import _tune_id
    from twin.tune.spec import parse_task

    law, keys, cons, machines = tune_bits
    return _tune_id("pid-ff", law, keys, parse_task(task), cons, machines, False, 0, 16, None, start)


@pytest.mark.parametrize("kind, name, text, edited", [
    ("gcode", "p.ngc", PROGRAM, EDITED),
    ("log", "r.csv", "time_s,x_ref_mm,y_ref_mm\n0,0,0\n0.001,0.1,0\n", "time_s,x_ref_mm,y_ref_mm\n0,0,0\n0.001,0.2,0\n"),
], ids=["program", "log"])
def test_a_tuning_id_follows_its_tasks_file(tmp_path, tune_bits, kind, name, text, edited):
    f = tmp_path / name
    f.write_text(text)
    first = _tune_id(tune_bits, f"{kind}:{f}")
    assert _tune_id(tune_bits, f"{kind}:{f}") == first
    f.write_text(edited)
    assert _tune_id(tune_bits, f"{kind}:{f}") != first


def test_a_tuning_id_follows_its_start_controller_files_content(tmp_path, tune_bits):
    start = tmp_path / "start.toml"
    start.write_text("# a start\n")
    first = _tune_id(tune_bits, "ballbar:20,30", str(start))
    start.write_text("# another start, same law\n")  # the law is read from it by the tuning; its bytes count here
    assert _tune_id(tune_bits, "ballbar:20,30", str(start)) != first
    assert _tune_id(tune_bits, "ballbar:20,30") != first


SWEEP = ["sweep", "--gcode", "p.ngc", "--coulomb-n", "0,5", "--controller", "servo-designed", "--workers", "0",
         "--no-plots", "--no-rrd", "--quiet", "--out", "s.csv", "--json"]


def test_an_edited_program_is_not_resumed_from_the_old_programs_rows(tmp_path, monkeypatch, run_cli):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.ngc").write_text(PROGRAM)
    code, out, _ = run_cli(*SWEEP)
    assert code == 0 and (json.loads(out)["ran"], json.loads(out)["skipped"]) == (2, 0)
    code, out, _ = run_cli(*SWEEP)  # unchanged: resumed, nothing run
    first = json.loads(out)
    assert code == 0 and (first["ran"], first["skipped"]) == (0, 2)
    (tmp_path / "p.ngc").write_text(EDITED)
    code, out, err = run_cli(*SWEEP)
    assert code == 2 and out == "" and "'s.csv' holds a different sweep" in err
    code, out, _ = run_cli(*SWEEP, "--force")
    again = json.loads(out)
    assert code == 0 and (again["ran"], again["skipped"]) == (2, 0) and again["sweep_id"] != first["sweep_id"]
    # the new program's rows, not the old: its path is longer (a diagonal), so it runs longer
    assert all(n["duration_s"] > o["duration_s"] for o, n in zip(first["rows"], again["rows"]))
