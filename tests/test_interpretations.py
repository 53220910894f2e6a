"""Interpretations of the paper's experiment: named variants, their loops, references, distances and claims."""

import math

import numpy as np
import pytest

import twin
from controllers.design import AxisServoGains, ServoGains
from twin.api import build_path
from twin.errors import TwinError
from twin.loop.registry import Controller, Design
from twin.machine.params import GantryParams
from twin.paper.interpretations import (
    INTERPRETATIONS,
    PAPER_TABLE1,
    TABLE1_PATHS,
    Interpretation,
    InterpretationResult,
    by_name,
    check_claims,
    designed_gains,
    run_interpretations,
)

FEED = 60.0  # mm/s: half the run time of the default 30 mm/s; the properties tested do not depend on it
NAMES = ("physical-stop-planned", "physical-stop-ideal", "physical-stop-aligned", "native-stop-planned",
         "native-merge-ideal", "native-damped-stop-planned")


@pytest.fixture(scope="module")
def params():
    return GantryParams()


@pytest.fixture(scope="module")
def result(params):
    return run_interpretations(params, [by_name(n).with_feed(FEED) for n in NAMES], seed=0)


def cells_of(result, name):
    return next(r for r in result.results if r.interpretation.name == name)


def test_every_combination_is_named_once_and_described():
    names = [i.name for i in INTERPRETATIONS]
    assert len(names) == len(set(names)) == 18
    assert len({i.description for i in INTERPRETATIONS}) == 18
    assert by_name("native-damped-merge-aligned").gains == "native-damped"
    with pytest.raises(TwinError, match=r"unknown interpretation 'nope'; expected one of physical-stop-planned"):
        by_name("nope")
    with pytest.raises(TwinError, match=r"unknown gains reading 'si'; expected one of physical, native"):
        Interpretation(gains="si", moves="stop", reference="planned")
    with pytest.raises(TwinError, match=r"feed_mm_s must be a positive number; got -1"):
        Interpretation(gains="native", moves="stop", reference="planned", feed_mm_s=-1)


def test_a_machine_reading_is_a_fourth_factor_named_after_a_plus():
    from twin.paper.interpretations import PHYSICS, machine_for

    it = by_name("physical-stop-aligned+delay")
    assert (it.gains, it.moves, it.reference, it.physics) == ("physical", "stop", "aligned", "delay")
    assert it.name == "physical-stop-aligned+delay" and by_name(it.name) == it
    assert by_name("physical-stop-aligned").physics == "as-built" and PHYSICS[0] == "as-built"
    assert "command delay of 1 ms" in it.description
    with pytest.raises(TwinError, match=r"unknown interpretation 'physical-stop-aligned\+heat'; expected one of "):
        by_name("physical-stop-aligned+heat")
    p = machine_for(GantryParams(), by_name("native-stop-ideal+presliding"))
    assert p.x.friction_model == p.y.friction_model == "lugre" and p.x.presliding_stiffness_n_m == 2.0e6
    p = machine_for(GantryParams(), by_name("native-stop-ideal+digital-drive"))
    assert p.y.velocity_loop_period_s == 2e-4 and p.y.current_loop_bandwidth_hz == 1000.0
    assert machine_for(GantryParams(), it).x.command_delay_s == 1e-3


def test_designed_gains_flip_only_the_ov_sign_for_native_damped():
    assert designed_gains("native") == {"x": {"P_GAIN": 9.21, "OV_GAIN": 0.21}, "y": {"P_GAIN": 4.55, "OV_GAIN": 0.13}}
    assert designed_gains("native-damped")["y"] == {"P_GAIN": 4.55, "OV_GAIN": -0.13}


def test_the_papers_own_table_meets_both_claims_and_is_at_distance_zero():
    c = check_claims(PAPER_TABLE1)
    assert c["designed_follows_better"]["cells_designed_better"] == 8 and c["designed_follows_better"]["holds"]
    m = c["squares_fit_worse_than_circles"]["mean_fit_percent"]
    assert m["designed"]["square"] == pytest.approx(82.625) and m["designed"]["circle"] == pytest.approx(95.55)
    assert c["squares_fit_worse_than_circles"]["holds"]
    r = InterpretationResult(INTERPRETATIONS[0], PAPER_TABLE1, {k: (0.0, 0.0) for k in PAPER_TABLE1}, {})
    assert r.rms_distance_points == 0.0 and r.max_distance_points == 0.0
    moved = dict(PAPER_TABLE1)
    moved[("circle", 10.0)] = (97.2, 96.0, 92.0, 92.7)  # 4 points off in one cell of 16
    r = InterpretationResult(INTERPRETATIONS[0], moved, {k: (0.0, 0.0) for k in moved}, {})
    assert r.max_distance_points == pytest.approx(4.0) and r.rms_distance_points == pytest.approx(1.0)


def test_physical_planned_is_todays_table_one(params, result):
    # The MC206X moves (MERGE off) are the twin's exact-stop trapezoids to within a servo period, so the
    # physical reading against the planned move is today's servo-designed / servo-baseline Table I.
    r = cells_of(result, "physical-stop-planned")
    g = r.gains["not_designed"]
    baseline = Controller("servo-baseline", servo=ServoGains(x=AxisServoGains(**g["x"]), y=AxisServoGains(**g["y"])))
    designed = Design.of(None, params).controller("servo-designed")
    machine = twin.Machine(params)
    for kind, size in (("circle", 10.0), ("square", 30.0)):
        path = build_path(params, kind, size, FEED)
        d = twin.run(machine, designed, path).to_dict()["fit_percent"]
        b = twin.run(machine, baseline, path).to_dict()["fit_percent"]
        assert r.cells[(kind, size)] == pytest.approx((d["x"], d["y"], b["x"], b["y"]), abs=0.3)


def test_references_order_the_fits_of_the_same_run(result):
    planned, ideal, aligned = (cells_of(result, f"physical-stop-{r}") for r in ("planned", "ideal", "aligned"))
    for key in TABLE1_PATHS:
        # ramps and corner stops are lost against the ideal path; the best shift can only recover some of it
        assert all(i < p for i, p in zip(ideal.cells[key], planned.cells[key]))
        assert all(a >= i - 1e-9 for a, i in zip(aligned.cells[key], ideal.cells[key]))
        assert all(d >= 0.0 for d in aligned.delays_s[key])  # the carriage is late, never early
    # squares lose a ramp pair per side against the ideal path, circles one in all
    assert np.mean(ideal.cells[("square", 30.0)]) < np.mean(ideal.cells[("circle", 10.0)])


def test_native_units_make_the_designed_loop_much_stiffer(result):
    phys, nat, damped = (cells_of(result, n) for n in ("physical-stop-planned", "native-stop-planned",
                                                        "native-damped-stop-planned"))
    for key in TABLE1_PATHS:
        assert min(nat.cells[key][:2]) > max(phys.cells[key][:2])  # designed, both axes
    # P_GAIN 9.21 per edge at 4000 edges/rev is 28.6 V/rad; OV_GAIN 0.21 per edge per ms is 6.5e-4 V/(rad/s)
    g = nat.gains["physical"]["designed"]["x"]
    assert g["P_GAIN"] == pytest.approx(9.21 * 10 / 2048 * 4000 / (2 * math.pi), rel=1e-12)
    assert g["OV_GAIN"] == pytest.approx(-0.21 * 10 / 2048 * 4000 * 1e-3 / (2 * math.pi), rel=1e-12)
    # which is why the OV sign hardly matters in the controller's units
    for key in TABLE1_PATHS:
        assert nat.cells[key] == pytest.approx(damped.cells[key], abs=0.5)


def test_the_undesigned_search_lands_on_the_same_physical_loop_in_either_unit(result):
    phys = cells_of(result, "physical-stop-planned").gains["physical"]["not_designed"]
    nat = cells_of(result, "native-stop-planned").gains["physical"]["not_designed"]
    for ax in ("x", "y"):
        # one step of the search grid is a factor (20 / 0.25)^(1/15) = 1.34
        assert nat[ax]["P_GAIN"] / phys[ax]["P_GAIN"] == pytest.approx(1.0, abs=0.35)


def test_json_has_the_16_cells_distances_and_claims(result):
    d = result.to_dict()
    assert [i["name"] for i in d["interpretations"]] == list(NAMES)
    one = d["interpretations"][0]
    assert {"name", "description", "table", "rms_distance_points", "max_distance_points", "claims"} <= set(one)
    assert len(one["table"]) == 4
    cells = [row[w][ax] for row in one["table"] for w in ("designed", "not_designed") for ax in ("x", "y")]
    assert len(cells) == 16 and all(math.isfinite(c) for c in cells)
    assert d["best"] == result.ranked()[0].interpretation.name
    assert one["rms_distance_points"] <= one["max_distance_points"]


def test_the_text_table_lists_every_interpretation_beside_the_paper(result):
    from twin.paper.report import table_text

    text = table_text(result)
    lines = text.splitlines()
    assert any(line.startswith("paper ") and "93.2 96.0 92.0 92.7" in line for line in lines)
    for r in result.results:
        line = next(x for x in lines if x.startswith(r.interpretation.name + " "))
        assert f"{r.rms_distance_points:6.1f}{r.max_distance_points:6.1f}" in line
    assert f"closest to the paper: {result.ranked()[0].interpretation.name}" in text


def test_reproduce_interpretations_on_the_command_line(run_cli, tmp_path, monkeypatch):
    import json

    from twin.paper import heldout, report

    # the cross-validation's wiring on a grid of one feed and one machine (the full grid takes minutes)
    monkeypatch.setattr(report, "held_out", lambda params, its, **kw: heldout.held_out(
        params, its, feeds_mm_s=(FEED,), physics=("as-built",), **kw))
    out = tmp_path / "rep"
    code, stdout, err = run_cli("reproduce", "--json", "--quiet", "--no-identify", "--no-rrd", "--out", out,
                                "--feed-mm-s", FEED, "--interpretations", "native-stop-ideal,physical-stop-planned",
                                "--cross-validate")
    assert code == 0, err
    res = json.loads(stdout)
    assert [i["name"] for i in res["interpretations"]] == ["native-stop-ideal", "physical-stop-planned"]
    assert res["interpretations"][0]["factors"]["feed_mm_s"] == FEED
    assert res["interpretations_best"] in ("native-stop-ideal", "physical-stop-planned")
    assert "table" in res and res["reading"] == "physical-stop-aligned"  # the main job ran too, on its reading
    cv = res["cross_validation"]
    assert {"rms_points", "max_points", "folds", "baselines"} <= set(cv) and len(cv["folds"]) == 4
    assert cv["n_candidates"] == 2 and set(cv["baselines"]) == {"shape_mean", "column_mean"}
    # each fold chose the reading closer to the paper on the other three paths, at the only feed
    by_name_ = {i["name"]: i for i in res["interpretations"]}
    for fold in cv["folds"]:
        assert fold["choices"]["feed_mm_s"] == FEED and fold["choices"]["reading"] in by_name_
        row = next(r for r in by_name_[fold["choices"]["reading"]]["table"]
                   if f"{r['path']} {r['size_mm']:g} mm" == fold["held_out"])
        assert fold["predicted_percent"] == [row["designed"]["x"], row["designed"]["y"], row["not_designed"]["x"],
                                             row["not_designed"]["y"]]
    # a bad name is refused before any work: one line, exit 2, no output folder
    bad = tmp_path / "bad"
    code, stdout, err = run_cli("reproduce", "--out", bad, "--interpretations", "native-stop-idael")
    assert code == 2 and stdout == "" and not bad.exists()
    assert err.startswith("twin: error: unknown interpretation 'native-stop-idael'; expected one of ")
    assert err.count("\n") == 1


def test_feed_calibration_fits_one_half_and_reports_the_other(params):
    from twin.paper.report import calibrate_feed

    feeds = (60.0, 90.0)
    (cal,) = calibrate_feed(params, [by_name("physical-stop-planned")], feeds_mm_s=feeds)
    assert set(cal.rms_by_feed) == set(feeds)
    best_c = min(feeds, key=lambda f: cal.rms_by_feed[f]["circle"])
    assert cal.fit_on_circles == {"feed_mm_s": best_c, "fit_rms_points": cal.rms_by_feed[best_c]["circle"],
                                  "predicted_rms_points": cal.rms_by_feed[best_c]["square"]}
    best_s = min(feeds, key=lambda f: cal.rms_by_feed[f]["square"])
    assert cal.fit_on_squares["predicted_rms_points"] == cal.rms_by_feed[best_s]["circle"]
    for row in cal.rms_by_feed.values():  # the halves are 8 cells each: all = sqrt of their mean square
        assert row["all"] == pytest.approx(math.sqrt((row["circle"] ** 2 + row["square"] ** 2) / 2))


def test_best_delay_is_the_best_shift_of_the_ideal_reference(params):
    from twin.loop.closedloop import run_closed_loop
    from twin.metrics import fit_percent
    from twin.paper.interpretations import _path, best_delay, make_controller
    from twin.paths.trio import ideal_reference

    path = _path(params, "circle", 10.0, "stop", FEED, 500.0)
    xy = run_closed_loop(params, make_controller(params, False, designed_gains("physical")), path).xy_m
    d, (fx, fy) = best_delay(path, xy)
    assert 0.0 < d < 0.2 and d == pytest.approx(round(d / 1e-3) * 1e-3)  # on the servo grid
    assert (fx, fy) == tuple(fit_percent(ideal_reference(path, delay_s=d).xy_m, xy))
    for other in (d - 0.003, d + 0.003, d - 0.02, d + 0.02, 0.0):  # checked one by one, the slow way
        assert np.mean(fit_percent(ideal_reference(path, delay_s=other).xy_m, xy)) <= (fx + fy) / 2 + 1e-9


def test_the_delay_search_by_shifts_is_the_search_one_reference_per_delay(params):
    """The search's fits from one shifted reference (running sums, one FFT) against one reference per delay,
    on a lagging, noisy carriage: the same fits, and NaN exactly where the reference (or an axis of it) is
    at rest over the whole run."""
    from twin.api import build_path
    from twin.paper import alignment

    rng = np.random.default_rng(2)
    coarse = np.arange(-alignment.MAX_DELAY_S, alignment.MAX_DELAY_S + 1e-12, 0.01)
    path = None
    for kind, size in (("circle", 10.0), ("square", 5.0)):
        path = build_path(params, kind, size)
        xy = np.vstack([np.repeat(path.xy_m[:1], 40, axis=0), path.xy_m[:-40]]) + rng.normal(0.0, 5e-6, (
            path.n_samples, 2))
        at_rest = []
        for delays in (coarse, np.arange(0.02, 0.06 + 1e-12, path.servo_period_s)):
            shifted = alignment._delay_fits(path, xy, path.feed_m_s, delays)
            direct = alignment._direct_fits(path, xy, path.feed_m_s, delays)
            # An axis at rest but for the rounding of the square's corners (1e-19 m) has no spread the sums
            # resolve: NaN there, where one reference per delay gives a fit below -1e6 %.
            rest = np.isnan(direct) | (direct < -1e6)
            assert np.array_equal(np.isnan(shifted), rest), kind
            np.testing.assert_allclose(shifted[~rest], direct[~rest], rtol=1e-10, atol=1e-8, err_msg=kind)
            at_rest.append(int(rest.any(axis=1).sum()))
        assert at_rest[1] == 0 and (kind == "circle" or at_rest[0] > 10), (kind, at_rest)  # the coarse grid
        # reaches references at rest on the short square
    off_grid = np.array([0.0105, 0.0333])  # not whole servo periods: computed one reference per delay
    assert alignment._grid_shifts(path, off_grid) is None
