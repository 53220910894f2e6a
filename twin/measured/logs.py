"""Closed-loop logs of a machine: read (CSV, MATLAB ``.mat``), written, and made from a twin run.

log = read_log("table_circle.csv")                       # time_s, x_ref_mm, y_ref_mm, x_mm, y_mm[, u_x_V, u_y_V]
log = read_log("capture.mat", columns={"time_s": "t", "x_ref_mm": "ref[0]", "y_ref_mm": "ref[1]",
                                       "x_mm": "pos[0]", "y_mm": "pos[1]"})
ref = read_reference("table_circle.csv", params)          # the log's reference as a twin.paths.Reference
log = MeasuredLog.from_trajectory(result.trajectory, params)  # the twin's run in the same form
write_log(log, "twin_circle.csv")

The CSV log (docs/measured-machine.md, section 3): ``#`` comment
lines, a header naming the columns (any order, case-insensitive, other
columns ignored), uniform sampling. ``time_s`` in s, positions in mm,
commands in V. A file with only ``time_s, x_ref_mm, y_ref_mm`` is a reference
file (``twin run --reference``); every log is one too. Inside, everything is
SI: time from 0 at the first row (the log's own first time stamp is kept as
:attr:`MeasuredLog.time_origin_s`, and windows and reported times are in the
log's own clock), positions in m.

A ``.mat`` capture (MATLAB, dSPACE ControlDesk exports) is read with
``scipy.io.loadmat``; the column map names, for each column of the contract,
a variable of the file, ``"var"`` (a vector, ``N x 1`` or ``1 x N``) or
``"var[j]"`` (signal ``j``, 0-based, of a matrix: its column when the samples
run down the rows, ``N x k``, its row when they run along, ``k x N``; the
longer dimension is the samples'). Without a map the variables must carry
the contract's names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from twin.errors import FLAG, PATH, DataError, Kind, accepts, arg, optional
from twin.io import (
    COMMAND_V,
    POSITION_MM,
    TIME_S,
    atomic_path,
    check_output_path,
    check_sample_period,
    check_values,
    read_csv,
    split_list,
)
from twin.measured.matfile import read_mat_columns
from twin.paths import logged_reference

__all__ = [
    "LOG_TIME", "LOG_REFERENCE", "LOG_MEASURED", "LOG_COMMANDS", "MIN_LOG_ROWS",
    "MeasuredLog", "read_log", "read_reference", "write_log",
]

LOG_TIME = "time_s"
LOG_REFERENCE = ("x_ref_mm", "y_ref_mm")
LOG_MEASURED = ("x_mm", "y_mm")
LOG_COMMANDS = ("u_x_v", "u_y_v")
MIN_LOG_ROWS = 10
"""Fewest rows of a log (or reference file)."""
LOG_QUANTITIES = {LOG_TIME: TIME_S, **{c: POSITION_MM for c in (*LOG_REFERENCE, *LOG_MEASURED)},
                  **{c: COMMAND_V for c in LOG_COMMANDS}}
"""What each column of a log may hold (:func:`twin.io.check_values`), whatever the file's format."""


def _readonly(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class MeasuredLog:
    """A closed-loop log, SI inside (time from the first row, positions in m, commands in V).

    Attributes
    ----------
    t_s : (N,) ndarray
        Time since the first row, s (uniform).
    ref_xy_m : (N, 2) ndarray
        The reference the machine followed, m.
    xy_m : (N, 2) ndarray or None
        The measured positions, m (None for a reference file).
    u_v : (N, 2) ndarray or None
        The logged commands, V, if the log has them.
    source : str
        The file (or what the log was made from).
    lines : (N,) ndarray of int
        Each row's line in the file (1-based), for messages.
    time_origin_s : float
        The log's own time stamp of its first row, s: its clock is ``t_s + time_origin_s``.
    axes : tuple of str
        The axes the log holds: ``("x", "y")``, or ``("x",)`` for a table of one axis (the Y columns
        of the arrays are then zeros, and nothing scores them).
    notes : tuple of str
        What the reader did to the time stamps (a repeated first one dropped, a clock's drift
        taken as the nominal period), one sentence each.
    """

    t_s: np.ndarray = field(repr=False)
    ref_xy_m: np.ndarray = field(repr=False)
    xy_m: np.ndarray | None = field(repr=False)
    u_v: np.ndarray | None = field(repr=False)
    source: str
    lines: np.ndarray = field(repr=False)
    time_origin_s: float = 0.0
    axes: tuple = ("x", "y")
    notes: tuple = ()

    def __post_init__(self) -> None:
        for name in ("t_s", "ref_xy_m", "xy_m", "u_v"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        lines = np.array(self.lines, dtype=int)
        lines.setflags(write=False)
        object.__setattr__(self, "lines", lines)

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def period_s(self) -> float:
        """The sampling period, s (median step)."""
        return float(np.median(np.diff(self.t_s)))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def clock_s(self) -> np.ndarray:
        """The log's own time stamps, s."""
        return self.t_s + self.time_origin_s

    @property
    def has_measured(self) -> bool:
        return self.xy_m is not None

    def reference(self, params, *, until_s: float | None = None, start_row: int = 0):
        """The logged reference on ``params``' servo grid, checked against its travel (:func:`twin.paths.logged_reference`).

        ``until_s`` (the log's own clock) ends it early and ``start_row`` starts it late (its time then
        counts from that row): a run that only needs part of the log.
        """
        n = self.n_samples
        if until_s is not None:
            n = int(np.searchsorted(self.clock_s, until_s, side="right"))
            n = min(max(n + 1, start_row + 2), self.n_samples)  # one row past the end, so the grid covers it
        travel = ((params.x.travel_min_m, params.x.travel_max_m), (params.y.travel_min_m, params.y.travel_max_m))
        k = slice(start_row, n)
        return logged_reference(self.t_s[k] - self.t_s[start_row], self.ref_xy_m[k], params.sim.servo_period_s,
                                travel_m=travel, source=self.source, lines=self.lines[k])

    def window_mask(self, window_s: tuple[float, float] | None, name: str = "window") -> np.ndarray:
        """Rows with ``t0 <= time_s < t1`` of the log's own clock (all rows for None); refused if fewer than MIN_LOG_ROWS.

        Half-open, so that windows ``a:b`` and ``b:c`` share no row.
        """
        if window_s is None:
            return np.ones(self.n_samples, dtype=bool)
        t0, t1 = (float(v) for v in window_s)
        c = self.clock_s
        if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
            raise DataError(f"the {name} must be T0:T1 with T0 < T1, in s of the log's time_s; got {t0!r}:{t1!r}")
        eps = 1e-6 * self.period_s  # a time stamp printed with rounding still counts as on the boundary
        mask = (c >= t0 - eps) & (c < t1 - eps)
        if np.count_nonzero(mask) < MIN_LOG_ROWS:
            raise DataError(f"the {name} {t0:g}:{t1:g} s holds {np.count_nonzero(mask)} rows of the log {self.source!r} "
                            f"(time_s {c[0]:g} to {c[-1]:g} s); expected at least {MIN_LOG_ROWS}")
        return mask

    @classmethod
    def from_trajectory(cls, trajectory, params, *, position: str = "feedback", source: str | None = None) -> "MeasuredLog":
        """A twin run as a log: its reference, its positions and commands.

        ``position = "feedback"`` logs what the controller read (the encoder or
        scale, quantised and noisy, at the nominal lead), as a machine's own
        log does; ``"tool"`` logs the tool position (an external sensor's view).
        """
        return cls(t_s=np.asarray(trajectory.t_s) - trajectory.t_s[0], ref_xy_m=trajectory.ref_xy_m,
                   xy_m=twin_positions(trajectory, params, position), u_v=trajectory.u_v,
                   source=source or f"twin run of {trajectory.controller}", lines=np.arange(trajectory.n_samples) + 1)


POSITIONS = ("feedback", "tool")
"""Which positions of the twin stand for a log's measured ones."""


def twin_positions(trajectory, params, position: str = "feedback") -> np.ndarray:
    """(N, 2) positions of a twin run, m: the feedback at the nominal lead (``"feedback"``) or the tool (``"tool"``)."""
    if position not in POSITIONS:
        raise DataError(f"position must be one of {', '.join(map(repr, POSITIONS))}; got {position!r}")
    if position == "tool":
        return np.array(trajectory.xy_m)
    if getattr(trajectory, "feedback_m", None) is not None:
        return np.array(trajectory.feedback_m)
    r = np.array([params.x.m_per_rad, params.y.m_per_rad])
    return np.asarray(trajectory.theta_meas_rad) * r


# ------------------------------------------------------------------ reading

GRID_SNAP = 1e-3
"""Sample times within this fraction of a period of a uniform grid are taken as its ticks (a logger's clock drift)."""


def _columns_wanted(measured: bool, have: set[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The columns a log must have and those it may: the Y columns all go when the log names none (one axis)."""
    two_axes = any(c in have for c in ("y_ref_mm", "y_mm", "u_y_v"))
    axes = ("x", "y") if two_axes else ("x",)
    required = (LOG_TIME, *(f"{a}_ref_mm" for a in axes), *((f"{a}_mm" for a in axes) if measured else ()))
    optional = tuple(c for c in (*LOG_MEASURED, *LOG_COMMANDS) if c not in required and c in have)
    return required, optional


def _nominal_period(t: np.ndarray) -> tuple[np.ndarray, str | None]:
    """Time stamps on their grid when every step is within :data:`GRID_SNAP` of a nominal period, and the note."""
    dt = np.diff(t)
    med = float(np.median(dt))
    if not (med > 0 and np.all(np.abs(dt - med) <= GRID_SNAP * med)):
        return t, None
    nominal = float(f"{med:.3g}")  # a logger's 99.99 us is the controller's 0.1 ms
    if abs(nominal - med) > GRID_SNAP * med:
        nominal = med
    grid = t[0] + np.arange(t.size) * nominal
    if np.max(np.abs(t - grid)) > 0.5 * nominal:  # drifted off that grid over the log: keep its own median
        nominal = med
        grid = t[0] + np.arange(t.size) * nominal
    return grid, (f"sample times within {GRID_SNAP:.1%} of a {nominal * 1e3:.6g} ms grid taken as its ticks "
                  f"(median step {med * 1e3:.6g} ms)")


def _build(values: dict[str, np.ndarray], lines: np.ndarray, name: str, source: str, measured: bool,
           where, time_column: str = LOG_TIME) -> MeasuredLog:
    """The log from its columns, each checked (:data:`LOG_QUANTITIES`, the sampling); ``where(line, column)``
    names a field in a message (``line 7 of log 'a.csv', column 'x_mm'``; a column None names the row)."""
    lines = np.asarray(lines)
    for c, v in values.items():
        check_values(v, LOG_QUANTITIES[c], lambda k, c=c: where(lines[k], c), error=DataError)
    t = values[LOG_TIME]
    notes = []
    if t.size > 2 and t[1] == t[0]:  # a capture's first two samples share t = 0: the first is dropped
        values = {c: v[1:] for c, v in values.items()}
        lines, t = lines[1:], values[LOG_TIME]
        notes.append(f"the repeated first time stamp ({t[0]:g} s) dropped")
    n = t.size
    if n < MIN_LOG_ROWS:
        raise DataError(f"{name} has {n} rows; expected at least {MIN_LOG_ROWS}")
    check_sample_period(t, lambda k: where(lines[k], None), name, error=DataError, column=time_column)
    t, note = _nominal_period(t)
    if note:
        notes.append(note)
    axes = ("x", "y") if "y_ref_mm" in values else ("x",)
    zeros = np.zeros(n)

    def pair(cols: tuple[str, str], scale: float) -> np.ndarray | None:
        if cols[0] not in values:
            return None
        return np.column_stack([values[c] if c in values else zeros for c in cols]) * scale

    ref, xy, u = pair(LOG_REFERENCE, 1e-3), pair(LOG_MEASURED, 1e-3), pair(LOG_COMMANDS, 1.0)
    if len(axes) == 2 and u is not None and "u_y_v" not in values:
        u = None  # one axis' command only: none (a half-logged command is no command to replay)
    if measured and xy is None:  # pragma: no cover - the column check refuses it first
        raise DataError(f"{name} has no measured positions {', '.join(LOG_MEASURED)}")
    return MeasuredLog(t_s=t - t[0], ref_xy_m=ref, xy_m=xy, u_v=u, source=source, lines=lines,
                       time_origin_s=float(t[0]), axes=axes, notes=tuple(notes))


def _read_csv(path: Path, columns: Mapping[str, str] | None, measured: bool) -> MeasuredLog:
    table = read_csv(path, what="log", expected="a CSV file", error=DataError)
    rename = {k.lower(): v.strip().lower() for k, v in (columns or {}).items()}
    have = {c for c in (LOG_TIME, *LOG_REFERENCE, *LOG_MEASURED, *LOG_COMMANDS) if table.has(rename.get(c, c))}
    required, optional = _columns_wanted(measured, have)
    table.require([rename.get(c, c) for c in required], f"the columns {', '.join(required)}"
                  f"{' and optionally ' + ', '.join(LOG_COMMANDS) if measured else ''}", error=DataError)
    values = {c: table.numbers(rename.get(c, c), error=DataError) for c in (*required, *optional)}

    def where(line, c):
        return f"line {line} of {table.name}" + ("" if c is None else f", column {rename.get(c, c)!r}")

    return _build(values, table.lines, table.name, str(path), measured, where, rename.get(LOG_TIME, LOG_TIME))


def _read_mat(path: Path, columns: Mapping[str, str] | None, measured: bool) -> MeasuredLog:
    every = (LOG_TIME, *LOG_REFERENCE, *LOG_MEASURED, *LOG_COMMANDS)
    values, lines = read_mat_columns(path, [LOG_TIME, "x_ref_mm", *(("x_mm",) if measured else ())], columns=columns,
                                     optional=[c for c in every if c not in (LOG_TIME, "x_ref_mm", "x_mm")]
                                     + ([] if measured else ["x_mm"]))
    required, _ = _columns_wanted(measured, set(values))
    for c in required:
        if c not in values:
            raise DataError(f"log {str(path)!r} has {', '.join(sorted(values))} but no {c}; expected it too (a log "
                            f"of two axes names both), or a column map ({arg('columns')} {c}=...)")
    name = f"log {str(path)!r}"

    def where(sample, c):
        return f"sample {sample} of {name}" + ("" if c is None else f", {c}")

    return _build(values, lines, name, str(path), measured, where)


@accepts(path=PATH, columns=optional(Kind("a mapping of log names to column names (str to str)",
                                           lambda v: isinstance(v, Mapping) and all(isinstance(k, str) and isinstance(c, str)
                                                                                    for k, c in v.items()))),
         measured=FLAG)
def read_log(path: str | Path, *, columns: Mapping[str, str] | None = None, measured: bool = True) -> MeasuredLog:
    """Read a closed-loop log (CSV, or ``.mat`` by its suffix) into a :class:`MeasuredLog`.

    log = read_log(path, columns=None, measured=True)

    Parameters
    ----------
    path : str or Path
    columns : mapping, optional
        For each column of the contract (``time_s``, ``x_ref_mm``, ...), the
        file's name for it (a CSV column, a ``.mat`` variable or ``var[j]``).
    measured : bool
        Require the measured positions ``x_mm, y_mm`` (False: a reference file).

    Raises
    ------
    DataError
        One sentence naming the file and the line or column: missing or
        duplicate columns (with the closest name), a value not a finite
        number, time not increasing or not uniform, fewer than
        :data:`MIN_LOG_ROWS` rows.
    """
    path = Path(path)
    if path.suffix.lower() == ".mat":
        return _read_mat(path, columns, measured)
    return _read_csv(path, columns, measured)


def read_reference(path: str | Path, params, *, columns: Mapping[str, str] | None = None):
    """The reference of a log or reference file on ``params``' servo grid (``twin run --reference``)."""
    return read_log(path, columns=columns, measured=False).reference(params)


def write_log(log: MeasuredLog, path: str | Path, *, comment: str | None = None, force: bool = False) -> Path:
    """Write ``log`` as a CSV in the contract's format (atomically; refused if it exists, unless ``force``).

    Positions in mm with 6 decimals (1 nm), commands in V with 6 decimals,
    time in s with 9; ``comment`` lines go first, each prefixed with ``#``.
    """

    out = check_output_path(path, force=force, what="log")
    cols = [LOG_TIME, *LOG_REFERENCE]
    blocks = [log.clock_s[:, None], log.ref_xy_m * 1e3]
    fmt = ["%.9f", "%.6f", "%.6f"]
    if log.xy_m is not None:
        cols += list(LOG_MEASURED)
        blocks.append(log.xy_m * 1e3)
        fmt += ["%.6f", "%.6f"]
    if log.u_v is not None:
        cols += ["u_x_V", "u_y_V"]
        blocks.append(log.u_v)
        fmt += ["%.6f", "%.6f"]
    header = "".join(f"# {ln}\n" for ln in (comment or "").splitlines()) + ",".join(cols)
    with atomic_path(out) as tmp:
        np.savetxt(tmp, np.hstack(blocks), fmt=fmt, delimiter=",", header=header, comments="")
    return out


def parse_columns(text: str | None) -> dict[str, str] | None:
    """A column map from ``time_s=t,x_mm=pos[0],...`` (the CLI's ``--columns``); None for None."""
    if text is None:
        return None
    out: dict[str, str] = {}
    known = (LOG_TIME, *LOG_REFERENCE, *LOG_MEASURED, *LOG_COMMANDS)
    for item in split_list(text, where=arg("columns"), error=DataError):
        key, sep, value = item.partition("=")
        key = key.strip().lower()
        if not sep or not value.strip():
            raise DataError(f"{arg('columns')} takes NAME=COLUMN pairs separated by commas; got {item!r}")
        if key not in known:
            raise DataError(f"{arg('columns')} names {key!r}; expected some of {', '.join(known)}")
        if key in out:
            raise DataError(f"{arg('columns')} maps {key} twice ({out[key]!r} and {value.strip()!r}); expected each "
                            f"once")
        out[key] = value.strip()
    return out
