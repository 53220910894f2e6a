"""Every table the product reads gets the same checks of its numbers (issue 28, "absurd numbers").

One check lives in :mod:`twin.io` (:func:`~twin.io.check_values` with a :class:`~twin.io.Quantity` per
column, :func:`~twin.io.check_sample_period` for the time column), and every reader calls it: the
closed-loop log (CSV and .mat), the reference file, identification's data file (angles in rad and in
counts) and the ballbar trace (radial deviations and positions). Here each reader gets NaN, infinities,
1e300 and a wrong sign (time going backwards, a deviation below minus the bar's length) in each of its
columns, and a 2 s sample period; each is refused in one sentence naming the file, the line (as an
editor counts it) and the column. Through the command line the same refusals are one line, exit 2,
nothing written.
"""

import re
from pathlib import Path

import numpy as np
import pytest

from twin.errors import DataError
from twin.identification import read_csv as read_identification_csv
from twin.iso230 import read_trace_csv
from twin.machine.params import GantryParams
from twin.measured import read_log, read_reference

ROW = 5
"""The data row (0-based) every bad value is put in: line ROW + 3 of a file with one comment line and a header."""
R_M = 0.05


def _csv(path: Path, header: list[str], rows: np.ndarray | list) -> Path:
    body = "\n".join(",".join(str(v) for v in r) for r in rows)
    path.write_text("# a table\n" + ",".join(header) + "\n" + body + "\n")
    return path


def _log_rows(n: int = 20, period: float = 1e-3) -> tuple[list[str], list[list]]:
    t = np.arange(n) * period
    x = t * 10.0
    rows = [[repr(float(t[k])), repr(float(x[k])), "0.5", repr(float(0.99 * x[k])), "0.49", "0.1", "-0.1"]
            for k in range(n)]
    return ["time_s", "x_ref_mm", "y_ref_mm", "x_mm", "y_mm", "u_x_V", "u_y_V"], rows


def _identify_rows(counts: bool, n: int = 220, period: float = 1e-3) -> tuple[list[str], list[list]]:
    rng = np.random.default_rng(0)
    u = np.sign(rng.standard_normal((n, 2)))
    theta = np.cumsum(u, axis=0) * 0.01
    angles = ["theta_x_counts", "theta_y_counts"] if counts else ["theta_x_rad", "theta_y_rad"]
    fmt = (lambda v: str(int(round(v * 1000)))) if counts else (lambda v: repr(float(v)))
    rows = [[repr(k * period), repr(float(u[k, 0])), repr(float(u[k, 1])), fmt(theta[k, 0]), fmt(theta[k, 1])]
            for k in range(n)]
    return ["time_s", "u_x_v", "u_y_v", *angles], rows


def _trace_rows(xy: bool, period: float = 1e-2) -> tuple[list[str], list[list]]:
    rows = []
    for d, sign in (("ccw", 1.0), ("cw", -1.0)):
        for k in range(41):  # 9 degrees apart, 360 degrees
            a = sign * 9.0 * k
            r = R_M * 1e3 + 0.002 * np.cos(np.radians(a))
            p = [repr(float(r * np.cos(np.radians(a)))), repr(float(r * np.sin(np.radians(a))))]
            rows.append([d, repr(k * period), *(p if xy else [repr(a), repr(float(1.0 + np.sin(np.radians(a))))])])
    return ["direction", "time_s", *(["x_mm", "y_mm"] if xy else ["angle_deg", "radial_um"])], rows


def _mat(path: Path, header: list[str], rows: list[list]) -> Path:
    from scipy.io import savemat

    cols = np.array([[float(v) for v in r] for r in rows])
    savemat(path.with_suffix(".mat"), {h.lower(): cols[:, j][:, None] for j, h in enumerate(header)})
    return path.with_suffix(".mat")


# reader name -> (make the rows, write the file, read it, its columns to corrupt)
READERS = {
    "log-csv": (lambda: _log_rows(), _csv, lambda p: read_log(p),
                ["time_s", "x_ref_mm", "y_ref_mm", "x_mm", "y_mm", "u_x_V", "u_y_V"]),
    "log-mat": (lambda: _log_rows(), _mat, lambda p: read_log(p), ["time_s", "x_ref_mm", "x_mm", "u_y_V"]),
    "reference-csv": (lambda: (_log_rows()[0][:3], [r[:3] for r in _log_rows()[1]]), _csv,
                      lambda p: read_reference(p, GantryParams()), ["time_s", "x_ref_mm", "y_ref_mm"]),
    "identify-rad": (lambda: _identify_rows(False), _csv, lambda p: read_identification_csv(p),
                     ["time_s", "u_x_v", "u_y_v", "theta_x_rad", "theta_y_rad"]),
    "identify-counts": (lambda: _identify_rows(True), _csv, lambda p: read_identification_csv(p, counts_per_rev=4000),
                        ["time_s", "u_y_v", "theta_x_counts", "theta_y_counts"]),
    "ballbar-radial": (lambda: _trace_rows(False), _csv, lambda p: read_trace_csv(p, radius_m=R_M),
                       ["time_s", "angle_deg", "radial_um"]),
    "ballbar-xy": (lambda: _trace_rows(True), _csv, lambda p: read_trace_csv(p, radius_m=R_M),
                   ["time_s", "x_mm", "y_mm"]),
}
BAD = {"nan": "nan", "inf": "inf", "-inf": "-inf", "1e300": "1e300", "-1e300": "-1e300"}
CASES = [(r, c, b) for r, spec in READERS.items() for c in spec[3] for b in BAD]


def _where(reader: str, column: str) -> str:
    """How the refusal names the bad field: line and column of a CSV, sample and column of a .mat."""
    if reader == "log-mat":
        return rf"sample {ROW + 1} of log '.*t\.mat', {column.lower()}"
    return rf"line {ROW + 3} of .*'.*t\.csv', column '{column.lower()}'"


def _write_bad(tmp_path: Path, reader: str, column: str, value: str) -> Path:
    make, write, _, _ = READERS[reader]
    header, rows = make()
    rows[ROW][header.index(column)] = value
    return write(tmp_path / "t.csv", header, rows)


@pytest.mark.parametrize("reader", READERS)
def test_every_reader_reads_its_good_table(tmp_path, reader):
    make, write, read, _ = READERS[reader]
    header, rows = make()
    assert read(write(tmp_path / "t.csv", header, rows)) is not None


@pytest.mark.parametrize("reader, column, bad", CASES, ids=[f"{r}-{c}-{b}" for r, c, b in CASES])
def test_a_number_no_table_can_hold_is_refused_by_its_file_line_and_column(tmp_path, reader, column, bad):
    path = _write_bad(tmp_path, reader, column, BAD[bad])
    with pytest.raises(DataError) as exc:
        READERS[reader][2](path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert re.search(_where(reader, column), msg), msg
    assert "expected finite numbers" in msg or "of magnitude at most" in msg, msg


@pytest.mark.parametrize("reader", READERS)
def test_time_going_backwards_is_refused_by_its_line(tmp_path, reader):
    make, write, read, _ = READERS[reader]
    header, rows = make()
    j = header.index("time_s")
    rows[ROW][j] = repr(float(rows[ROW - 1][j]) - 1e-3)
    with pytest.raises(DataError) as exc:
        read(write(tmp_path / "t.csv", header, rows))
    where = f"sample {ROW + 1}" if reader == "log-mat" else f"line {ROW + 3}"
    assert re.search(rf"time must increase: {where} of .*t\.(csv|mat)'? has time_s = ", str(exc.value)), str(exc.value)


@pytest.mark.parametrize("reader", READERS)
def test_a_two_second_sample_period_is_refused(tmp_path, reader):
    make, write, read, _ = READERS[reader]
    header, rows = make()
    j = header.index("time_s")
    for k, r in enumerate(rows):  # every step 2 s (each ballbar direction its own clock)
        r[j] = repr(2.0 * (k % 41 if reader.startswith("ballbar") else k))
    with pytest.raises(DataError, match=r"has a sample period of 2\.0 s; expected one from 1e-06 s to 1 s"):
        read(write(tmp_path / "t.csv", header, rows))


@pytest.mark.parametrize("column, value, pattern", [
    ("radial_um", "-60000", r"line 8 of .*, column 'radial_um' is -60000 um; expected a radial deviation of "
                            r"magnitude at most 50000 um \(the bar's length\)"),
    ("radial_um", "5e6", r"column 'radial_um' is 5e\+06 um; expected a radial deviation"),
    ("angle_deg", "1e6", r"column 'angle_deg' is 1e\+06 deg; expected an? angle of magnitude at most 100000 deg"),
])
def test_a_ballbar_deviation_beyond_the_bar_is_refused(tmp_path, column, value, pattern):
    path = _write_bad(tmp_path, "ballbar-radial", column, value)
    with pytest.raises(DataError, match=pattern):
        read_trace_csv(path, radius_m=R_M)


@pytest.mark.parametrize("x_mm, pattern", [
    ("5000", r"column 'x_mm' is 5000 mm; expected a position of magnitude at most 100 mm"),  # 5 m on a 50 mm bar
    ("99", r"line 8 of .*, columns 'x_mm', 'y_mm' \(the radial deviation they give\) is 55124\.1 um; expected a "
           r"radial deviation of magnitude at most 50000 um"),  # within reach, but 55 mm off the bar's length
])
def test_positions_that_give_a_deviation_beyond_the_bar_are_refused(tmp_path, x_mm, pattern):
    path = _write_bad(tmp_path, "ballbar-xy", "x_mm", x_mm)
    with pytest.raises(DataError, match=pattern):
        read_trace_csv(path, radius_m=R_M)


@pytest.mark.parametrize("column, value, pattern", [
    ("x_mm", "20000", r"column 'x_mm' is 20000 mm; expected a position of magnitude at most 10000 mm \(10 m"),
    ("u_x_V", "1001", r"column 'u_x_v' is 1001 V; expected a command of magnitude at most 1000 V"),
    ("time_s", "2e10", r"column 'time_s' is 2e\+10 s; expected a time stamp of magnitude at most 1e\+10 s"),
])
def test_a_log_beyond_its_bounds_says_the_bound(tmp_path, column, value, pattern):
    with pytest.raises(DataError, match=pattern):
        read_log(_write_bad(tmp_path, "log-csv", column, value))


def test_values_at_the_bounds_are_read(tmp_path):
    header, rows = _log_rows()
    rows[ROW][header.index("x_mm")] = "-9999"
    rows[ROW][header.index("u_x_V")] = "1000"
    log = read_log(_csv(tmp_path / "t.csv", header, rows))
    assert log.xy_m[ROW, 0] == pytest.approx(-9.999)
    assert log.u_v[ROW, 0] == 1000.0


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    header, rows = _log_rows(40)
    rows[ROW][header.index("x_mm")] = "1e300"
    _csv(tmp_path / "huge.csv", header, rows)
    header, rows = _identify_rows(False, 700)
    rows[ROW][header.index("theta_y_rad")] = "1e300"
    _csv(tmp_path / "huge_data.csv", header, rows)
    _write_bad(tmp_path, "ballbar-radial", "radial_um", "5e6").rename(tmp_path / "huge_trace.csv")
    return tmp_path


@pytest.mark.parametrize("argv, pattern", [
    (["compare", "--log", "huge.csv", "--controller", "servo-designed"], r"line 8 of log 'huge\.csv', column 'x_mm'"),
    (["calibrate", "--log", "huge.csv", "--controller", "servo-designed", "--free", "x.coulomb_n", "--out", "c.toml"],
     r"line 8 of log 'huge\.csv', column 'x_mm' is 1e\+300 mm"),
    (["identify", "--log", "huge.csv", "--axis", "x"], r"line 8 of log 'huge\.csv', column 'x_mm'"),
    (["run", "--reference", "huge.csv", "--controller", "servo-designed"], r"line 8 of log 'huge\.csv', column 'x_mm'"),
    (["identify", "--data", "huge_data.csv"], r"line 8 of data file 'huge_data\.csv', column 'theta_y_rad' is 1e\+300"),
    (["ballbar", "--data", "huge_trace.csv", "--radius-mm", "50"],
     r"line 8 of ballbar trace 'huge_trace\.csv', column 'radial_um' is 5e\+06 um; expected a radial deviation"),
], ids=["compare", "calibrate", "identify-log", "run-reference", "identify-data", "ballbar-data"])
def test_every_command_refuses_an_absurd_table_in_one_line_and_writes_nothing(run_cli, folder, argv, pattern):
    before = sorted(p.name for p in folder.iterdir())
    code, out, err = run_cli(*argv)
    assert code == 2 and out == "", (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("twin: error: "), err
    assert re.search(pattern, lines[0]), lines[0]
    assert sorted(p.name for p in folder.iterdir()) == before
