"""`twin reproduce`: identification → design → Table I on the twin, tables and recordings."""

import csv
import json
import os
from pathlib import Path

import pytest

from twin.loop.registry import CONTROLLERS
from twin.machine.params import GantryParams
from twin.paper.reading import HELD_OUT, MAIN_FEED_MM_S, MAIN_READING
from twin.paper.table1 import PAPER_TABLE1, TABLE1_PATHS

DATA = Path(__file__).parent / "data" / "table1_candidates.csv"


def _reproduce(folder: Path) -> tuple[int, dict]:
    """``twin reproduce --json --quiet`` in ``folder`` (its default outputs: a new logs/reproduce/<time>/)."""
    import io
    from contextlib import redirect_stdout

    from twin.cli import main

    buf = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, redirect_stdout(buf):
        mp.chdir(folder)
        code = main(["reproduce", "--json", "--quiet"])
    return code, json.loads(buf.getvalue()) if code == 0 else {}


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """The main job as a newcomer runs it: no flags, in a fresh folder; (its run folder, its result, the folder)."""
    home = tmp_path_factory.mktemp("reproduce")
    code, res = _reproduce(home)
    assert code == 0
    out = home / Path(res["table_json"]).parent
    assert out.parent == home / "logs" / "reproduce"
    return out, res, home


@pytest.mark.slow
def test_the_main_job_runs_twice_in_one_folder_each_run_in_its_own_folder_with_equal_tables(reproduced):
    first, res1, home = reproduced
    code, res2 = _reproduce(home)  # the same command again: no --force needed, nothing overwritten
    assert code == 0
    second = home / Path(res2["table_json"]).parent
    assert second != first and second.parent == first.parent
    runs = sorted(p.name for p in first.parent.iterdir() if p.name != "latest")
    assert runs == sorted([first.name, second.name])  # both kept
    for name in ("table1.csv", "table1.json", "model_identified.json"):
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    assert res2["table"] == res1["table"]
    latest = first.parent / "latest"
    assert latest.is_symlink() and os.readlink(latest) == second.name and latest.resolve() == second.resolve()


@pytest.mark.slow
def test_table_has_every_path_and_controller_with_the_papers_values(reproduced):
    _, res, _ = reproduced
    rows = res["table"]
    assert [(r["path"], r["size_mm"]) for r in rows] == list(TABLE1_PATHS)
    for r in rows:
        assert set(r["twin"]) == set(CONTROLLERS) == set(r["linear_twin"])
        for c in CONTROLLERS:
            for ax in ("x", "y"):
                assert r["twin"][c][ax] <= 100.0 and r["linear_twin"][c][ax] <= 100.0
        pd = PAPER_TABLE1[(r["path"], r["size_mm"])]
        assert (r["paper"]["designed"]["x"], r["paper"]["designed"]["y"]) == pd[:2]
        # The designed state feedback follows a circle or square, and on a circle the time-aligned fit is high.
        assert r["twin"]["pole-placement"]["follows"]
        if r["path"] == "circle":
            assert r["twin"]["pole-placement"]["x"] > 95 and r["twin"]["pole-placement"]["y"] > 95
        # The linear twin (no friction, quantisation, saturation) is never worse than the physics by much.
        assert r["linear_twin"]["pole-placement"]["x"] >= r["twin"]["pole-placement"]["x"] - 0.5


@pytest.mark.slow
def test_the_main_job_runs_the_cited_reading_and_its_servo_rows_are_that_readings_table(reproduced):
    _, res, _ = reproduced
    assert res["reading"] == MAIN_READING and res["feed_mm_s"] == MAIN_FEED_MM_S
    assert res["held_out"]["rms_points"] == HELD_OUT.twin_rms_points and res["held_out"]["applies"]
    assert res["held_out"]["baselines"]["shape_mean"]["rms_points"] == HELD_OUT.shape_mean_rms_points
    # The servo rows are the reading's cells as the held-out check ran them (tests/data, no new runs).
    with open(DATA, newline="") as f:
        rows = list(csv.reader(line for line in f if not line.startswith("#")))
    stored = next(r for r in rows if r[0] == MAIN_READING and float(r[1]) == MAIN_FEED_MM_S)
    cells = [row["twin"][c][ax] for row in res["table"] for c in ("servo-designed", "servo-baseline") for ax in "xy"]
    assert cells == pytest.approx([float(v) for v in stored[2:]], abs=0.05)


@pytest.mark.slow
def test_runs_that_do_not_follow_are_marked_and_their_contour_figures_withheld(reproduced):
    from twin.paper.table1_text import table_text

    _, res, _ = reproduced
    for r in res["table"]:
        assert r["twin"]["lqr-energy"]["follows"] is False and r["max_contour_error_mm"]["lqr-energy"] is None
        for c in set(CONTROLLERS) - {"lqr-energy"}:
            assert r["twin"][c]["follows"] is True and r["max_contour_error_mm"][c] > 0.0
    assert set(res["not_following"]) == {"lqr-energy"}
    why = res["not_following"]["lqr-energy"]
    assert "too weak to overcome the guides' friction" in why and "0.007071 V/rad" in why
    lines = table_text(res).splitlines()
    energy = [line for line in lines if "lqr-energy" in line and "%" not in line and ":" not in line]
    assert len(energy) == 4 and all(line.endswith("does not follow") for line in energy)
    assert sum("does not follow" in line for line in lines if "pole-placement" in line) == 0


@pytest.mark.slow
def test_claims_are_reported_from_the_table(reproduced):
    from twin.paper.table1_text import table_text

    _, res, _ = reproduced
    claims = res["claims"]
    d = claims["designed_follows_better"]
    better = sum(r["twin"]["servo-designed"][ax] > r["twin"]["servo-baseline"][ax] for r in res["table"] for ax in "xy")
    assert d["cells_designed_better"] == better and d["cells"] == 8
    assert d["holds"] == (better > 4)
    s = claims["squares_fit_worse_than_circles"]
    for who, c in (("designed", "servo-designed"), ("not_designed", "servo-baseline")):
        for kind in ("circle", "square"):
            vals = [r["twin"][c][ax] for r in res["table"] if r["path"] == kind for ax in "xy"]
            assert s["mean_fit_percent"][who][kind] == pytest.approx(sum(vals) / 4)
    assert s["holds"] == all(m["square"] < m["circle"] for m in s["mean_fit_percent"].values())
    text = table_text(res)
    assert f"Reading of the experiment: {MAIN_READING} at {MAIN_FEED_MM_S:g} mm/s" in text
    assert f"claim 1, the designed controller follows better than the undesigned one: {'held' if d['holds'] else 'not held'}" in text
    assert f"claim 2, squares fit worse than circles: {'held' if s['holds'] else 'not held'}" in text
    assert (f"twin {HELD_OUT.twin_rms_points:.1f} points rms ({HELD_OUT.twin_max_points:.1f} max), shape-mean "
            f"baseline 4.4 (8.1), column-mean baseline 9.3 (15.3)") in text


@pytest.mark.slow
def test_design_comes_from_the_identified_model_close_to_the_twins_truth(reproduced):
    _, res, _ = reproduced
    truth = GantryParams()
    ident = res["identified"]
    for ax in ("x", "y"):
        a = truth.axis(ax)
        assert ident[ax]["K_M"] == pytest.approx(a.K_M, rel=0.05)
        assert ident[ax]["T_M"] == pytest.approx(a.T_M, rel=0.05)
    assert res["model_source"].startswith("identified")
    # The pole-placement gains were designed from the identified model: close to, not equal to, eq. 20.
    K = res["design"]["pole_placement"]["K"]
    assert K[0][1] == pytest.approx(9.1107, rel=0.05) and K[0][1] != pytest.approx(9.1107, abs=1e-4)


@pytest.mark.slow
def test_files_written_tables_and_one_recording_per_path_with_every_controller(reproduced):
    from twin.recording.reader import read_back

    out, res, home = reproduced
    saved = json.loads((out / "table1.json").read_text())
    assert saved["table"] == res["table"]
    with open(out / "table1.csv", newline="") as f:
        lines = list(csv.DictReader(f))
    assert len(lines) == 4 * len(CONTROLLERS)
    energy = [line for line in lines if line["controller"] == "lqr-energy"]
    assert all(line["follows"] == "false" and line["max_contour_error_mm"] == "" for line in energy)
    first = lines[0]
    assert float(first["twin_fit_x_percent"]) == pytest.approx(res["table"][0]["twin"][first["controller"]]["x"], abs=1e-4)
    assert json.loads((out / "model_identified.json").read_text())["x"] == res["identified"]["x"]
    assert len(res["recordings"]) == 4
    for rrd in res["recordings"]:
        assert Path(rrd).parent == out.relative_to(home)  # in the run's own folder
        data = read_back(home / rrd)
        for c in CONTROLLERS:
            assert f"x/position/{c}" in data and f"xy/{c}" in data
        assert "x/position/reference" in data and "xy/reference" in data
