"""``twin sensitivity`` on the twin: a study killed midway and resumed, the physics it finds, its files, its refusals.

One study (Sobol', N = 16, Coulomb and viscous friction and the dummy, both servo controllers, a circle of
R = 2 mm at the low feed of 20 mm/s: 160 closed-loop runs) is started in a subprocess, killed with SIGKILL
after some runs, and finished by a second run of the same command; the tests read its store, result and files.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from twin import sweep as sw
from twin.errors import DataError
from twin.gsa import INDEX_COLUMNS

STUDY = ("sensitivity", "--param", "coulomb_n=0:20", "--param", "viscous_n_s_m=0:60", "--n", "16", "--size-mm", "2",
         "--feed-mm-s", "20", "--quiet")
RUNS = 16 * (3 + 2) * 2  # N (D + 2) per controller, D = 2 parameters and the dummy


def _rows(db: Path) -> list[dict]:
    try:
        return sw.read_store(db)[1]
    except DataError:  # not made yet
        return []


def _strip(rows):
    return sorted(({k: v for k, v in r.items() if k != "wall_s"} for r in rows), key=lambda r: r["index"])


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The study killed after at least 10 runs and finished by a re-run: (result JSON, folder, rows at the kill)."""
    from twin.cli import main

    folder = tmp_path_factory.mktemp("gsa")
    out = folder / "s.parquet"
    db = folder / "s.parquet.sqlite"
    cmd = [sys.executable, "-m", "twin", *STUDY, "--workers", "1", "--out", str(out), "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=folder)
    t0 = time.monotonic()
    while len(_rows(db)) < 10 and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)  # no chance to clean up
    proc.communicate(timeout=60)
    at_kill = _rows(db)
    assert 10 <= len(at_kill) < RUNS, "the study finished before the kill"
    # The same command again (in this process, on two workers) finishes it.
    import contextlib
    import io

    buf_out, buf_err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf_out), contextlib.redirect_stderr(buf_err):
        code = main([*STUDY, "--workers", "2", "--out", str(out), "--json"])
    assert code == 0, buf_err.getvalue()
    return json.loads(buf_out.getvalue()), folder, at_kill


@pytest.mark.slow
def test_a_killed_study_rerun_completes_with_no_run_lost_or_duplicated(study):
    res, folder, at_kill = study
    assert (res["points"], res["ran"], res["skipped"], res["failed"]) == (RUNS, RUNS - len(at_kill), len(at_kill), 0)
    rows = _rows(folder / "s.parquet.sqlite")
    assert sorted(r["index"] for r in rows) == list(range(RUNS))
    assert len({r["point_id"] for r in rows}) == RUNS
    # The runs finished before the kill are kept as they were (not run again).
    done = {r["point_id"]: r for r in _strip(rows)}
    assert all(done[r["point_id"]] == r for r in _strip(at_kill))
    table = sw.read_table(folder / "s.parquet")  # the export holds every run too
    assert _strip(table) == _strip(rows)


@pytest.mark.slow
def test_coulomb_friction_dominates_the_reversal_spike_at_low_feed_and_viscous_friction_does_not(study):
    res, _, _ = study
    for a in (a for a in res["analyses"] if a["kpi"] == "reversal_spike_um"):
        ix = {i["parameter"]: i for i in a["indices"]}
        c, v, d = ix["coulomb_n"], ix["viscous_n_s_m"], ix["dummy"]
        assert a["blocks_used"] == 16
        assert c["ST"] - c["ST_conf"] > v["ST"] + v["ST_conf"], a  # told apart by their intervals
        assert c["S1"] > 0.5, a  # Coulomb alone explains most of the spike's variance
        assert v["ST"] < 0.1, a  # viscous friction: under a tenth of the spike's variance, interactions included
        assert (d["S1"], d["ST"], d["ST_conf"]) == (0.0, 0.0, 0.0) and a["dummy_ok"]
        assert "coulomb_n" in a["influential"] and "viscous_n_s_m" not in a["influential"]


@pytest.mark.slow
def test_the_indices_table_plots_and_recording_hold_the_results_indices(study):
    from matplotlib.image import imread

    from twin.recording.core import entity_name

    res, folder, _ = study
    table = sw.read_table(res["indices"], INDEX_COLUMNS)
    by_key = {(r["kpi"], r["controller"], r["parameter"]): r for r in table}
    assert len(table) == 6 * 2 * 3  # KPIs x controllers x parameters (first order)
    for a in res["analyses"]:
        for ix in a["indices"]:
            row = by_key[(a["kpi"], a["controller"], ix["parameter"])]
            assert row["ST"] == pytest.approx(ix["ST"], abs=1e-6) and row["S1"] == pytest.approx(ix["S1"], abs=1e-6)
    assert [Path(p).name for p in res["plots"]] == [f"s_{k}.png" for k in res["study"]["kpi"]]
    img = imread(res["plots"][0])
    assert img.shape[0] > 300 and img.shape[1] > 600 and float(np.std(img)) > 0.05  # a drawn chart, not a blank
    bars, rows, texts = _read(res["rrd"])
    for a in res["analyses"]:
        for which in ("ST", "S1"):
            np.testing.assert_allclose(bars[f"gsa/{a['kpi']}/{entity_name(a['controller'])}/{which}"],
                                       [ix[which] for ix in a["indices"]], atol=1e-6)
    # The runs shown beside the indices: per controller the centre of the ranges and Coulomb at both ends,
    # every servo period of the run (the circle's 12.6 mm at 20 mm/s, with its ramps: over 600).
    for ctrl in ("pole-placement", "servo-designed"):
        for label in ("centre", "coulomb_n low", "coulomb_n high"):
            assert rows[f"x/position/{entity_name(f'{ctrl} | {label}')}"] == rows["x/position/reference"] > 600
    c = next(a for a in res["analyses"] if a["kpi"] == "reversal_spike_um")["indices"][0]
    assert f"| coulomb_n | {c['S1']:.3f} ± {c['S1_conf']:.3f} | {c['ST']:.3f} ± {c['ST_conf']:.3f} |" in texts[
        "gsa/reversal_spike_um/table"]


def _read(path):
    """A recording's bar charts (values), temporal row counts and text documents, by entity.

    The bars through twin.recording.reader.read_back (a BarChart's tensor as Rerun's Python values).
    """
    from twin.recording.reader import read_back, rrd_reader

    bars = {e: cols["BarChart:values"][-1][0]["buffer"] for e, cols in read_back(path).items()
            if "BarChart:values" in cols}
    rows, texts = {}, {}
    for chunk in rrd_reader(path).stream():
        entity = chunk.entity_path.lstrip("/")
        batch = chunk.to_record_batch()
        if "TextDocument:text" in batch.schema.names:
            texts[entity] = batch.column("TextDocument:text").to_pylist()[-1][0]
        if not chunk.is_static:
            rows[entity] = rows.get(entity, 0) + batch.num_rows
    return bars, rows, texts


def test_bad_studies_are_one_line_exit_2_and_leave_no_files(run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cases = [
        (("--param", "colomb_n=0:30"), r"unknown parameter 'colomb_n' in the study; expected one of"),
        (("--param", "coulomb_n=0:30", "--n", "12"), r"n must be a power of 2 of at least 4"),
        (("--param", "backlash_m=0:0.01"), r"parameter backlash_m: the high end of its range \(0.01 m\) makes an "
                                           r"invalid machine"),
        (("--param", "coulomb_n=0:30", "--workers", "2", "--scheduler", "tcp://h:1"),
         r"--workers and --scheduler exclude each other"),
        (("--param", "coulomb_n=0:30", "--path", "square", "--kpi", "reversal_spike_um"),
         r"the KPI reversal_spike_um is defined on a circle path only"),
        (("--param", "coulomb_n=0:30", "--size-mm", "200"), r"leaves the X travel"),
        (("--param", "coulomb_n=0:30", "--out", "s.txt"), r"must end in \.parquet or \.csv"),
        (("--param", "coulomb_n", "--n", "4"), r"--param takes NAME=LO:HI"),
    ]
    import re

    for args, message in cases:
        code, out, err = run_cli("sensitivity", *args, "--json")
        assert code == 2 and out == "", (args, err)
        assert err.startswith("twin: error: ") and err.count("\n") == 1 and re.search(message, err), (args, err)
    assert list(tmp_path.iterdir()) == []  # not even the default logs/ folder


def test_the_progress_bar_names_the_study(run_cli, tmp_path):
    code, _, err = run_cli("sensitivity", "--method", "morris", "--n", "2", "--param", "coulomb_n=0:20", "--controller",
                           "servo-designed", "--size-mm", "2", "--no-rrd", "--no-plots", "--out", tmp_path / "s.csv")
    assert code == 0, err
    lines = err.splitlines()
    assert lines and all(ln.startswith("twin sensitivity [") for ln in lines), err
    assert lines[-1].startswith("twin sensitivity [" + "#" * 30 + "] 6/6 points")
