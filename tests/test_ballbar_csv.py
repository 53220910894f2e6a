"""``twin ballbar --data``: the CSV trace format, its round trip, and every refusal pinned."""

import json

import numpy as np
import pytest
from ballbar_synthetic import synthetic_trace

from twin.iso230 import ballbar_from_trace, read_trace_csv, write_trace_csv
from twin.iso230.trace import TraceError

R = 0.02


@pytest.fixture(scope="module")
def trace():
    return synthetic_trace(R=R, feed=0.02, lost=(12e-6, 0.0), squareness=150e-6)


def _rows(trace, cols):
    lines = [",".join(["direction", *cols])]
    for dt in trace.directions:
        ang = np.degrees(np.unwrap(dt.angle_rad))
        for k in range(0, dt.n_samples, 3):
            vals = {"angle_deg": ang[k], "radial_um": dt.radial_m[k] * 1e6, "time_s": dt.t_s[k],
                    "x_mm": dt.xy_m[k, 0] * 1e3, "y_mm": dt.xy_m[k, 1] * 1e3}
            lines.append(",".join([dt.direction, *(f"{vals[c]:.9g}" for c in cols)]))
    return "\n".join(lines) + "\n"


def test_a_written_trace_reads_back_to_the_same_diagnosis(tmp_path, trace):
    path = write_trace_csv(tmp_path / "t.csv", trace)
    back = read_trace_csv(path, radius_m=R)
    for a, b in zip(trace.directions, back.directions):
        assert b.radial_m == pytest.approx(a.radial_m, abs=1e-11)
        assert np.max(np.abs(np.angle(np.exp(1j * (b.angle_rad - a.angle_rad))))) < 1e-7
    assert back.feed_m_s == pytest.approx(0.02, rel=1e-3)  # measured from time and angle
    d0 = ballbar_from_trace(trace).tests[0].diagnosis
    d1 = ballbar_from_trace(back).tests[0].diagnosis
    assert d1.backlash_m[0] == pytest.approx(d0.backlash_m[0], rel=2e-3)
    assert d1.squareness_rad == pytest.approx(d0.squareness_rad, rel=2e-3)


@pytest.mark.parametrize("cols", [("angle_deg", "radial_um"), ("x_mm", "y_mm"), ("time_s", "x_mm", "y_mm"),
                                  ("time_s", "radial_um")])
def test_every_column_layout_gives_the_same_diagnosis(tmp_path, trace, cols):
    path = tmp_path / "t.csv"
    path.write_text("# a measured trace\n" + _rows(trace, cols))
    tr = read_trace_csv(path, radius_m=R, feed_m_s=0.02 if cols == ("time_s", "radial_um") else None)
    dg = ballbar_from_trace(tr).tests[0].diagnosis
    assert dg.backlash_m[0] == pytest.approx(12e-6, rel=0.10)
    assert dg.squareness_rad == pytest.approx(150e-6, rel=0.10)
    if "time_s" in cols:
        assert tr.feed_m_s == pytest.approx(0.02, rel=0.01)


HEADER = "direction,angle_deg,radial_um\n"


def _turn(direction="ccw", n=72, span=360.0, start=0.0):
    ang = start + np.linspace(0.0, span, n, endpoint=False) * (1 if direction == "ccw" else -1)
    return "".join(f"{direction},{a:.4f},0.5\n" for a in ang)


BAD = [
    ("", r"is empty; expected a header line and rows of numbers"),
    ("angle_deg,radial_um\n1,2\n", r"no 'direction' column"),
    ("direction,angle_deg\nccw,1\n", r"no 'radial_um' column and no 'x_mm','y_mm' columns"),
    ("direction,radial_um\nccw,1\n", r"no 'angle_deg' or 'time_s' column"),
    ("direction,time_s,radial_um\nccw,0,1\n", r"the angle must come from 'time_s' and the feed; pass feed_mm_s"),
    ("direction,x_mm,radial_um\nccw,1,2\n", r"positions need both 'x_mm' and 'y_mm' columns; got only one"),
    ("direction,angle_deg,angle_deg,radial_um\n", r"has the column 'angle_deg' twice; expected each column once"),
    (HEADER + "up,0,1\n", r"line 2 of ballbar trace .*: direction 'up'; expected ccw or cw"),
    (HEADER + "ccw,zero,1\n", r"line 2 of ballbar trace .*, column 'angle_deg': 'zero' is not a number"),
    (HEADER + "ccw,0,nan\n", r"line 2 of ballbar trace .*, column 'radial_um' is 'nan'; expected finite numbers"),
    (HEADER + "ccw,0\n", r"line 2 of ballbar trace .* has 2 fields; expected 3 as in the header"),
    (HEADER + _turn("ccw"), r"no cw rows; expected both directions \(ccw and cw\)"),
    (HEADER + _turn("ccw") + _turn("cw", n=10), r"the cw trace has 10 samples; expected at least 36"),
    (HEADER + _turn("ccw", span=180.0) + _turn("cw"), r"the ccw trace covers 177.5 deg; expected one full turn"),
    (HEADER + _turn("ccw") + _turn("ccw").replace("ccw", "cw"), r"the cw trace turns backwards at sample 2"),
    (HEADER + "".join(f"ccw,{a},0\n" for a in [*range(0, 301, 5), 355]) + _turn("cw"),
     r"the ccw trace has a gap of 55.0 deg; expected samples at most 10 deg apart"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_a_bad_trace_file_is_refused_with_one_sentence_naming_the_file(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TraceError, match=message) as err:
        read_trace_csv(path, radius_m=R)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_time_must_increase(tmp_path):
    path = tmp_path / "t.csv"
    times = [*np.arange(40) * 0.1, 3.9]
    path.write_text("direction,time_s,radial_um\n" + "".join(f"ccw,{t:.1f},0\n" for t in times))
    with pytest.raises(TraceError, match=r"time must increase: line 42 of ballbar trace .*t\.csv. has time_s = 3\.9 after 3\.9"):
        read_trace_csv(path, radius_m=R, feed_m_s=0.02)


def test_twin_ballbar_data_diagnoses_a_file_and_refuses_a_bad_one_in_one_line(tmp_path, run_cli, trace):
    path = write_trace_csv(tmp_path / "trace.csv", trace)
    out = tmp_path / "out"
    out.mkdir()
    code, stdout, stderr = run_cli("ballbar", "--data", path, "--radius-mm", 20, "--json",
                                   "--plots", out / "bb", "--rrd", out / "bb.rrd")
    assert code == 0, stderr
    res = json.loads(stdout)
    test = res["tests"][0]
    assert test["feed_mm_s"] == pytest.approx(20.0, rel=1e-3)
    assert test["diagnosis"]["backlash_um"]["x"] == pytest.approx(12.0, rel=0.1)
    assert sorted(p.name for p in out.iterdir()) == ["bb.rrd", "bb_20mm_s_diagnosis.png", "bb_20mm_s_polar.png"]
    bad = tmp_path / "bad.csv"
    bad.write_text(HEADER + "ccw,0,1\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    code, stdout, stderr = run_cli("ballbar", "--data", bad, "--plots", tmp_path / "x", "--rrd", tmp_path / "x.rrd")
    assert code == 2 and stdout == ""
    assert stderr.startswith("twin: error: ") and stderr.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    code, _, stderr = run_cli("ballbar", "--data", path, "--controller", "servo-designed")
    assert code == 2 and "--controller applies to a test on the twin" in stderr
    code, _, stderr = run_cli("ballbar", "--data", path, "--feed-mm-s", "10,20")
    assert code == 2 and "--data takes at most one --feed-mm-s" in stderr
