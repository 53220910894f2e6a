"""Silent leniency and API misuse (issue 28): numbers are read in one grammar, lists refuse empty items and
repeats, and every public function refuses a wrong argument in one TwinError naming the keyword.

Every refusal here happens before any simulation (the calls return in milliseconds)."""

import inspect
import math
from pathlib import Path

import numpy as np
import pytest

import twin
from controllers.export import common as export_common
from controllers.export import read_trio
from controllers.export.common import ExportError
from twin.errors import TwinError
from twin.io import DECIMAL, NUMERAL, parse_number, split_list

ROOT = Path(__file__).resolve().parent.parent
MACHINE = twin.Machine()

# ------------------------------------------------------------------ the one grammar of a number in text

ODD_NUMERALS = ["1_000", "１２", "0x10", "1e5_0", "1 2", "٣", "1,5", "true", "", "--1", "1e", "."]
NOT_FINITE = ["nan", "inf", "-Infinity", "NaN", "1e999"]


@pytest.mark.parametrize("text, value", [("12", 12.0), (" -0.5 ", -0.5), ("1e-3", 1e-3), (".5", 0.5), ("5.", 5.0),
                                         ("+3E2", 300.0), ("-0", 0.0)])
def test_a_number_in_text_is_ascii_decimal_with_sign_point_and_exponent(text, value):
    assert parse_number(text, where="x") == value


@pytest.mark.parametrize("text", ODD_NUMERALS + NOT_FINITE)
def test_an_odd_numeral_is_refused_naming_where_it_was(text):
    float_takes_it = True
    try:
        float(text)
    except ValueError:
        float_takes_it = False
    with pytest.raises(TwinError, match=r"^--feed-mm-s: .*(is not a number|is not finite|beyond the range)"):
        parse_number(text, where="--feed-mm-s")
    if text in ("1_000", "１２", "٣", "nan", "inf", "1e999"):
        assert float_takes_it  # the leniency closed here: Python's float() reads these


@pytest.mark.parametrize("text", ["1.0", "1e3", "0x10", "1_0", "１２", "+", "9" * 400])
def test_a_whole_number_is_digits_and_a_sign_only(text):
    with pytest.raises(TwinError, match=r"^n: .*(not a whole number|digits; expected at most)"):
        parse_number(text, where="n", whole=True)
    assert parse_number(" -12 ", where="n", whole=True) == -12


def test_the_controllers_package_reads_numbers_in_the_same_grammar():
    # controllers/ may not import the twin: its reader holds the same grammar text, and both answer alike.
    assert export_common.NUMERAL == NUMERAL and NUMERAL.startswith(DECIMAL)
    for text in ["12", "-0.5", "1e-3", *ODD_NUMERALS, *NOT_FINITE]:
        try:
            ours = parse_number(text, where="k")
        except TwinError:
            ours = None
        try:
            theirs = export_common.parse_number(text, "k")
        except ExportError:
            theirs = None
        assert ours == theirs, text


@pytest.mark.parametrize("text, item", [("1,,2", 2), ("1,", 2), (",1", 1), (" , ", 1)])
def test_an_empty_list_item_is_refused_by_its_place(text, item):
    with pytest.raises(TwinError, match=rf"^--coulomb-n: (item {item} of .* is empty|expected a comma-separated list)"):
        split_list(text, where="--coulomb-n")


def test_a_name_twice_in_a_list_is_refused_naming_it():
    assert split_list("a, b", where="w", unique=True) == ["a", "b"]
    with pytest.raises(TwinError, match=r"^w: 'b' is given twice; expected each once$"):
        split_list("a,b,b", where="w", unique=True)


# ------------------------------------------------------------------ the command line


@pytest.mark.parametrize("argv, message", [
    (["run", "--feed-mm-s", "1_000"], r"argument --feed-mm-s: '1_000' is not a number"),
    (["run", "--size-mm", "１０"], r"argument --size-mm: '１０' is not a number"),
    (["ballbar", "--radius-mm", "0x10"], r"argument --radius-mm: '0x10' is not a number"),
    (["ballbar", "--feed-mm-s", "10,1e5_0"], r"argument --feed-mm-s: item 2 of '10,1e5_0': '1e5_0' is not a number"),
    (["plan", "p.ngc", "--lookahead", "1e3"], r"argument --lookahead: '1e3' is not a whole number"),
    (["sweep", "--workers", "２"], r"argument --workers: '２' is not a whole number"),
    (["identify", "--counts-per-rev", "4000,４000"], r"--counts-per-rev: item 2 of '4000,４000': .* not a whole number"),
    (["compare", "--log", "l.csv", "--window", "0:1_0"], r"argument --window: expected T0:T1 .*got '0:1_0'"),
    (["sensitivity", "--param", "coulomb_n=0:３０"], r"the high end of '0:３０': '３０' is not a number"),
    (["tune", "--controller", "pid-ff", "--tune", "x.kp", "--task", "ballbar:50,1_0", "--out", "t.toml"],
     r"--task ballbar: item 2 of '50,1_0' .*'1_0' is not a number"),
    (["tune", "--controller", "pid-ff", "--tune", "x.kp", "--task", "ballbar:50,50", "--out", "t.toml",
      "--constraint", "gain_margin_db>=６"], r"--constraint gain_margin_db: the value after >=: '６' is not a number"),
    (["sweep", "--coulomb-n", "1,,2"], r"argument --coulomb-n: item 2 of '1,,2' is empty"),
    (["sweep", "--x-coulomb-n", "1,"], r"argument --x-coulomb-n: item 2 of '1,' is empty"),
    (["design", "--poles=,-80,-80,-120,-120"], r"argument --poles: item 1 of .* is empty"),
    (["sweep", "--controller", "pole-placement,pole-placement"], r"argument --controller: 'pole-placement' is given twice"),
    (["calibrate", "--log", "l.csv", "--free", "x.coulomb_n,x.coulomb_n"], r"argument --free: 'x.coulomb_n' is given twice"),
    (["calibrate", "--log", "l.csv", "--free", "x.coulomb_n", "--free", "y.coulomb_n"], r"^twin: error: --free is given twice"),
    (["run", "--feed-mm-s", "10", "--feed-mm-s=20"], r"^twin: error: --feed-mm-s is given twice; give it once"),
    (["sensitivity", "--param", "coulomb_n=0:30", "--param", "coulomb_n=0:20"], r"--param gives coulomb_n twice"),
    (["identify", "--log", "l.csv", "--columns", "time_s=t,time_s=u"], r"--columns maps time_s twice \('t' and 'u'\)"),
    (["reproduce", "--interpretations", "a,,b"], r"--interpretations: item 2 of 'a,,b' is empty"),
])
def test_the_command_line_refuses_odd_numerals_empty_items_and_repeats(run_cli, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(*argv)
    assert (code, out) == (2, "")
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert __import__("re").search(message, err), err
    assert list(tmp_path.iterdir()) == []  # refused before any output, the default log folder included


# ------------------------------------------------------------------ files: CSV, G-code, controller files, TOML

CSV_ODD = ["1_000", "１２", "0x10", "1e5_0", " 1 2"]


def _csv(path: Path, header: str, rows: list[list[str]]) -> Path:
    path.write_text(header + "\n" + "\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("field", CSV_ODD)
@pytest.mark.parametrize("reader", ["log", "data", "trace"])
def test_every_table_reader_refuses_an_odd_numeral_by_line_and_column(tmp_path, reader, field):
    if reader == "log":
        rows = [[f"{k * 1e-3:g}", "0", "0", "0", "0"] for k in range(4)]
        rows[2][3] = field
        path = _csv(tmp_path / "l.csv", "time_s,x_ref_mm,y_ref_mm,x_mm,y_mm", rows)
        call, column = (lambda: twin.read_log(path)), "x_mm"
    elif reader == "data":
        from twin.identification import read_csv

        rows = [[f"{k * 1e-3:g}", "0", "0", "0", "0"] for k in range(4)]
        rows[2][3] = field
        path = _csv(tmp_path / "d.csv", "time_s,u_x_V,u_y_V,theta_x_rad,theta_y_rad", rows)
        call, column = (lambda: read_csv(path)), "theta_x_rad"
    else:
        from twin.iso230.trace import read_trace_csv

        rows = [["ccw", f"{a}", "0"] for a in range(0, 360, 90)]
        rows[2][2] = field
        path = _csv(tmp_path / "t.csv", "direction,angle_deg,radial_um", rows)
        call, column = (lambda: read_trace_csv(path, radius_m=0.05)), "radial_um"
    with pytest.raises(TwinError, match=rf"line 4 of .*, column '{column}'.*(is not a number|expected finite)"):
        call()


@pytest.mark.parametrize("word", ["X1_0", "X１２", "F１００", "X٣", "Y1e3"])
def test_a_gcode_word_takes_ascii_decimal_digits_only(tmp_path, word):
    prog = tmp_path / "p.ngc"
    prog.write_text(f"G21 G90\nG1 {word} F300\n", encoding="utf-8")
    with pytest.raises(twin.TwinError, match=rf"^{prog}:2: "):
        twin.plan(MACHINE, prog)


BAS = "SERVO_PERIOD = 1000\nBASE(0)\nUNITS = 800\nP_GAIN = 3.05\nBASE(1)\nUNITS = 800\nP_GAIN = 1.47\n"


def test_the_trio_block_reads_back_as_written():
    assert read_trio(BAS).axes[0]["P_GAIN"] == 3.05


@pytest.mark.parametrize("bad", ["P_GAIN = 1_000", "P_GAIN = ３", "P_GAIN = 0x10", "P_GAIN = inf", "P_GAIN AXIS(１) = 2",
                                 "UNITS = 1e5_0"])
def test_a_controller_block_refuses_an_odd_numeral_by_its_line(tmp_path, bad):
    path = tmp_path / "c.bas"
    path.write_text(BAS.replace("P_GAIN = 1.47", bad), encoding="utf-8")
    with pytest.raises(twin.TwinError, match=r"c.bas:7"):
        twin.load_controller_file(path)


def test_a_linuxcnc_ini_refuses_an_odd_numeral_naming_the_key(tmp_path):
    from twin.measured.export import export_controller

    ini, _ = export_controller(twin.Design.of(None, MACHINE.params).controller("pid-ff"), MACHINE.params, "linuxcnc",
                               tmp_path / "m.ini").files
    text = ini.read_text()
    twin.load_controller_file(ini)  # as written, it reads back
    for bad in ("1_000", "１", "0x10", "nan"):
        ini.write_text(text.replace("\nP = ", f"\nP = {bad}\nX_OLD = ", 1))
        with pytest.raises(twin.TwinError, match=r"\[JOINT_0\] P: expected (a number|a finite number)"):
            twin.load_controller_file(ini)


@pytest.mark.parametrize("kind, text, message", [
    ("params", "[x]\ncarriage_mass_kg = true\n", r"carriage_mass_kg must be a number; got bool True"),
    ("params", "[x]\ncoulomb_n = \"3\"\n", r"coulomb_n must be a number; got str '3'"),
    ("sweep", "[sweep]\nfeed_mm_s = true\n", r"feed_mm_s must be finite numbers of mm/s; got True"),
    ("sweep", "[friction]\ncoulomb_n = [1, false]\n", r"coulomb_n must be finite numbers of N; got False"),
    ("study", "[study]\nsize_mm = true\n[param]\ncoulomb_n = [0, 30]\n", r"size_mm must be a positive finite number"),
    ("study", "[param]\ncoulomb_n = [0, true]\n", r"the high end of the range must be a finite number"),
    ("study", "[param]\ncoulomb_n = \"0:1_0\"\n", r"the high end of '0:1_0': '1_0' is not a number"),
    ("controller", "[controller]\nkind = \"pid\"\nsample_time_s = 1e-3\nerror_unit = \"mm\"\n"
                   "[controller.x]\nkp = true\n[controller.y]\nkp = 1.0\n", r"kp.*got True"),
])
def test_a_toml_file_refuses_a_bool_or_text_where_a_number_is_expected(tmp_path, kind, text, message):
    path = tmp_path / f"{kind}.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(twin.TwinError, match=message):
        if kind == "params":
            twin.Machine.from_toml(path)
        elif kind == "sweep":
            twin.sweep.spec_from_sources(path)
        elif kind == "study":
            twin.gsa.study_from_sources(path)
        else:
            twin.load_controller_file(path)


# ------------------------------------------------------------------ the Python API


def _public_functions():
    return sorted(n for n in twin.__all__ if inspect.isfunction(getattr(twin, n)))


def test_every_public_function_checks_its_arguments():
    unchecked = [n for n in _public_functions() if not hasattr(getattr(twin, n), "accepts")]
    assert unchecked == []
    assert len(_public_functions()) >= 18
    for method in (twin.Machine.from_toml, twin.LinearModel.from_file):
        assert hasattr(method, "accepts")


def _plan():
    return twin.plan(MACHINE, ROOT / "examples" / "gcode" / "contour.ngc")


class _Log:  # not a MeasuredLog
    pass


M, P = MACHINE, MACHINE.params
NAN = math.nan
API_MISUSE = [
    # (function, arguments, keyword)
    ("run", lambda: twin.run(P, "pole-placement", twin.circle(1)), "machine"),
    ("run", lambda: twin.run(M, {"kind": "pid"}, twin.circle(1)), "controller"),
    ("run", lambda: twin.run(M, 3, twin.circle(1)), "controller"),
    ("run", lambda: twin.run(M, "pole-placement", "circle"), "path"),
    ("run", lambda: twin.run(M, "pole-placement", twin.circle(1), friction_comp="no"), "friction_comp"),
    ("run", lambda: twin.run(M, "pole-placement", twin.circle(1), seed=-1), "seed"),
    ("run", lambda: twin.run(M, "pole-placement", twin.circle(1), seed=True), "seed"),
    ("run", lambda: twin.run(M, "pole-placement", twin.circle(1), design="paper"), "design"),
    ("run", lambda: twin.run(M, "pole-placement", twin.circle(1), allow_unstable=1), "allow_unstable"),
    ("identify", lambda: twin.identify(P), "machine"),
    ("identify", lambda: twin.identify(M, seed=2**63), "seed"),
    ("identify", lambda: twin.identify(M, kind="chirp"), "kind"),
    ("identify", lambda: twin.identify(M, duration_s="10"), "duration_s"),
    ("design", lambda: twin.design(M), "model"),
    ("design", lambda: twin.design(None, machine=P), "machine"),
    ("design", lambda: twin.design(None, poles="-1,-2,-3,-4"), "poles"),
    ("design", lambda: twin.design(None, poles=(-1, -2, True, -4)), "poles"),
    ("design", lambda: twin.design(None, poles=(-1, -2)), "poles"),
    ("design", lambda: twin.design(None, position_weight=True), "position_weight"),
    ("design", lambda: twin.design(None, Q="eye"), "Q"),
    ("design", lambda: twin.design(None, R=[[1, 2]]), "R"),
    ("ballbar", lambda: twin.ballbar(M, radius_mm=True), "radius_mm"),
    ("ballbar", lambda: twin.ballbar(M, radius_mm="50"), "radius_mm"),
    ("ballbar", lambda: twin.ballbar(M, feeds_mm_s=10), "feeds_mm_s"),
    ("ballbar", lambda: twin.ballbar(M, feeds_mm_s=(10, -5)), "feeds_mm_s"),
    ("ballbar", lambda: twin.ballbar(M, feeds_mm_s=(10, 10)), "feeds_mm_s"),
    ("ballbar", lambda: twin.ballbar(M, feeds_mm_s=()), "feeds_mm_s"),
    ("ballbar", lambda: twin.ballbar(M, center_mm=(0, NAN)), "center_mm"),
    ("ballbar", lambda: twin.ballbar(M, controller=None), "controller"),
    ("plan", lambda: twin.plan(M, 3), "program"),
    ("plan", lambda: twin.plan(M, "p.ngc", planner="cubic"), "planner"),
    ("plan", lambda: twin.plan(M, "p.ngc", lookahead=0), "lookahead"),
    ("plan", lambda: twin.plan(M, "p.ngc", accel_mm_s2=-1), "accel_mm_s2"),
    ("plan", lambda: twin.plan(M, "p.ngc", origin_mm="0,0"), "origin_mm"),
    ("run_program", lambda: twin.run_program(M, "pole-placement", "p.ngc"), "program_plan"),
    ("run_program", lambda: twin.run_program(P, "pole-placement", None), "machine"),
    ("circle", lambda: twin.circle(radius_mm=True), "radius_mm"),
    ("circle", lambda: twin.circle(10, feed_mm_s=NAN), "feed_mm_s"),
    ("circle", lambda: twin.circle(10, feed_mm_s=-30), "feed_mm_s"),
    ("circle", lambda: twin.circle(10, direction="clockwise"), "direction"),
    ("square", lambda: twin.square("30"), "side_mm"),
    ("square", lambda: twin.square(30, accel_mm_s2=0), "accel_mm_s2"),
    ("step", lambda: twin.step(0), "size_mm"),
    ("step", lambda: twin.step(1, axis="z"), "axis"),
    ("read_log", lambda: twin.read_log(3), "path"),
    ("read_log", lambda: twin.read_log("l.csv", columns="time_s=t"), "columns"),
    ("read_log", lambda: twin.read_log("l.csv", measured="yes"), "measured"),
    ("load_controller_file", lambda: twin.load_controller_file(None), "path"),
    ("resolve_controller", lambda: twin.resolve_controller(2.5, M), "controller"),
    ("resolve_controller", lambda: twin.resolve_controller("pole-placement", P), "machine"),
    ("compare", lambda: twin.compare(M, "pole-placement", "l.csv"), "log"),
    ("compare", lambda: twin.compare(M, "pole-placement", _Log()), "log"),
    ("compare", lambda: twin.compare(P, "pole-placement", _Log()), "machine"),
    ("calibrate", lambda: twin.calibrate(M, "pole-placement", [_Log()], ["x.coulomb_n"]), "log"),
    ("calibrate", lambda: twin.calibrate(P, "pole-placement", [], ["x.coulomb_n"]), "machine"),
    ("export_controller", lambda: twin.export_controller("pid-ff", M, "linuxcnc", "m.ini"), "params"),
    ("export_controller", lambda: twin.export_controller("pid-ff", P, "fanuc", "m.ini"), "fmt"),
    ("export_controller", lambda: twin.export_controller("pid-ff", P, "linuxcnc", "m.ini", force="yes"), "force"),
    ("friction_sweep", lambda: twin.friction_sweep({"coulomb_n": [1]}, M), "spec"),
    ("sensitivity", lambda: twin.sensitivity(M, {"n": 8}), "study"),
    ("sensitivity", lambda: twin.sensitivity("m.toml", None), "machine"),
    ("reproduce", lambda: twin.reproduce(P), "machine"),
    ("reproduce", lambda: twin.reproduce(M, feed_mm_s=-1), "feed_mm_s"),
    ("reproduce", lambda: twin.reproduce(M, seed=0.5), "seed"),
    ("reproduce", lambda: twin.reproduce(M, identify="no"), "identify"),
    ("Machine.from_toml", lambda: twin.Machine.from_toml(3), "path"),
    ("LinearModel.from_file", lambda: twin.LinearModel.from_file(None), "path"),
]


@pytest.mark.parametrize("function, call, keyword", API_MISUSE,
                         ids=[f"{f}-{k}-{i}" for i, (f, _, k) in enumerate(API_MISUSE)])
def test_api_misuse_is_one_twin_error_naming_the_function_and_keyword(function, call, keyword):
    with pytest.raises(TwinError) as err:
        call()
    text = str(err.value)
    assert text.startswith(f"twin.{function}: {keyword}= got "), text
    assert "; expected " in text
    flag = "--" + keyword.replace("_", "-")
    assert err.value.cli_message().startswith(f"{flag} got "), err.value.cli_message()  # the function's name is the library's


def test_every_public_function_is_tried_with_bad_arguments():
    tried = {f for f, _, _ in API_MISUSE}
    assert set(_public_functions()) - tried == set()


@pytest.mark.parametrize("call, message", [
    (lambda: twin.run(M, "pole-placement", twin.circle(1), frictioncomp=True), r"unexpected keyword argument 'frictioncomp'"),
    (lambda: twin.circle(10, diretion="cw"), r"unexpected keyword argument 'diretion'; it accepts radius_mm, .*direction"),
    (lambda: twin.design(None, q=np.eye(4)), r"unexpected keyword argument 'q'.*Q, R"),
    (lambda: twin.Machine(params={"x": {}}), r"^twin.Machine: params= got a dict; expected a twin.GantryParams"),
    (lambda: twin.design(None, Q=np.eye(4)), r"^twin.design: Q and R must be given together"),
])
def test_a_wrong_keyword_or_an_inconsistent_call_is_one_twin_error(call, message):
    with pytest.raises(TwinError, match=message):
        call()


def test_good_arguments_still_pass_in_every_form():
    assert twin.circle(np.float64(10), feed_mm_s=np.int64(30)).size_mm == 10
    assert twin.step(-2, axis="both").size_mm == -2
    assert twin.design(None, poles=(-60, -60, -90 + 5j, -90 - 5j)).pole_placement is not None
    assert twin.Machine.from_toml(None).params == P
