"""The data files of identification: CSV logs of a machine.

:func:`read_csv` reads a logged record (a real machine's or the twin's) into
an :class:`Experiment`, refusing a bad file in one sentence that names the
line and column; :func:`write_csv` writes one in the same format. The CSV
columns are described in ``docs/identification.md``. The model file that
``twin identify --out`` writes is read by :func:`twin.machine.model_file.load_model_file`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from twin.errors import DataError
from twin.identification.estimation import MIN_SAMPLES
from twin.identification.excitation import Experiment
from twin.io import COMMAND_V, MOTOR_ANGLE_RAD, TIME_S, Quantity, write_text_atomic
from twin.io import read_csv as read_csv_table

# CSV columns (docs/identification.md).
CSV_TIME = "time_s"
CSV_INPUTS = ("u_x_v", "u_y_v")
CSV_ANGLES_RAD = ("theta_x_rad", "theta_y_rad")
CSV_ANGLES_COUNTS = ("theta_x_counts", "theta_y_counts")


def _counts_pair(counts_per_rev) -> tuple[int, int] | None:
    if counts_per_rev is None:
        return None
    vals = [counts_per_rev, counts_per_rev] if np.isscalar(counts_per_rev) else list(counts_per_rev)
    if len(vals) != 2:
        raise DataError(f"counts per rev must be one number or one per axis (x, y); got {counts_per_rev!r}")
    out = []
    for c in vals:
        if isinstance(c, bool) or not float(c).is_integer() or not 1 <= float(c) <= 2**31:
            raise DataError(f"counts per rev must be a positive whole number; got {c!r}")
        out.append(int(c))
    return (out[0], out[1])


def read_csv(path: str | Path, counts_per_rev: int | Sequence[int] | None = None) -> Experiment:
    """Read a logged record of a real machine (or of the twin) from CSV.

    exp = read_csv("log.csv")
    exp = read_csv("log.csv", counts_per_rev=4000)

    Parameters
    ----------
    path : str or Path
        The CSV file: a header naming the columns (any order, any case; other
        columns ignored; ``#`` lines are comments), then ``time_s`` (s),
        ``u_x_v``, ``u_y_v`` (V) and ``theta_x_rad``, ``theta_y_rad`` (rad) or
        ``theta_x_counts``, ``theta_y_counts`` (``docs/identification.md`` § 7).
    counts_per_rev : int or (int, int), optional
        Encoder counts per motor revolution (one for both axes, or x and y);
        needed for angles in counts, optional for angles in rad (it then sets
        the speed dead band of the friction regressor).

    Returns
    -------
    Experiment

    Raises
    ------
    DataError
        One sentence naming the file and, where it applies, the line and
        column: the file missing or unreadable; a column missing or misspelt
        (with the closest name found); both angle units or duplicate columns;
        counts without ``counts_per_rev``; a value not a number, NaN or
        infinite; time not increasing or not uniform; fewer than
        ``MIN_SAMPLES`` rows; an input column constant.
    """
    cpr = _counts_pair(counts_per_rev)
    table = read_csv_table(path, what="data file", expected="a CSV file", error=DataError)
    name = table.name
    has_rad = [table.has(c) for c in CSV_ANGLES_RAD]
    has_counts = [table.has(c) for c in CSV_ANGLES_COUNTS]
    if any(has_rad) and any(has_counts):
        raise DataError(f"{name} has angles both in rad and in counts; expected either {', '.join(CSV_ANGLES_RAD)} "
                        f"or {', '.join(CSV_ANGLES_COUNTS)}")
    angles = CSV_ANGLES_COUNTS if any(has_counts) else CSV_ANGLES_RAD
    wanted = (CSV_TIME, *CSV_INPUTS, *angles)
    table.require(wanted, f"the columns {', '.join(wanted[:3])} and {', '.join(CSV_ANGLES_RAD)} (rad) or "
                  f"{', '.join(CSV_ANGLES_COUNTS)} (counts)", error=DataError)
    if angles is CSV_ANGLES_COUNTS and cpr is None:
        raise DataError(f"{name} gives the angles in encoder counts; expected the counts per rev (--counts-per-rev, "
                        f"or counts_per_rev=) to convert them to rad")
    quantities = [TIME_S, COMMAND_V, COMMAND_V]
    if angles is CSV_ANGLES_COUNTS:  # the motor angle's bound in each axis' counts
        quantities += [Quantity("motor angle", "counts", MOTOR_ANGLE_RAD.bound * c / (2.0 * math.pi), MOTOR_ANGLE_RAD.why)
                       for c in cpr]
    else:
        quantities += [MOTOR_ANGLE_RAD, MOTOR_ANGLE_RAD]
    values = (np.column_stack([table.values(c, q, error=DataError) for c, q in zip(wanted, quantities)])
              if table.rows else np.empty((0, 5)))
    n = values.shape[0]
    if n < MIN_SAMPLES:
        raise DataError(f"{name} has {n} rows; at least {MIN_SAMPLES} samples are needed to identify the model")
    t = values[:, 0]
    table.sample_period(t, error=DataError)
    for j, c in enumerate(CSV_INPUTS):
        if np.ptp(values[:-1, 1 + j]) == 0.0:
            raise DataError(f"column {c!r} of {name} is constant ({float(values[0, 1 + j])!r} V); expected both "
                            f"inputs excited to identify the coupled model")
    theta = values[:, 3:5].copy()
    if angles is CSV_ANGLES_COUNTS:
        theta *= 2.0 * math.pi / np.asarray(cpr, float)
    return Experiment(t_s=t - t[0], u_v=values[:, 1:3].copy(), theta_rad=theta, counts_per_rev=cpr,
                      meta={"source": str(path), "angle_unit": "counts" if angles is CSV_ANGLES_COUNTS else "rad",
                            "n_rows": n})


def write_csv(
    experiment: Experiment, path: str | Path, *, counts: bool = False, digits: int | None = None, comment: str | None = None
) -> Path:
    """Write a record in the format :func:`read_csv` reads (atomically).

    Parameters
    ----------
    experiment : Experiment
    path : str or Path
    counts : bool
        Angles as whole encoder counts (``theta_*_counts``; needs
        ``experiment.counts_per_rev``) instead of rad.
    digits : int, optional
        Significant digits of the commands (and angles in rad); default: all
        (the values read back exactly).
    comment : str, optional
        Text written first as ``#`` comment lines (provenance).

    Returns
    -------
    Path
    """

    if counts and experiment.counts_per_rev is None:
        raise DataError("writing angles in counts needs the record's counts_per_rev; expected it set")

    def num(v: float) -> str:
        return repr(v) if digits is None else f"{v:.{digits}g}"

    angles = CSV_ANGLES_COUNTS if counts else CSV_ANGLES_RAD
    lines = [f"# {c}".rstrip() for c in comment.splitlines()] if comment else []
    lines.append(",".join((CSV_TIME, *CSV_INPUTS, *angles)))
    t = experiment.t_s.tolist()
    u = experiment.u_v.tolist()
    if counts:
        cpr = np.asarray(experiment.counts_per_rev, float)
        th = np.rint(experiment.theta_rad * cpr / (2.0 * math.pi)).astype(np.int64).tolist()
        for tk, uk, ck in zip(t, u, th):
            lines.append(f"{tk!r},{num(uk[0])},{num(uk[1])},{ck[0]},{ck[1]}")
    else:
        th = experiment.theta_rad.tolist()
        for tk, uk, ak in zip(t, u, th):
            lines.append(f"{tk!r},{num(uk[0])},{num(uk[1])},{num(ak[0])},{num(ak[1])}")
    return write_text_atomic(path, "\n".join(lines) + "\n")
