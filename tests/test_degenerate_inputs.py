"""Degenerate but valid inputs compute without a numpy RuntimeWarning (issue 28, "RuntimeWarnings").

pytest runs with warnings as errors (pyproject's filterwarnings), so each command below fails here if a
division by zero, an invalid value or an overflow reaches numpy. Each case ends in the product's
one-line refusal or in documented, finite values: a constant log, a log whose tracking error is
identically zero, an axis at rest, a short window, a log whose command is zero, ballbar traces that are
perfect circles.
"""

import json
import math
import re

import numpy as np
import pytest

N = 120


def _write_log(path, x_ref, y_ref, x, y, u=None):
    t = np.arange(N) * 1e-3
    cols = [t, x_ref, y_ref, x, y] + ([] if u is None else [u, u])
    head = "time_s,x_ref_mm,y_ref_mm,x_mm,y_mm" + ("" if u is None else ",u_x_V,u_y_V")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=head, comments="", fmt="%.9g")


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t = np.arange(N) * 1e-3
    zero = np.zeros(N)
    ramp = 20.0 * t  # 20 mm/s along X
    _write_log(tmp_path / "constant.csv", zero, zero, zero, zero)
    _write_log(tmp_path / "zero_error.csv", ramp, zero, ramp, zero)
    _write_log(tmp_path / "y_at_rest.csv", ramp, zero, 0.99 * ramp, zero)
    _write_log(tmp_path / "zero_command.csv", ramp, zero, 0.99 * ramp, zero, u=zero)
    return tmp_path


def _finite(obj):
    """Every number in a JSON result is finite (None where a value is undefined)."""
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_finite(v) for v in obj)
    return not isinstance(obj, float) or math.isfinite(obj)


@pytest.mark.parametrize("log, tracking, position, png", [
    ("constant.csv", {"x": None, "y": None}, {"x": None, "y": None}, True),
    ("zero_error.csv", {"x": None, "y": None}, {"x": float, "y": None}, False),
    ("y_at_rest.csv", {"x": float, "y": None}, {"x": float, "y": None}, False),
])
def test_compare_on_a_degenerate_log_reports_undefined_fits_as_none(run_cli, folder, log, tracking, position, png):
    plot = ["--png", "c.png"] if png else ["--no-png"]  # the plot of a log at rest too
    code, out, err = run_cli("compare", "--log", log, "--controller", "servo-designed", "--no-rrd", *plot, "--json")
    assert code == 0 and err == "", err
    result = json.loads(out)
    assert _finite(result)
    for key, want in (("tracking_error_fit_percent", tracking), ("fit_percent", position)):
        got = result[key]
        assert {a: type(v) if v is not None else None for a, v in got.items()} == want, (key, got)


def test_compare_on_a_short_window_with_alignment_is_finite(run_cli, folder):
    code, out, err = run_cli("compare", "--log", "y_at_rest.csv", "--controller", "servo-designed", "--no-rrd",
                             "--no-png", "--window", "0:0.0105", "--align", "--max-offset-s", "0.001", "--json")
    assert code == 0, err
    assert _finite(json.loads(out))


@pytest.mark.parametrize("argv, pattern", [
    (["calibrate", "--log", "constant.csv", "--controller", "servo-designed", "--free", "x.coulomb_n", "--no-global",
      "--out", "c.toml", "--no-png", "--workers", "1", "--quiet"],
     r"the measured tracking error is constant over every fit window; nothing to fit"),
    (["calibrate", "--log", "zero_error.csv", "--controller", "servo-designed", "--free", "x.coulomb_n", "--no-global",
      "--out", "c.toml", "--no-png", "--workers", "1", "--quiet"],
     r"the measured tracking error is constant over every fit window; nothing to fit"),
    (["identify", "--log", "zero_command.csv", "--axis", "x"],
     r"the logs give axis x no first-order drive to identify \(its command does not move it\)"),
], ids=["calibrate-constant", "calibrate-zero-error", "identify-zero-command"])
def test_a_log_with_nothing_to_fit_is_refused_in_one_line(run_cli, folder, argv, pattern):
    before = sorted(p.name for p in folder.iterdir())
    code, out, err = run_cli(*argv)
    assert code == 2 and out == "", (code, out, err)
    assert len(err.splitlines()) == 1 and re.search(pattern, err), err
    assert sorted(p.name for p in folder.iterdir()) == before


def _trace(path, radial_um=None, xy_r_mm=None, n=72):
    rows = []
    for d, s in (("ccw", 1.0), ("cw", -1.0)):
        a = s * np.arange(n) * 360.0 / n
        if xy_r_mm is None:
            rows += [f"{d},{float(ak)!r},{float(radial_um)!r}" for ak in a]
        else:
            p = np.radians(a)
            rows += [f"{d},{xy_r_mm * math.cos(float(v))!r},{xy_r_mm * math.sin(float(v))!r}" for v in p]
    head = "direction,angle_deg,radial_um" if xy_r_mm is None else "direction,x_mm,y_mm"
    path.write_text(head + "\n" + "\n".join(rows) + "\n")


@pytest.mark.parametrize("kind", ["zero", "constant", "positions-on-the-circle"])
def test_a_perfect_circle_explains_nothing_and_every_value_is_finite(run_cli, folder, kind):
    if kind == "positions-on-the-circle":
        _trace(folder / "t.csv", xy_r_mm=50.0)
    else:
        _trace(folder / "t.csv", radial_um=0.0 if kind == "zero" else 5.0)
    code, out, err = run_cli("ballbar", "--data", "t.csv", "--radius-mm", "50", "--no-rrd", "--plots", "bb")
    assert code == 0, err
    assert "explains most: nothing (a perfect circle)" in out, out
    code, out, err = run_cli("ballbar", "--data", "t.csv", "--radius-mm", "50", "--no-rrd", "--no-plots", "--json")
    assert code == 0, err
    result = json.loads(out)
    assert _finite(result)
    test = result["tests"][0]
    assert set(test["diagnosis"]["explained_fraction"].values()) == {0.0}
    assert test["G_um"]["ccw"] == pytest.approx(0.0, abs=1e-6)
