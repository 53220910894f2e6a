"""Inputs that used to end in a traceback are one line and exit code 2 (issue #28, "tracebacks").

Each class is tried with several members: expressions nested in every way the G-code lexer recurses,
look-ahead depths past the cap, integers TOML cannot hold in every TOML reader, CSV fields past the
csv module's limit in every CSV reader, and write errors of the sweep store (a full disk injected,
and a real file-size limit in a subprocess) with the finished rows kept.
"""

import errno
import sqlite3
import subprocess
import sys
import textwrap

import pytest
from conftest import ROOT

from twin.errors import GcodeError
from twin.gcode.lexer import MAX_NESTING
from twin.gcode.limits import MAX_LOOKAHEAD, PlannerConfig
from twin.gcode.program import load_program


def one_error_line(code, out, err):
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twin: error: "), err
    return lines[0]


# ------------------------------------------------------------------ G-code nesting

DEEP = 200
NESTED = {
    "brackets": "G1 X" + "[" * DEEP + "1" + "]" * DEEP + " F100\n",
    "functions": "G1 X" + "ABS[" * DEEP + "1" + "]" * DEEP + " F100\n",
    "signs": "G1 X[" + "-" * 3000 + "1] F100\n",
    "mixed": "G1 Y[" + "SIN[-[" * DEEP + "1" + "]]" * DEEP + "] F100\n",
    "power operands": "G1 X[2**" + "[2**" * DEEP + "1" + "]" * DEEP + "] F100\n",
    "second line": "G1 X1 F100\nG1 Y[" + "[" * DEEP + "1" + "]" * DEEP + "]\n",
}


@pytest.mark.parametrize("text", NESTED.values(), ids=NESTED.keys())
def test_an_expression_nested_past_the_cap_is_refused_naming_the_file_and_line(text):
    line = text.count("\n")
    with pytest.raises(GcodeError, match=rf"^deep\.ngc:{line}: .*nests more than {MAX_NESTING} levels deep"):
        load_program("deep.ngc", text=text)


def test_nesting_up_to_the_cap_is_read_and_signs_on_one_line_do_not_add_up():
    n = MAX_NESTING - 2
    prog = load_program("ok.ngc", text="G1 X[" + "[" * n + "1" + "]" * n + "] F100\n")
    assert prog.blocks[-1].end_m[0] == pytest.approx(1e-3)
    many = "+".join(["[-1]"] * 3 * MAX_NESTING)  # many signs in a row of terms, each one level deep
    prog = load_program("ok.ngc", text=f"G1 X[{many}+{3 * MAX_NESTING + 2}] Y[-[-[-1]]] F100\n")
    assert prog.blocks[-1].end_m.tolist() == pytest.approx([2e-3, -1e-3])


def test_the_cli_refuses_a_deep_program_in_one_line(tmp_path, monkeypatch, run_cli):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "deep.ngc").write_text(NESTED["brackets"] + "M2\n")
    assert "deep.ngc:1: X: the expression nests more than 64" in one_error_line(*run_cli("plan", "deep.ngc"))


def test_a_program_whose_moves_are_too_short_to_plan_is_refused(tmp_path, monkeypatch, run_cli):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.ngc").write_text("G1 X[" + "SIN[" * 30 + "1" + "]" * 30 + "] F100\nM2\n")
    assert "tiny.ngc:1: the program's moves are too short to plan" in one_error_line(*run_cli("plan", "tiny.ngc"))


# ------------------------------------------------------------------ look-ahead

@pytest.mark.parametrize("depth", [MAX_LOOKAHEAD + 1, 10**12, 2**63])
def test_a_lookahead_past_the_cap_is_one_line(tmp_path, monkeypatch, run_cli, depth):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.ngc").write_text("G1 X5 F600\nG1 Y5\nM2\n")
    line = one_error_line(*run_cli("plan", "p.ngc", "--lookahead", depth))
    assert f"--lookahead must be a whole number of pieces from 2 to 100,000; got {depth}" in line


def test_a_lookahead_longer_than_the_program_plans_as_the_whole_program():
    from twin.gcode.planner import plan_program
    from twin.machine.params import load_params

    prog = load_program("p.ngc", text="G1 X5 F600\nG1 Y5\nG1 X0\nM2\n")
    params = load_params(None)
    whole = plan_program(prog, params, PlannerConfig(lookahead=MAX_LOOKAHEAD))
    short = plan_program(prog, params, PlannerConfig(lookahead=8))
    assert whole.reference.duration_s == pytest.approx(short.reference.duration_s)


# ------------------------------------------------------------------ integers TOML cannot hold

BIG = "9" * 400
TOML_FILES = {
    "parameter file": (["model", "--params", "f.toml"], f"[x]\nK_M = {BIG}\n", "[x] K_M"),
    "parameter file, an integer key": (["model", "--params", "f.toml"], f"[sim]\nnoslip_iterations = -{BIG}\n",
                                       "[sim] noslip_iterations"),
    "experiment file, a list": (["sweep", "--config", "f.toml", "--out", "s.csv"], f"[sweep]\nsize_mm = [1, {BIG}]\n",
                                "[sweep] size_mm"),
    "experiment file, the seed": (["sweep", "--config", "f.toml", "--out", "s.csv"], f"[sweep]\nseed = {BIG}\n",
                                  "[sweep] seed"),
    "controller file": (["run", "--controller-file", "f.toml", "--no-rrd"],
                        f'[controller]\nkind = "pid"\nsample_time_s = 1e-3\n[controller.x]\nkp = {BIG}\n'
                        f'[controller.y]\nkp = 1\n', "[controller.x] kp"),
    "study file": (["sensitivity", "--config", "f.toml", "--out", "s.csv"], f"[study]\nn = {BIG}\n", "[study] n"),
    "2**63, one past int64": (["model", "--params", "f.toml"], f"[x]\nK_M = {2**63}\n", "[x] K_M"),
}


@pytest.mark.parametrize("argv, text, key", TOML_FILES.values(), ids=TOML_FILES.keys())
def test_an_integer_toml_cannot_hold_is_refused_naming_the_key(tmp_path, monkeypatch, run_cli, argv, text, key):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f.toml").write_text(text)
    line = one_error_line(*run_cli(*argv))
    assert f"'f.toml': {key} is an integer of" in line and "from -2**63 to 2**63 - 1" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.toml"]


def test_an_integer_of_thousands_of_digits_is_refused_naming_the_line(tmp_path, monkeypatch, run_cli):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f.toml").write_text("[x]\nlead_m = 0.005\nK_M = " + "9" * 5000 + "\n")
    assert "'f.toml' holds a number of thousands of digits (line 3)" in one_error_line(
        *run_cli("model", "--params", "f.toml"))


def test_int64_itself_is_still_read(tmp_path):
    from twin.io import read_toml

    p = tmp_path / "ok.toml"
    p.write_text(f"[a]\nlo = {-(2**63)}\nhi = [{2**63 - 1}]\n")
    assert read_toml(p, what="file") == {"a": {"lo": -(2**63), "hi": [2**63 - 1]}}


# ------------------------------------------------------------------ CSV fields past the csv module's limit

FIELD = "1" * 200_000
HDR = "time_s,x_ref_mm,y_ref_mm,x_mm,y_mm\n"
CSV_FILES = {
    "log, data row": (["compare", "--log", "f.csv"], HDR + f"0,{FIELD},0,0,0\n", "line 2 of log 'f.csv'"),
    "log, header": (["compare", "--log", "f.csv"], f"time_s,{FIELD}\n0,1\n", "line 1 of log 'f.csv'"),
    "log, quoted field": (["identify", "--log", "f.csv", "--axis", "x"], HDR + f'0,"{FIELD}",0,0,0\n',
                          "line 2 of log 'f.csv'"),
    "reference": (["run", "--reference", "f.csv", "--no-rrd"], "# a comment\n" + HDR + f"0,0,{FIELD},0,0\n",
                  "line 3 of log 'f.csv'"),
    "sweep table": (["sweep", "--out", "f.csv", "--coulomb-n", "0", "--controller", "servo-designed"],
                    f"sweep_id,point_id\n{FIELD},b\n", "'f.csv'"),
}


@pytest.mark.parametrize("argv, text, where", CSV_FILES.values(), ids=CSV_FILES.keys())
def test_a_csv_field_past_the_limit_is_one_line_naming_the_file(tmp_path, monkeypatch, run_cli, argv, text, where):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f.csv").write_text(text)
    line = one_error_line(*run_cli(*argv))
    assert where in line and "field larger than field limit (131072)" in line


# ------------------------------------------------------------------ a full disk under the sweep store

SWEEP = ["sweep", "--coulomb-n", "0,5,10", "--controller", "servo-designed", "--path", "step", "--size-mm", "1",
         "--workers", "0", "--no-plots", "--no-rrd", "--quiet", "--out", "s.csv"]


def test_a_full_disk_during_a_sweep_is_one_line_and_the_finished_rows_are_kept(tmp_path, monkeypatch, run_cli):
    import twin.engine.store as store

    monkeypatch.chdir(tmp_path)
    real, calls = store.insert_rows, []

    def insert_then_fill(conn, columns, rows):
        calls.append(1)
        if len(calls) > 1:
            raise sqlite3.OperationalError("database or disk is full")
        return real(conn, columns, rows)

    monkeypatch.setattr(store, "insert_rows", insert_then_fill)
    line = one_error_line(*run_cli(*SWEEP))
    assert "cannot write the sweep database 's.csv.sqlite': no space" in line
    assert "the 1 finished row is kept there" in line
    with sqlite3.connect(tmp_path / "s.csv.sqlite") as conn:
        assert conn.execute("SELECT count(*) FROM rows").fetchone() == (1,)
    assert not (tmp_path / "s.csv.sqlite.lock").exists()
    monkeypatch.setattr(store, "insert_rows", real)  # space again: the same command finishes, the kept row skipped
    code, out, err = run_cli(*SWEEP, "--json")
    assert code == 0 and '"ran": 2' in out and '"skipped": 1' in out


FSIZE = textwrap.dedent('''
    import resource, signal, sys
    from dataclasses import dataclass
    from twin.engine.run import run_points
    from twin.errors import TwinError

    @dataclass(frozen=True)
    class P:
        index: int
        @property
        def point_id(self): return f"p{self.index}"

    @dataclass(frozen=True)
    class Ctx:
        sweep_id: str = "0123456789abcdef"

    COLS = [("point_id", "string"), ("index", "int64"), ("error", "string"), ("value", "float64")]
    def task(ctx, p): return {"point_id": p.point_id, "index": p.index, "error": None, "value": float(p.index)}
    def failed(ctx, p, msg): return {"point_id": p.point_id, "index": p.index, "error": msg, "value": None}

    limit = int(sys.argv[1])
    if limit:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    try:
        r = run_points([P(i) for i in range(300)], Ctx(), "t.csv", spec={"study": "fs"}, task=task, failed=failed,
                       columns=COLS, workers=0, min_write_interval_s=1e9)
    except TwinError as e:
        print(e)
        sys.exit(2)
    print(f"ran {r.ran} skipped {r.skipped}")
''')


def test_a_file_size_limit_reached_by_the_store_is_one_line_and_a_rerun_finishes(tmp_path):
    (tmp_path / "fsize.py").write_text(FSIZE)
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    first = subprocess.run([sys.executable, "fsize.py", "150000"], cwd=tmp_path, capture_output=True, text=True,
                           env=env, timeout=60)
    assert first.returncode == 2 and first.stderr == "", first.stderr
    assert "cannot write the sweep database 't.csv.sqlite': no space: the file-size limit" in first.stdout
    with sqlite3.connect(tmp_path / "t.csv.sqlite") as conn:
        kept = conn.execute("SELECT count(*) FROM rows").fetchone()[0]
    assert 0 < kept < 300 and f"the {kept} finished rows are kept there" in first.stdout
    again = subprocess.run([sys.executable, "fsize.py", "0"], cwd=tmp_path, capture_output=True, text=True, env=env,
                           timeout=60)
    assert again.returncode == 0 and again.stdout.strip() == f"ran {300 - kept} skipped {kept}"


def test_the_store_names_other_write_errors_without_claiming_a_full_disk(tmp_path):
    from twin.engine.db import describe_write_error

    db = tmp_path / "s.sqlite"
    assert describe_write_error(OSError(errno.EACCES, "Permission denied"), db) == "Permission denied"
    for full in (sqlite3.OperationalError("database or disk is full"), OSError(errno.ENOSPC, "No space left on device"),
                 OSError(errno.EDQUOT, "Disk quota exceeded")):
        assert describe_write_error(full, db).startswith("no space left on device (")
    assert describe_write_error(OSError(errno.EFBIG, "File too large"), db).startswith("no space: the file-size limit")
