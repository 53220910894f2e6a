"""Every command that simulates checks its total simulated time before the first run (issue #28, "caps on total work").

One check (:func:`twin.loop.budget.check_sim_time`, default 2 h of machine time) used by run, ballbar,
sweep, sensitivity, tune, compare and calibrate: each is refused here with its estimate in the message
and nothing written; the override is tested on the check itself (so no long simulation runs).
"""

import re

import pytest

from twin.errors import TwinError
from twin.loop.budget import DEFAULT_MAX_SIM_HOURS, check_sim_time, how_many

FEEDS = ",".join(f"{1 + 0.01 * i:g}" for i in range(2000))
LOG = "time_s,x_ref_mm,y_ref_mm,x_mm,y_mm\n" + "".join(f"{k * 0.5:g},0,0,0,0\n" for k in range(20001))  # 10,000 s
CTRL = '[controller]\nkind = "pid"\nsample_time_s = 1e-3\nerror_unit = "mm"\ndiscretise = "tustin"\n[controller.x]\nkp = 1\n[controller.y]\nkp = 1\n'

CASES = {
    "ballbar, 2000 feeds": (["ballbar", "--feed-mm-s", FEEDS, "--no-plots", "--no-rrd"],
                            r"would simulate 66\.5 h of machine time \(2000 feeds × 2 directions × 59\.9 s on average\); "
                            r"the cap is 2 h, pass --max-sim-hours 67 to run it anyway"),
    "ballbar, one slow feed under a lowered cap": (["ballbar", "--feed-mm-s", "1", "--no-plots", "--no-rrd",
                                                    "--max-sim-hours", "0.1"],
                                                   r"would simulate 0\.218 h .*\(1 feed × 2 directions × 393 s\); "
                                                   r"the cap is 0\.1 h, pass --max-sim-hours 0\.22"),
    "sweep": (["sweep", "--coulomb-n", ",".join(str(i) for i in range(1600)), "--controller",
               "servo-designed,pole-placement", "--out", "s.csv", "--no-plots", "--no-rrd"],
              r"would simulate 2\.1\d h of machine time \(3200 points × 2\.41 s\)"),
    "sensitivity": (["sensitivity", "--param", "coulomb_n=0:30", "--n", "4096", "--out", "s.csv", "--no-plots",
                     "--no-rrd"], r"would simulate 21\.9 h of machine time \(16384 samples × 2 cases × 2\.41 s\)"),
    "tune": (["tune", "--controller", "pid-ff", "--tune", "x.kp", "--task", "ballbar:50,1", "--out", "t.toml"],
             r"would simulate 12\.6 h of machine time \(57 candidates × 1 machine × 795 s\)"),
    "compare, two long logs": (["compare", "--log", "long.csv", "--log", "long.csv", "--controller-file", "c.toml",
                                "--no-rrd", "--no-png"], r"would simulate 5\.56 h of machine time \(2 logs × 1e\+04 s\)"),
    "calibrate": (["calibrate", "--log", "long.csv", "--controller-file", "c.toml", "--free", "x.coulomb_n",
                   "--out", "cal.toml", "--no-png"], r"would simulate 5\.66e\+03 h of machine time \(at most 2038 "
                                                     r"evaluations × 1 log of 1e\+04 s in all\)"),
    "run, under a lowered cap": (["run", "--no-rrd", "--max-sim-hours", "0.0001"],
                                 r"would simulate 2\.41 s of machine time \(1 run × 2\.41 s\); the cap is 0\.0001 h"),
}


@pytest.mark.parametrize("argv, message", CASES.values(), ids=CASES.keys())
def test_a_job_beyond_the_cap_is_refused_with_its_estimate_before_any_run(tmp_path, monkeypatch, run_cli, argv,
                                                                        message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "long.csv").write_text(LOG)
    (tmp_path / "c.toml").write_text(CTRL)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run_cli(*argv)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert err.startswith("twin: error: this run would simulate ") and re.search(message, err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, no logs/ folder


def test_the_override_lets_the_same_estimate_pass_and_the_library_names_its_keyword():
    total = 2000 * 2 * 37.7
    how = how_many(2000, "feed") + " × 2 directions × 37.7 s"
    with pytest.raises(TwinError) as exc:
        check_sim_time(total, how)
    assert str(exc.value) == ("this run would simulate 41.9 h of machine time (2000 feeds × 2 directions × 37.7 s); "
                              "the cap is 2 h, pass max_sim_hours=42 to run it anyway")
    assert exc.value.cli_message().endswith("pass --max-sim-hours 42 to run it anyway")
    assert check_sim_time(total, how, max_sim_hours=42) == total
    assert check_sim_time(DEFAULT_MAX_SIM_HOURS * 3600.0, "at the cap") == 7200.0  # the cap itself passes
    with pytest.raises(TwinError, match=r"2\.00028 h .*the cap is 2 h, pass max_sim_hours=2\.1"):
        check_sim_time(7201.0, "just beyond")


@pytest.mark.parametrize("bad", [0, -1, float("nan"), float("inf"), True, "2"])
def test_a_cap_that_is_not_a_positive_number_of_hours_is_refused(bad):
    with pytest.raises(TwinError, match="max_sim_hours must be a positive finite number of hours"):
        check_sim_time(1.0, "one second", max_sim_hours=bad)


def test_the_api_takes_the_cap_as_a_keyword():
    import twin

    machine = twin.Machine.from_toml(None)
    with pytest.raises(TwinError, match=r"1\.31 h .*\(3 feeds × 2 directions × 785 s on average\).*max_sim_hours=1\.4 "):
        twin.ballbar(machine, feeds_mm_s=(0.1, 0.1001, 0.1002), radius_mm=10, max_sim_hours=0.5)
