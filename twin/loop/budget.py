"""The cap on a command's total simulated machine time: one estimate, one check, for every command that simulates.

check_sim_time(n_feeds * per_feed_s, how_many(n_feeds, "feeds", per_feed_s), max_sim_hours=None)

Each closed-loop run is capped on its own (:data:`twin.paths.spec.MAX_PATH_S`);
a job of many runs — a ballbar test of 2,000 feeds, a sweep, a study, a
tuning, a calibration — could still multiply out to days. Before the first
run, every command sums the simulated seconds of all the runs it will make
and refuses a total beyond :data:`DEFAULT_MAX_SIM_HOURS` unless the caller
raises the cap (``max_sim_hours=`` in the API, ``--max-sim-hours`` on the
command line), saying the estimate and how it multiplies out.
"""

from __future__ import annotations

import math

from twin.errors import TwinError, arg
from twin.io import brief

DEFAULT_MAX_SIM_HOURS = 2.0
"""Most simulated machine time one command runs unless told otherwise, h (about 15 min of work at 10x real time)."""


def max_sim_seconds(max_sim_hours: float | None = None) -> float:
    """The cap in seconds: ``max_sim_hours`` (a positive finite number of hours) or the default."""
    if max_sim_hours is None:
        return DEFAULT_MAX_SIM_HOURS * 3600.0
    if isinstance(max_sim_hours, bool) or not isinstance(max_sim_hours, (int, float)) \
            or not math.isfinite(max_sim_hours) or max_sim_hours <= 0:
        raise TwinError(f"{arg('max_sim_hours')} must be a positive finite number of hours; got {brief(max_sim_hours)}")
    return float(max_sim_hours) * 3600.0


def how_many(count: int, noun: str, each_s: float | None = None) -> str:
    """``how_many(2000, "feed", 37.7)`` is ``"2000 feeds × 37.7 s"``: one factor of an estimate's breakdown."""
    return f"{count} {noun}{'s' if count != 1 else ''}" + ("" if each_s is None else f" × {each_s:.3g} s")


def check_sim_time(total_s: float, how: str, *, max_sim_hours: float | None = None) -> float:
    """Refuse a job whose runs simulate more than the cap in total; return ``total_s``.

    Parameters
    ----------
    total_s : float
        The sum over every run of its simulated time, s.
    how : str
        How it multiplies out, e.g. ``"2000 feeds × 2 directions × 37.7 s"``.
    max_sim_hours : float, optional
        The cap, h (default :data:`DEFAULT_MAX_SIM_HOURS`).

    Raises
    ------
    TwinError
        Beyond the cap, naming the estimate, the cap and the value that lets it run.
    """
    cap_s = max_sim_seconds(max_sim_hours)
    if total_s > cap_s:
        need_text = _round_up(total_s / 3600.0)
        shown = _hours(total_s)
        if shown == f"{cap_s / 3600.0:g} h":  # just beyond the cap: enough digits to tell them apart
            shown = f"{total_s / 3600.0:.6g} h"
        raise TwinError(f"this run would simulate {shown} of machine time ({how}); the cap is "
                        f"{cap_s / 3600.0:g} h, pass {arg(f'max_sim_hours={need_text}', f'--max-sim-hours {need_text}')} "
                        f"to run it anyway")
    return total_s


def _round_up(hours: float) -> str:
    """``hours`` rounded up to two significant digits (66.53 -> "67", 0.218 -> "0.22"): a cap that lets it pass."""
    scale = 10.0 ** (1 - math.floor(math.log10(hours)))
    return f"{math.ceil(hours * scale - 1e-9) / scale:g}"


def _hours(seconds: float) -> str:
    return f"{seconds / 3600.0:.3g} h" if seconds >= 360.0 else f"{seconds:.3g} s"
