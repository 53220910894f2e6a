"""The fit of a run against the three references of the interpretations: planned, ideal, aligned.

f = reference_fits(path, xy_actual, "aligned")      # (delay_s, (fit_x, fit_y))
d, (fx, fy) = best_delay(path, xy_actual)

``planned`` is the controller's own demand (DPOS); ``ideal`` the programmed
shape at constant feed from the move's start; ``aligned`` the ideal one
delayed by the one time shift that maximises *that run's* fit. The shift is
fitted per run on the run's own result, never on the paper's numbers; but a
fit against it has seen the carriage before it is scored (a shift absorbs
any common lag), which is why the held-out check counts it as a knob of the
reading.
"""

from __future__ import annotations

import math

import numpy as np

from twin.metrics import fit_percent
from twin.paths import Reference
from twin.paths.trio import ideal_reference, point_at

MAX_DELAY_S = 1.0
"""Largest time shift the ``aligned`` reference searches, s (either way)."""


def _fits(ref_xy: np.ndarray, xy: np.ndarray) -> tuple[float, float]:
    f = fit_percent(ref_xy, xy)
    return float(f[0]), float(f[1])


def _delay_fits(path: Reference, xy: np.ndarray, feed_m_s: float, delays_s: np.ndarray) -> np.ndarray:
    """(D, 2) fit % of a run against the constant-feed reference at each delay (NaN where it is constant).

    Delays on the servo grid of a path sampled on it (the search's) are shifts of one reference: it is
    computed once over the shifted span, and every delay's sums come from running sums and one FFT
    cross-correlation (:func:`_shifted_fits`); other delays, one reference each (:func:`_direct_fits`).
    """
    shifts = _grid_shifts(path, delays_s)
    if shifts is None:
        return _direct_fits(path, xy, feed_m_s, delays_s)
    return _shifted_fits(path, xy, feed_m_s, shifts)


def _perimeter(path: Reference) -> float:
    return 2.0 * math.pi * float(path.radius_m) if path.kind == "circle" else 4.0 * float(path.size_m)


def _grid_shifts(path: Reference, delays_s: np.ndarray) -> np.ndarray | None:
    """The delays in servo periods when the path is sampled on the servo grid and every delay is on it."""
    T, n = float(path.servo_period_s), path.n_samples
    j = np.rint(np.asarray(delays_s, dtype=float) / T)
    on_grid = np.abs(path.t_s - (path.t_s[0] + T * np.arange(n))).max(initial=0.0) <= 1e-9 * T
    if n < 2 or not on_grid or np.abs(delays_s - j * T).max(initial=0.0) > 1e-9 * T:
        return None
    return j.astype(np.int64)


def _shifted_fits(path: Reference, xy: np.ndarray, feed_m_s: float, shifts: np.ndarray) -> np.ndarray:
    """:func:`_direct_fits` for delays of ``shifts`` servo periods, from one reference over their span.

    The reference delayed by ``j`` periods is ``E[k - j + j_max]`` of the one ``E`` computed from
    ``j_max`` periods before the first sample to ``-j_min`` after the last. Per axis,
    ``|ref - xy|^2 = sum ref^2 - 2 sum ref xy + sum xy^2`` and ``|ref - mean|^2 = sum ref^2 - (sum ref)^2 / n``:
    window sums of ``E`` and ``E^2`` by running sums, ``sum ref xy`` for every shift by one FFT
    cross-correlation (both taken about the path's start, to keep the sums small). A reference constant
    over a window (at rest, or an axis a square's side does not move) is found exactly, by counting
    changes of ``E``, and gets NaN, as the direct computation's zero spread does.
    """
    total, n, T = _perimeter(path), path.n_samples, float(path.servo_period_s)
    j_min, j_max = int(shifts.min()), int(shifts.max())
    m = np.arange(n + j_max - j_min)
    s = np.clip(feed_m_s * (path.t_s[0] + (m - j_max) * T - path.move_start_s), 0.0, total)
    E = point_at(path, s)[0]
    E[(s <= 0.0) | (s >= total)] = path.start_xy_m  # as ideal_reference: exactly at rest on the start
    changes = np.concatenate([np.zeros((1, 2), dtype=np.int64), np.cumsum(E[1:] != E[:-1], axis=0)])
    E = E - path.start_xy_m
    X = np.asarray(xy, dtype=float) - path.start_xy_m
    lo = j_max - shifts  # each window: E[lo : lo + n]
    c1 = np.concatenate([np.zeros((1, 2)), np.cumsum(E, axis=0)])
    c2 = np.concatenate([np.zeros((1, 2)), np.cumsum(E * E, axis=0)])
    s1, s2 = c1[lo + n] - c1[lo], c2[lo + n] - c2[lo]
    size = 1 << int(E.shape[0] + n).bit_length()
    cross = np.fft.irfft(np.fft.rfft(E, size, axis=0) * np.conj(np.fft.rfft(X, size, axis=0)), size, axis=0)[lo]
    num = np.sqrt(np.maximum(s2 - 2.0 * cross + np.sum(X * X, axis=0), 0.0))
    den = np.sqrt(np.maximum(s2 - s1 * s1 / n, 0.0))
    constant = (changes[lo + n - 1] - changes[lo]) == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(constant | (den <= 0.0), np.nan, 100.0 * (1.0 - num / den))


def _direct_fits(path: Reference, xy: np.ndarray, feed_m_s: float, delays_s: np.ndarray) -> np.ndarray:
    """:func:`_delay_fits` with one constant-feed reference computed per delay."""
    total = _perimeter(path)
    n = path.n_samples
    out = np.empty((delays_s.size, 2))
    for i in range(0, delays_s.size, 32):  # chunks bound the memory to 32 references at once
        d = delays_s[i : i + 32]
        s = np.clip(feed_m_s * (path.t_s[None, :] - (path.move_start_s + d[:, None])), 0.0, total)
        ref = point_at(path, s.ravel())[0].reshape(d.size, n, 2)
        ref[(s <= 0.0) | (s >= total)] = path.start_xy_m  # as ideal_reference: exactly at rest on the start
        num = np.linalg.norm(ref - xy[None], axis=1)
        den = np.linalg.norm(ref - ref.mean(axis=1, keepdims=True), axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[i : i + 32] = np.where(den > 0.0, 100.0 * (1.0 - num / den), np.nan)
    return out


def best_delay(path: Reference, xy: np.ndarray, feed_m_s: float | None = None,
               max_delay_s: float = MAX_DELAY_S) -> tuple[float, tuple[float, float]]:
    """The time shift of the constant-feed reference that maximises the mean fit of a run.

    delay_s, (fit_x, fit_y) = best_delay(path, xy_actual)

    One shift for both axes (one clock), searched on a 10 ms grid over
    ``[-max_delay_s, max_delay_s]`` and refined to the servo period around
    the best; the fit is MATLAB ``compare``'s, per axis, over every sample,
    against :func:`twin.paths.trio.ideal_reference` delayed by the shift.
    Shifts that leave the reference at rest over the whole run are skipped.
    """
    T = path.servo_period_s
    feed = path.feed_m_s if feed_m_s is None else float(feed_m_s)
    p = np.asarray(xy, dtype=float)

    def search(delays: np.ndarray) -> float:
        f = _delay_fits(path, p, feed, delays)
        mean = np.where(np.isnan(f).any(axis=1), -np.inf, f.mean(axis=1))
        return float(delays[int(np.argmax(mean))])

    best = search(np.arange(-max_delay_s, max_delay_s + 1e-12, 0.01))
    d = search(np.arange(best - 0.01, best + 0.01 + 1e-12, T))
    return d, _fits(ideal_reference(path, feed, delay_s=d).xy_m, p)


def reference_fits(path: Reference, xy: np.ndarray, reference: str) -> tuple[float, tuple[float, float]]:
    """``(delay_s, (fit_x, fit_y))`` of a run against the ``planned``, ``ideal`` or ``aligned`` reference."""
    if reference == "planned":
        return 0.0, _fits(path.xy_m, xy)
    if reference == "ideal":
        return 0.0, _fits(ideal_reference(path).xy_m, xy)
    return best_delay(path, xy)
