"""Calibrate the twin to measured logs: a seeded global search, then least squares, on the tracking-error mismatch.

cal = calibrate(machine, [ctrl_p, ctrl_p], [p_step, p_ramp], ["x.equivalent_inertia_kg_m2", "x.coulomb_n",
                "x.motor_damping_n_m_s_per_rad"], validate_logs=[(ll_step, ctrl_ll)])
cal.parameters[0].value, cal.parameters[0].stderr, cal.unidentifiable
cal.logs[-1].validate.tracking_error_fit_percent    # XY, %: a log the calibration never saw
cal.write("calibrated.toml")

**The residual**, per log and scored axis, is the twin's tracking error minus
the measured one over the fit rows, divided by the spread of the measured
error (``||e - mean(e)||``): ``sum(r**2)`` is ``sum((1 - fit/100)**2)`` over
the logs' axes. Every log weighs alike, however long. One evaluation is one
closed-loop run per log, from a rest row before its fit rows to their end
(:mod:`twin.measured.cases`). The fit's runs read an ideal feedback (no noise,
:data:`FINE_COUNTS_PER_REV` counts per revolution): with the machine's own
quantisation the loop is a discontinuous function of the parameters and a
finite-difference Jacobian sees that jitter instead of the trend. The fits
reported are runs of the machine as stated, quantisation and noise included.
No shift of the measured data enters them: a delay is a parameter of the
twin (``command_delay_s``).

**The search** (docs/measured-machine.md): a global stage, SciPy's
differential evolution over the parameters' search ranges
(:mod:`twin.measured.parameters`), seeded, then a local polish, SciPy's
``least_squares`` (trust-region reflective) within the physical bounds, its
finite-difference Jacobian computed in parallel. Both run their closed loops
on ``workers`` processes.

**What the logs determine.** Standard errors come from the Jacobian at the
solution, ``cov = s^2 (J^T J)^-1`` with ``s^2 = sum(r^2)/(m - n)``, inflated
by ``sqrt((1 + rho)/(1 - rho))`` for the residuals' lag-1 autocorrelation
``rho`` (neighbouring samples of a tracking error are not independent). A
parameter is not identifiable when its relative standard error exceeds
:data:`MAX_RELATIVE_STDERR` or its estimate correlates beyond
:data:`CORRELATION_FLAG` with another's; it is named with those it trades
against. The Jacobian's condition number (columns scaled to unit length) is
reported too.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Callable, Sequence

import numpy as np

from twin.engine.executors import default_workers
from twin.errors import (
    CALLABLE,
    FLAG,
    SEED,
    TEXT,
    DataError,
    Kind,
    TwinError,
    accepts,
    arg,
    choice,
    instance,
    number,
    optional,
    sequence,
    whole,
)
from twin.loop.budget import check_sim_time
from twin.loop.results import XY
from twin.machine.machine import MACHINE, Machine
from twin.measured.calibration import (
    CalibratedParameter,
    Calibration,
    LogFit,
    WindowFit,
)
from twin.measured.cases import (
    TARGETS,
    LogCase,
    make_case,
    tracking_error,
)
from twin.measured.compare import tracking_error_fit
from twin.measured.controller_file import CONTROLLER, resolve_controller
from twin.measured.logs import MeasuredLog
from twin.measured.parameters import (
    free_parameters,
    profile_point,
    with_values,
)
from twin.measured.residuals import located_differences, mismatch_spectrum
from twin.measured.solver import (
    CORRELATION_FLAG,
    DIFF_STEP,
    FINE_COUNTS_PER_REV,
    GLOBAL_GENERATIONS,
    GLOBAL_POPSIZE,
    MAX_RELATIVE_STDERR,
    Objective,
    Runner,
    estimated_parameters,
    global_stage,
    local_stage,
    statistics,
)

__all__ = ["CORRELATION_FLAG", "MAX_RELATIVE_STDERR", "DIFF_STEP", "FINE_COUNTS_PER_REV", "calibrate",
           "free_parameters", "CalibratedParameter", "Calibration", "WindowFit"]


def _fit(params, case: LogCase, rows: np.ndarray, seed: int) -> tuple[XY, np.ndarray]:
    e = case.measured_error(rows)
    et = tracking_error(params, case, rows, seed=seed)
    fit = tracking_error_fit(e, et)
    if "y" not in case.axes:
        fit = XY(fit.x, None)
    return fit, et - e


def _log_fits(start, calibrated, cases, seed: int, role: str):
    """Per case: the fits of the stated start and the calibrated machine on its fit and validation rows."""
    out, mismatch = [], {}
    for c in cases:
        fits = {}
        for label, rows, window in (("fit", c.fit_rows, c.fit_window_s), ("validate", c.validate_rows, c.validate_window_s)):
            if not np.any(rows):
                fits[label] = None
                continue
            f0, _ = _fit(start, c, rows, seed)
            f1, mm = _fit(calibrated, c, rows, seed)
            fits[label] = WindowFit(window, f1, f0)
            if label == "fit":
                mismatch[c.log.source] = (c.log.clock_s[rows], c.log.ref_xy_m[rows], mm)
        places = {}
        if c.log.source in mismatch:
            t, ref, mm = mismatch[c.log.source]
            places = {ax: located_differences(t, ref, mm[:, i], c.log.period_s, i)
                      for i, ax in enumerate("xy") if ax in c.axes}
        out.append(LogFit(log=c.log.source, controller=c.name, role=role, fit=fits["fit"], validate=fits["validate"],
                          places=places))
    return out, mismatch


def _cases(machine, controller, log, fit_window_s, validate_window_s, validate_logs) -> tuple[list, list]:
    logs = list(log) if isinstance(log, (list, tuple)) else [log]
    ctrls = list(controller) if isinstance(controller, (list, tuple)) else [controller] * len(logs)
    ctrls = [resolve_controller(c, machine) for c in ctrls]
    if len(ctrls) != len(logs):
        raise TwinError(f"give one controller for every log, or one for all; got {len(ctrls)} for {len(logs)} logs")
    if not logs:
        raise TwinError("expected at least one log to calibrate on")
    for lg in logs:
        if not isinstance(lg, MeasuredLog):
            raise TwinError(f"log must be a MeasuredLog (twin.measured.read_log); got {type(lg).__name__}")
    p = machine.params
    fit = [make_case(lg, c, p, fit_window_s=fit_window_s, validate_window_s=validate_window_s)
           for lg, c in zip(logs, ctrls)]
    val = []
    for item in validate_logs:
        lg, c = item if isinstance(item, tuple) else (item, ctrls[0])
        c = resolve_controller(c, machine)
        case = make_case(lg, c, p, fit_window_s=None)
        val.append(dataclasses.replace(case, validate_rows=case.fit_rows, fit_rows=np.zeros_like(case.fit_rows),
                                       validate_window_s=None))
    for c in fit + val:
        c.controller.runtime(p)  # the servo period and the axes must suit the machine: its own refusal if not
    return fit, val


_LOG = instance(MeasuredLog, what="a MeasuredLog (twin.read_log(path) reads one)")
_LOG_PAIR = Kind("a pair (MeasuredLog, controller)", lambda v: isinstance(v, tuple) and len(v) == 2
                 and isinstance(v[0], MeasuredLog))
_WINDOW = optional(sequence(number(unit="s"), n=2, what="a window (T0, T1) in s"))


@accepts(machine=MACHINE, controller=CONTROLLER | sequence(CONTROLLER), log=_LOG | sequence(_LOG),
         free=sequence(TEXT, nonempty=False, what="a sequence of parameter keys such as ('x.coulomb_n',)"),
         fit_window_s=_WINDOW, validate_window_s=_WINDOW, validate_logs=sequence(_LOG | _LOG_PAIR, nonempty=False),
         global_search=FLAG, seed=SEED, workers=optional(whole(1)), max_evaluations=whole(2, 100000),
         progress=optional(CALLABLE), target=choice(*TARGETS))
def calibrate(machine: Machine, controller, log, free: Sequence[str], *, fit_window_s=None, validate_window_s=None,
              validate_logs: Sequence = (), global_search: bool = True, seed: int = 0, workers: int | None = None,
              max_evaluations: int = 2000, progress: Callable[[str], None] | None = None,
              target: str = "tracking", max_sim_hours: float | None = None) -> Calibration:
    """Calibrate the ``free`` parameters of ``machine`` to ``log`` (one or several) run by ``controller`` (module notes).

    cal = calibrate(machine, controller, log, free, fit_window_s=None, validate_window_s=None, validate_logs=())

    Parameters
    ----------
    machine : twin.Machine
        The starting machine (its values are the start; zero where zero is physical).
    controller : ControllerFile, twin.loop.registry.Controller, str, or a sequence (one per log)
    log : MeasuredLog or sequence of MeasuredLog
        With measured positions; every one is fitted (one machine for all).
    free : sequence of str
        Keys ``SECTION.KEY`` (:func:`twin.measured.parameters.free_parameters`).
    fit_window_s, validate_window_s : (float, float), optional
        Spans of each log's own clock, s: the fit (default the whole log) and a
        validation the fit never sees (default none).
    validate_logs : sequence of MeasuredLog or (MeasuredLog, controller)
        Logs the calibration never sees, run with the calibrated machine.
    global_search : bool
        Run the seeded global stage before the local polish.
    seed : int
        The global stage's seed and the twin's encoder-noise seed.
    workers : int, optional
        Processes for the closed loops (default: the machine's cores, as sweeps use).
    max_evaluations : int
        Most closed-loop evaluations of the local stage.
    progress : callable, optional
        ``progress(sentence)`` as the search goes.
    target : {"tracking", "replay", "both"}
        What is fitted: the closed loop's tracking error (the logs' own
        controllers on their references), the twin driven open loop by each
        log's command with its speed against the log's (logs that carry the
        command), or both. Every reported fit is the closed loop's tracking-error fit.
    max_sim_hours : float, optional
        The cap on the calibration's simulated time, h, checked before any run
        against the most runs the search may make (:func:`twin.loop.budget.check_sim_time`).
    """
    t0 = time.perf_counter()
    if not (isinstance(max_evaluations, int) and not isinstance(max_evaluations, bool) and 2 <= max_evaluations <= 100000):
        raise TwinError(f"max_evaluations must be a whole number from 2 to 100000; got {max_evaluations!r}")
    if target not in TARGETS:
        raise TwinError(f"{arg('target')} must be one of {', '.join(TARGETS)}; got {target!r}")
    fit_cases, val_cases = _cases(machine, controller, log, fit_window_s, validate_window_s, validate_logs)
    if target != "tracking":
        for c in fit_cases:
            if c.log.u_v is None:
                raise DataError(f"log {c.log.source!r} has no command (u_x_V); {arg('target')} {target} replays the "
                                f"logged command: expected logs that carry it, or {arg('target')} tracking")
    fps = free_parameters(free, machine.params)
    profile = [fp for fp in fps if profile_point(fp.key)]
    if profile:
        check_profile_coverage(profile, fit_cases)
        if not val_cases and not any(c.validate_rows.any() for c in fit_cases):
            raise TwinError(f"{arg('free')} names friction-profile points, which are kept only where they improve a fit "
                            f"on data the calibration did not see; give {arg('validate_window_s', '--validate-window')}"
                            f" or {arg('validate_logs', '--validate-log')}")
    _check_time(fps, fit_cases, val_cases, global_search, max_evaluations, 2 if profile else 1, max_sim_hours)
    run = functools.partial(_calibrate_once, machine, fit_cases, val_cases, seed=seed, workers=workers,
                            global_search=global_search, max_evaluations=max_evaluations, progress=progress,
                            target=target)
    cal = run(fps)
    if profile:
        if progress:
            progress("friction profile: calibrating again without it, to judge it on the data the calibration "
                     "did not see")
        rest = [fp for fp in fps if fp not in profile]
        without = run(rest) if rest else None
        cal = _judge_profile(cal, without, machine, fit_cases, val_cases, seed, profile)
    return dataclasses.replace(cal, wall_s=time.perf_counter() - t0)


def _check_time(fps, fit_cases, val_cases, global_search: bool, max_evaluations: int, times: int,
                max_sim_hours) -> None:
    """The most simulated time the search may take: every evaluation runs every fitted log whole."""
    n = len(fps)
    each = sum(c.log.duration_s for c in fit_cases)
    runs = (max(GLOBAL_POPSIZE * n, 5) * (GLOBAL_GENERATIONS + 1) if global_search else 0) + max_evaluations + n + 2
    total = times * (runs * each + sum(c.log.duration_s for c in val_cases))
    check_sim_time(total, f"at most {runs * times} evaluations × {len(fit_cases)} log{'s' if len(fit_cases) != 1 else ''}"
                   f" of {each:.3g} s in all", max_sim_hours=max_sim_hours)


def _calibrate_once(machine, fit_cases, val_cases, fps, *, seed, workers, global_search, max_evaluations,
                    progress, target) -> Calibration:
    """One calibration of ``fps`` on the fit cases: the global stage, the local polish, statistics and fits."""
    objective = Objective(machine.params, fps, fit_cases, seed, target)
    z0 = np.array([fp.to_z(fp.start) if not (fp.log and fp.start <= 0) else 0.0 for fp in fps])
    runner = Runner(objective, workers if workers is not None else default_workers())
    stages = []
    try:
        if global_search:
            z0, c = global_stage(runner, fps, z0, seed, progress)
            stages.append(("global", c, runner.count))
        sol, J = local_stage(runner, fps, z0, max(2, max_evaluations // (len(fps) + 1)), progress)
        stages.append(("local", float(sol.cost), runner.count))
    finally:
        runner.close()
    sizes = [len(ax) * e.shape[0] for _, _, ax, e, _ in objective.blocks]
    values, stderr, corr, cond, inflation = statistics(fps, sol, J, sizes)
    cps = estimated_parameters(fps, values, stderr, corr)
    calibrated = with_values(machine.params, fps, values)
    fits, mismatch = _log_fits(machine.params, calibrated, fit_cases, seed, "fit")
    vfits, _ = _log_fits(machine.params, calibrated, val_cases, seed, "validate")
    spectrum = _spectrum(fit_cases, mismatch)
    return Calibration(parameters=cps, correlation=corr, condition_number=cond, logs=tuple(fits + vfits),
                       spectrum=spectrum, params=calibrated, evaluations=runner.count, wall_s=0.0,
                       stages=tuple(stages), cost=float(sol.cost), status=str(sol.message), stderr_inflation=inflation,
                       warnings=_warnings(cps), source=machine.source, mismatch=mismatch, target=target)


def check_profile_coverage(profile, fit_cases) -> None:
    """Refuse a friction-profile point the fitted logs do not reach: it would be extrapolated, not measured.

    A point counts as reached when the measured positions the fit sees come
    within half the spacing to its nearest neighbour.
    """
    for fp in profile:
        ax, i = profile_point(fp.key)
        k = "xy".index(ax)
        seen = [c.log.xy_m[c.fit_rows, k] for c in fit_cases if ax in c.axes and c.fit_rows.any()]
        if not seen:
            raise TwinError(f"{fp.key}: no fitted log moves {ax.upper()}; a profile point needs a log that reaches it")
        lo, hi = min(float(v.min()) for v in seen), max(float(v.max()) for v in seen)
        positions = np.asarray(fp.positions_m)
        gaps = np.abs(np.delete(positions, i) - positions[i])
        half = 0.5 * float(gaps.min()) if gaps.size else 0.0
        if not lo - half <= positions[i] <= hi + half:
            raise TwinError(f"{fp.key} sits at {positions[i] * 1e3:g} mm, but the fitted logs move {ax.upper()} only "
                            f"over {lo * 1e3:.1f} to {hi * 1e3:.1f} mm: a profile point is refused where the logs do "
                            f"not reach (it would be extrapolated); drop it, or add a log that covers it")


def _validation_fit(cal: Calibration | None, machine, fit_cases, val_cases, seed) -> float:
    """The mean tracking-error fit, % (over axes and logs), on the data no calibration saw; the starting
    machine's when ``cal`` is None."""
    if cal is None:
        fits, _ = _log_fits(machine.params, machine.params, fit_cases, seed, "fit")
        vfits, _ = _log_fits(machine.params, machine.params, val_cases, seed, "validate")
        logs = fits + vfits
    else:
        logs = cal.logs
    vals = [v for lf in logs if lf.validate is not None for v in lf.validate.tracking_error_fit_percent
            if v is not None]
    return float(np.mean(vals)) if vals else float("nan")


def _judge_profile(with_profile: Calibration, without: Calibration | None, machine, fit_cases, val_cases, seed,
                   profile) -> Calibration:
    """Keep the friction profile only if it improves the fit on unseen data; say which was kept and why."""
    v_with = _validation_fit(with_profile, machine, fit_cases, val_cases, seed)
    v_without = _validation_fit(without, machine, fit_cases, val_cases, seed)
    kept = bool(v_with > v_without)
    check = {"points": [fp.key for fp in profile], "kept": kept, "validation_fit_percent_with": v_with,
             "validation_fit_percent_without": v_without}
    sentence = (f"friction profile {'kept' if kept else 'dropped'}: on the data the calibration did not see it "
                f"scores {v_with:.2f} % against {v_without:.2f} % without it (mean tracking-error fit)")
    if kept:
        chosen = with_profile
    elif without is None:  # only profile points were free: dropped means the starting machine
        chosen = dataclasses.replace(with_profile, params=machine.params)
    else:
        chosen = without
    evaluations = with_profile.evaluations + (without.evaluations if without is not None else 0)
    return dataclasses.replace(chosen, profile_check=check, warnings=chosen.warnings + (sentence,),
                               evaluations=evaluations)


def _spectrum(cases, mismatch) -> dict:
    """Per axis, the spectrum of the mismatch on the first log that scores it."""
    out = {}
    for i, ax in enumerate("xy"):
        for c in cases:
            if ax in c.axes and c.log.source in mismatch:
                out[ax] = mismatch_spectrum(mismatch[c.log.source][2][:, i], c.log.period_s)
                break
    return out


def _warnings(cps) -> tuple[str, ...]:
    out = []
    for p in cps:
        if p.at_bound:
            out.append(f"{p.key} ended on its bound {p.value:g}: the logs push it beyond what physics allows, "
                       f"or another parameter is missing from the free parameters")
        if not p.identifiable:
            why = (f"it trades against {', '.join(p.trades_with)}" if p.trades_with else
                   f"its standard error is {p.stderr:.3g} against a value of {p.value:.4g}")
            out.append(f"{p.key} is not identifiable from these logs ({why}): fix it at a datasheet value, or add a log "
                       f"that moves it (another speed, another controller)")
    return tuple(out)

