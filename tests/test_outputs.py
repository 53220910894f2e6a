"""Outputs that cannot collide, and default outputs in a new folder each run (issue #28).

Every command plans all the files it will write (tables, recordings, plots, stores and the files a store
keeps beside it) and refuses two on one file, or one on a live store's file, in one line naming both, before
any work (:func:`twin.io.check_distinct`); a run's default outputs go to ``logs/<command>/<time>/``
(:func:`twin.io.new_run_folder`).
"""

import hashlib
import os
import re
import sqlite3
from pathlib import Path

import pytest

from twin.cli.common import distinct_names
from twin.errors import arg
from twin.io import OutputError, Planned, check_distinct, latest_run, new_run_folder

ROOT = Path(__file__).resolve().parent.parent
LOG = ROOT / "examples" / "logs" / "lab_table_circles.csv"
CONTROLLER = ROOT / "examples" / "controllers" / "lab_pid.toml"
CMP = ["compare", "--log", "log.csv", "--controller-file", "c.toml"]
CAL = ["calibrate", "--log", "log.csv", "--controller-file", "c.toml", "--free", "x.coulomb_n"]
GSA = ["sensitivity", "--param", "coulomb_n=0:30", "--n", "4"]
BOTH = "; give each output its own path"

# (id, argv, the one line's pattern: both paths named)
COLLISIONS = [
    # sensitivity: its table, store, indices, plots and recording
    ("gsa-rrd-on-indices", GSA + ["--out", "s.csv", "--rrd", "s_indices.csv"],
     r"--rrd 's_indices\.csv' is also the indices table written by --out" + BOTH),
    ("gsa-rrd-on-a-plot", GSA + ["--out", "s.csv", "--rrd", "s_fit_x_percent.png"],
     r"--rrd 's_fit_x_percent\.png' is also the plot written by --out"),
    ("gsa-rrd-on-the-table-dot-slash", GSA + ["--out", "s.csv", "--rrd", "./s.csv"],
     r"--rrd 's\.csv' is also the sweep table of --out" + BOTH),
    ("gsa-rrd-on-the-database", GSA + ["--out", "s.csv", "--rrd", "s.csv.sqlite"],
     r"--rrd 's\.csv\.sqlite' is also the sweep database written by --out"),
    ("gsa-rrd-on-the-lock", GSA + ["--out", "s.csv", "--rrd", "s.csv.sqlite.lock"],
     r"--rrd 's\.csv\.sqlite\.lock' is also the sweep's lock written by --out"),
    ("gsa-rrd-on-a-kept-database", GSA + ["--out", "s.csv", "--rrd", "s.csv.kept-1234abcd-20250101T000000Z.sqlite"],
     r"--rrd 's\.csv\.kept-1234abcd-20250101T000000Z\.sqlite' is also one of the kept databases 's\.csv\.kept-\*'"),
    ("gsa-default-out-rrd-on-its-shm", GSA + ["--rrd", "logs/sensitivity.parquet.sqlite-shm"],
     r"--rrd 'logs/sensitivity\.parquet\.sqlite-shm' is also the sweep database's shared memory written by --out"),
    # sweep
    ("sweep-rrd-on-the-fit-plot", ["sweep", "--out", "w.csv", "--rrd", "w_fit.png"],
     r"--rrd 'w_fit\.png' is also the plot written by --out" + BOTH),
    ("sweep-rrd-on-the-spike-plot", ["sweep", "--out", "w.csv", "--rrd", "sub/../w_spike.png"],
     r"--rrd 'sub/\.\./w_spike\.png' is also the plot 'w_spike\.png' written by --out"),
    ("sweep-rrd-on-the-journal", ["sweep", "--out", "w.csv", "--rrd", "w.csv.journal.jsonl"],
     r"--rrd 'w\.csv\.journal\.jsonl' is also the earlier version's journal written by --out"),
    ("sweep-default-out-rrd-on-its-plot", ["sweep", "--rrd", "logs/sweep_fit.png"],
     r"--rrd 'logs/sweep_fit\.png' is also the plot written by --out"),
    # compare, calibrate
    ("compare-rrd-and-png", CMP + ["--rrd", "F", "--png", "F"], r"--png 'F' is also the recording of --rrd" + BOTH),
    ("compare-rrd-and-png-spelled-apart", CMP + ["--rrd", "./F", "--png", "sub/../F"],
     r"--png 'sub/\.\./F' is also the recording of --rrd 'F'" + BOTH),
    ("compare-through-a-symbolic-link", CMP + ["--rrd", "link.rrd", "--png", "target.png", "--force"],
     r"--png 'target\.png' is also the recording of --rrd 'link\.rrd'"),
    ("calibrate-png-on-out", CAL + ["--out", "o.toml", "--png", "o.toml"],
     r"--png 'o\.toml' is also the calibrated parameter file of --out" + BOTH),
    ("calibrate-rrd-on-out", CAL + ["--out", "o.toml", "--rrd", "./o.toml"],
     r"--rrd 'o\.toml' is also the calibrated parameter file of --out" + BOTH),
    ("calibrate-rrd-and-png", CAL + ["--out", "o.toml", "--rrd", "r", "--png", "r"],
     r"--rrd 'r' is also the plot of --png" + BOTH),
    # ballbar: the recording and two pictures per feed
    ("ballbar-rrd-on-a-polar-plot", ["ballbar", "--plots", "x", "--rrd", "x_10mm_s_polar.png"],
     r"--rrd 'x_10mm_s_polar\.png' is also the polar plot written by --plots" + BOTH),
    ("ballbar-rrd-on-a-diagnosis", ["ballbar", "--plots", "x", "--feed-mm-s", "10,20", "--rrd", "x_20mm_s_diagnosis.png"],
     r"--rrd 'x_20mm_s_diagnosis\.png' is also the diagnosis chart written by --plots"),
    ("ballbar-a-feed-twice", ["ballbar", "--plots", "x", "--feed-mm-s", "10,10", "--no-rrd"],
     r"the polar plot 'x_10mm_s_polar\.png' written by --plots is also the polar plot written by --plots"),
    # tune, export, reproduce: files made from one name
    ("tune-table-links-to-out", ["tune", "--controller", "pid-ff", "--tune", "x.kp", "--task", "ballbar:5,10",
                                 "--out", "t.toml"],
     r"--out 't\.toml' is also the evaluations table 't\.evaluations\.csv' written by --out" + BOTH),
    ("export-hal-links-to-ini", ["export", "--controller", "pid-ff", "--format", "linuxcnc", "--out", "e.ini",
                                 "--force"],
     r"--out 'e\.ini' is also the linuxcnc HAL file 'e\.hal' written by --out"),
    ("reproduce-csv-links-to-json", ["reproduce", "--out", "prev", "--force", "--no-rrd"],
     r"the output file 'prev/table1\.csv' written by --out is also the output file 'prev/table1\.json' written by"),
    # a live store's files, for a command that has no store of its own
    ("run-rrd-on-a-live-wal", ["run", "--rrd", "live.csv.sqlite-wal", "--force"],
     r"--rrd 'live\.csv\.sqlite-wal' is the write-ahead log of the SQLite database 'live\.csv\.sqlite' \(a store's "
     r"file: writing it would corrupt the store\)" + BOTH),
    ("run-rrd-on-a-live-shm-not-made-yet", ["run", "--rrd", "live.csv.sqlite-shm"],
     r"--rrd 'live\.csv\.sqlite-shm' is the shared memory of the SQLite database 'live\.csv\.sqlite'"),
    ("run-rrd-on-a-live-database", ["run", "--rrd", "live.csv.sqlite", "--force"],
     r"--rrd 'live\.csv\.sqlite' is an existing SQLite database"),
    ("identify-out-on-a-live-lock", ["identify", "--out", "live.csv.sqlite.lock", "--force"],
     r"--out 'live\.csv\.sqlite\.lock' is the writer lock of the SQLite database 'live\.csv\.sqlite'"),
]


def _snapshot(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


@pytest.fixture
def outdir(tmp_path, monkeypatch):
    (tmp_path / "log.csv").write_bytes(LOG.read_bytes())
    (tmp_path / "c.toml").write_bytes(CONTROLLER.read_bytes())
    (tmp_path / "sub").mkdir()
    (tmp_path / "target.png").write_text("an earlier plot")
    (tmp_path / "link.rrd").symlink_to("target.png")
    (tmp_path / "t.evaluations.csv").symlink_to("t.toml")  # dangling: the table would be written onto --out
    (tmp_path / "e.ini").write_text("[JOINT_0]\n")
    (tmp_path / "e.hal").symlink_to("e.ini")
    (tmp_path / "prev").mkdir()
    (tmp_path / "prev" / "table1.json").write_text("{}")
    (tmp_path / "prev" / "table1.csv").symlink_to("table1.json")
    db = sqlite3.connect(tmp_path / "live.csv.sqlite")  # a store some other command keeps
    db.execute("CREATE TABLE rows (point_id TEXT)")
    db.commit()
    db.close()
    for side in ("-wal", ".lock"):
        (tmp_path / f"live.csv.sqlite{side}").write_bytes(b"")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("argv, pattern", [c[1:] for c in COLLISIONS], ids=[c[0] for c in COLLISIONS])
def test_two_outputs_on_one_file_are_refused_in_one_line_naming_both_and_nothing_is_written(run_cli, outdir, argv,
                                                                                            pattern):
    before = _snapshot(outdir)
    code, out, err = run_cli(*argv)
    assert code == 2, err
    assert out == "" and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("twin: error: "), err
    assert re.search(pattern, lines[0]), lines[0]
    assert _snapshot(outdir) == before  # no folder, table, store or plot left behind


def test_the_wal_of_the_sweeps_own_store_is_named_as_such_not_as_an_existing_file(run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an empty folder: nothing exists yet
    code, _, err = run_cli("sweep", "--out", "s.csv", "--rrd", "s.csv.sqlite-wal")
    assert code == 2 and "already exists" not in err
    assert "--rrd 's.csv.sqlite-wal' is also the sweep database's write-ahead log written by --out" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, what", [
    (["sweep", "--out", "s.csv"], "sweep table"),
    (GSA + ["--out", "s.csv"], "sweep table"),
    (["run", "--rrd", "s.csv"], "recording"),
    (["identify", "--out", "s.csv"], "model file"),
], ids=["sweep", "sensitivity", "run", "identify"])
def test_a_dangling_symbolic_link_as_output_is_refused_as_one(run_cli, tmp_path, monkeypatch, argv, what):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.csv").symlink_to("gone/nowhere.csv")
    code, out, err = run_cli(*argv)
    assert code == 2 and out == ""
    assert err.strip() == (f"twin: error: {what} 's.csv' is a dangling symbolic link (to 'gone/nowhere.csv', which "
                           f"does not exist); remove the link or give the path of a file")
    assert "not a twin sweep table" not in err and "not found" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]


# ------------------------------------------------------------------ the check itself


def test_check_distinct_sees_one_file_through_hard_links_and_patterns_and_passes_distinct_ones(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("x")
    os.link(a, b)
    with pytest.raises(OutputError, match=r"is also the plot of png"):
        check_distinct([Planned(a, "plot", arg("png"), given=True), Planned(b, "recording", arg("rrd"), given=True)])
    kept = Planned(tmp_path / "s.csv.kept-*", "kept databases", arg("out"), pattern=True, store=True)
    with pytest.raises(OutputError, match=r"one of the kept databases"):
        check_distinct([kept, Planned(tmp_path / "s.csv.kept-x.sqlite", "recording", arg("rrd"), given=True)])
    fine = [kept, Planned(tmp_path / "s.csv", "sweep table", given=True), Planned(tmp_path / "s.rrd", "recording"),
            Planned(tmp_path / "other" / "s.csv.kept-x.sqlite", "plot")]  # another folder: not the pattern's
    assert check_distinct(fine) == fine


def test_distinct_names_number_a_repeated_default():
    assert distinct_names(["compare_log.rrd", "compare_log.rrd", "compare_b.rrd", "compare_log.rrd"]) == [
        "compare_log.rrd", "compare_log-2.rrd", "compare_b.rrd", "compare_log-3.rrd"]


# ------------------------------------------------------------------ a new folder for each run's default outputs


def test_new_run_folders_are_unique_in_one_second_and_latest_is_a_relative_link_to_the_newest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("twin.io.outputs.run_stamp", lambda: "20250101T000000Z")  # three runs in the same second
    made = [new_run_folder(Path("logs") / "run") for _ in range(3)]
    assert [p.name for p in made] == ["20250101T000000Z", "20250101T000000Z-2", "20250101T000000Z-3"]
    assert all(p.is_dir() for p in made)
    latest = tmp_path / "logs" / "run" / "latest"
    assert latest.is_symlink() and os.readlink(latest) == "20250101T000000Z-3"
    assert latest_run(Path("logs") / "run") == made[-1]
    assert sorted(p.name for p in (tmp_path / "logs" / "run").iterdir()) == [p.name for p in made] + ["latest"]


def test_latest_is_a_text_file_where_links_cannot_be_made(tmp_path, monkeypatch):
    def no_links(*a, **k):
        raise OSError(1, "Operation not permitted")

    monkeypatch.setattr(os, "symlink", no_links)
    first = new_run_folder(tmp_path / "runs")
    second = new_run_folder(tmp_path / "runs")
    assert (tmp_path / "runs" / "latest").read_text() == second.name + "\n" and first != second
    assert latest_run(tmp_path / "runs") == second


def test_an_earlier_default_recording_does_not_stop_a_second_run(run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["run", "--path", "step", "--size-mm", "1", "--json"]
    codes = [run_cli(*argv)[0] for _ in range(2)]
    assert codes == [0, 0]
    runs = sorted(p for p in (tmp_path / "logs" / "run").iterdir() if p.name != "latest")
    assert len(runs) == 2 and all((r / "run_pole-placement_step_1mm.rrd").is_file() for r in runs)
    assert latest_run(tmp_path / "logs" / "run") == runs[-1]
    # A path the user names keeps the rule: an existing file needs --force.
    named = runs[0].relative_to(tmp_path) / "run_pole-placement_step_1mm.rrd"  # relative: short enough to quote
    code, _, err = run_cli(*argv, "--rrd", named)
    assert code == 2 and f"recording '{named}' already exists; pass --force to overwrite it" in err
