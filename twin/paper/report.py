"""The interpretation table for the terminal, the feed calibration on half of Table I, and ``--interpretations``.

The paper gives no feed. Where the feed of an interpretation has to be
estimated from Table I itself, :func:`calibrate_feed` does it honestly: it
picks the feed (from a fixed grid, :data:`CALIBRATION_FEEDS_MM_S`) that brings
the *circle* cells closest to the paper and reports how far the *square*
cells, not used, then land; and the other way round. A reading that explains
the experiment predicts the held-out half; one that only has enough freedom
to fit it does not. The full check, every choice made path by path, is
:mod:`twin.paper.heldout`'s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from twin.errors import arg
from twin.io import split_list
from twin.machine.params import GantryParams
from twin.paper.heldout import FEED_GRID_MM_S, held_out
from twin.paper.interpretations import (
    INTERPRETATIONS,
    PAPER_TABLE1,
    TABLE1_PATHS,
    Interpretation,
    InterpretationsResult,
    by_name,
    run_interpretations,
)

CALIBRATION_FEEDS_MM_S = FEED_GRID_MM_S
"""The feeds the calibration tries, mm/s (the held-out check's grid)."""

_KIND_CELLS = {kind: [i for i, key in enumerate(k for k in TABLE1_PATHS for _ in range(4)) if key[0] == kind]
               for kind in ("circle", "square")}


def _rms(values) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(v**2)))


@dataclass(frozen=True)
class FeedCalibration:
    """The feed of one interpretation fitted on half of Table I and tested on the other half.

    Attributes
    ----------
    name : str
        The interpretation (at the default feed).
    rms_by_feed : dict
        ``feed_mm_s -> {"circle": rms points, "square": rms points, "all": rms points}``.
    circle_fit_feed_mm_s, square_fit_feed_mm_s : float
        The grid feed that minimises the circle (square) cells' rms distance.
    """

    name: str
    rms_by_feed: Mapping[float, Mapping[str, float]]
    circle_fit_feed_mm_s: float
    square_fit_feed_mm_s: float

    @property
    def fit_on_circles(self) -> dict[str, float]:
        """Fitted on circles: feed, in-sample rms (circles), held-out rms (squares), points."""
        r = self.rms_by_feed[self.circle_fit_feed_mm_s]
        return {"feed_mm_s": self.circle_fit_feed_mm_s, "fit_rms_points": r["circle"],
                "predicted_rms_points": r["square"]}

    @property
    def fit_on_squares(self) -> dict[str, float]:
        """Fitted on squares: feed, in-sample rms (squares), held-out rms (circles), points."""
        r = self.rms_by_feed[self.square_fit_feed_mm_s]
        return {"feed_mm_s": self.square_fit_feed_mm_s, "fit_rms_points": r["square"],
                "predicted_rms_points": r["circle"]}

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "fit_on_circles": self.fit_on_circles, "fit_on_squares": self.fit_on_squares,
                "rms_by_feed": [{"feed_mm_s": f, **v} for f, v in self.rms_by_feed.items()]}


def calibrate_feed(params: GantryParams, interpretations: Sequence[Interpretation] = INTERPRETATIONS, *,
                   feeds_mm_s: Sequence[float] = CALIBRATION_FEEDS_MM_S, seed: int = 0,
                   progress: Callable[[str], None] | None = None) -> list[FeedCalibration]:
    """Fit each interpretation's feed on the circle cells and predict the squares, and the other way round.

    cal = calibrate_feed(params, INTERPRETATIONS, feeds_mm_s=CALIBRATION_FEEDS_MM_S, seed=0)

    Every interpretation is run at every feed of the grid (the runs are
    shared as in :func:`twin.paper.interpretations.run_interpretations`); the rms
    distance to the paper is computed separately over the 8 circle cells and
    the 8 square cells. Nothing else is tuned; the acceleration and the
    encoder stay as the interpretation states them.
    """
    batch = [it.with_feed(f) for f in feeds_mm_s for it in interpretations]
    return calibration_from(run_interpretations(params, batch, seed=seed, progress=progress), interpretations,
                            feeds_mm_s)


def calibration_from(batch: InterpretationsResult, interpretations: Sequence[Interpretation],
                     feeds_mm_s: Sequence[float]) -> list[FeedCalibration]:
    """:func:`calibrate_feed` on tables already run (every interpretation at every feed must be in ``batch``)."""
    by = {(r.interpretation.name, r.interpretation.feed_mm_s): r for r in batch.results}
    out = []
    for it in interpretations:
        rows = {}
        for f in feeds_mm_s:
            d = by[(it.name, float(f))].distances_points
            rows[float(f)] = {"circle": _rms(d[_KIND_CELLS["circle"]]), "square": _rms(d[_KIND_CELLS["square"]]),
                              "all": _rms(d)}
        fc = min(rows, key=lambda f: rows[f]["circle"])
        fs = min(rows, key=lambda f: rows[f]["square"])
        out.append(FeedCalibration(it.name, rows, fc, fs))
    return out


def table_text(result: InterpretationsResult, calibration: Sequence[FeedCalibration] | None = None) -> str:
    """Interpretation x cells with the distances and the two claims, the paper's row first."""
    head = f"{'interpretation':<28}" + "".join(f"{f'{k[0]} {k[1]:g}':^24}" for k in TABLE1_PATHS) + \
        f"{'rms':>6}{'max':>6}  claims"
    sub = f"{'':<28}" + "".join(f"{'dX   dY   uX   uY':^24}" for _ in TABLE1_PATHS)
    lines = ["Table I under each interpretation of the paper's experiment (fit %; d = designed, u = not designed; "
             "distances in points)", head, sub, "-" * len(head)]

    def row(label: str, cells: Mapping, tail: str) -> str:
        return f"{label:<28}" + "".join("  " + " ".join(f"{v:4.0f}" if v <= -99.5 else f"{v:4.1f}"
                                                       for v in cells[k]) + "  " for k in TABLE1_PATHS) + tail

    lines.append(row("paper", PAPER_TABLE1, f"{0:6.1f}{0:6.1f}  8/8, yes"))
    for r in result.results:
        c = r.claims
        claims = (f"{c['designed_follows_better']['cells_designed_better']}/8, "
                  f"{'yes' if c['squares_fit_worse_than_circles']['holds'] else 'no'}")
        lines.append(row(r.interpretation.name, r.cells,
                         f"{r.rms_distance_points:6.1f}{r.max_distance_points:6.1f}  {claims}"))
    best = result.ranked()[0]
    lines += ["", "claims: cells where the designed loop fits better (of 8), and whether squares fit worse than "
                  "circles for both controllers (the paper: 8/8, yes)",
              f"closest to the paper: {best.interpretation.name} (rms {best.rms_distance_points:.1f}, "
              f"max {best.max_distance_points:.1f} points)"]
    if calibration:
        lines += ["", "Feed fitted on one half of Table I, the other half predicted (rms points; grid "
                      + ", ".join(f"{f:g}" for f in CALIBRATION_FEEDS_MM_S) + " mm/s)",
                  f"{'interpretation':<28}{'circles: feed':>14}{'fit':>6}{'squares':>9}"
                  f"{'squares: feed':>15}{'fit':>6}{'circles':>9}"]
        for c in calibration:
            a, b = c.fit_on_circles, c.fit_on_squares
            lines.append(f"{c.name:<28}{a['feed_mm_s']:>14g}{a['fit_rms_points']:>6.1f}{a['predicted_rms_points']:>9.1f}"
                         f"{b['feed_mm_s']:>15g}{b['fit_rms_points']:>6.1f}{b['predicted_rms_points']:>9.1f}")
    return "\n".join(lines)


def select(names: str | None, feed_mm_s: float | None = None, accel_mm_s2: float | None = None) -> list[Interpretation]:
    """The interpretations a command line asks for: ``"all"`` or comma-separated names, at its feed and accel.

    Raises :class:`~twin.errors.TwinError` for an unknown name, before any run.
    """

    chosen = list(INTERPRETATIONS) if names in (None, "all") else [by_name(n) for n in split_list(names, where=arg("interpretations"), unique=True)]
    changes = {k: float(v) for k, v in (("feed_mm_s", feed_mm_s), ("accel_mm_s2", accel_mm_s2)) if v is not None}
    return [dataclasses.replace(it, **changes) for it in chosen]


def reproduce_interpretations(params: GantryParams, interpretations: Sequence[Interpretation], *, seed: int = 0,
                              calibrate: bool = False, cross_validate: bool = False,
                              progress: Callable[[str], None] | None = None) -> tuple[dict[str, Any], str]:
    """What ``twin reproduce --interpretations`` adds: the JSON part and the text table.

    With ``cross_validate`` every reading runs at every feed of the grid on
    every machine reading (:func:`twin.paper.heldout.held_out`; the feed
    calibration, if asked for too, is read off the same runs).

    Returns
    -------
    (dict, str)
        ``{"interpretations": [...], "interpretations_best": name, "interpretations_assumptions": {...}}``
        (and ``"calibration": [...]`` with ``calibrate``, ``"cross_validation": {...}`` with
        ``cross_validate``), and the text of :func:`table_text` (and the cross-validation's).
    """
    cv = cal = None
    if cross_validate:
        cv, batch = held_out(params, interpretations, seed=seed, progress=progress)
        by = {(r.interpretation.name, r.interpretation.feed_mm_s): r for r in batch.results}
        found = [by.get((it.name, it.feed_mm_s)) for it in interpretations]
        if all(r is not None for r in found):
            res = InterpretationsResult(tuple(found), seed=seed, elapsed_s=batch.elapsed_s)
        else:
            res = run_interpretations(params, interpretations, seed=seed, progress=progress)
        if calibrate:
            cal = calibration_from(batch, interpretations, CALIBRATION_FEEDS_MM_S)
    else:
        res = run_interpretations(params, interpretations, seed=seed, progress=progress)
        if calibrate:
            cal = calibrate_feed(params, interpretations, seed=seed, progress=progress)
    d = res.to_dict()
    out = {"interpretations": d["interpretations"], "interpretations_best": d["best"],
           "interpretations_assumptions": d["assumptions"]}
    text = table_text(res, cal)
    if cal is not None:
        out["calibration"] = [c.to_dict() for c in cal]
    if cv is not None:
        out["cross_validation"] = cv.to_dict()
        text += "\n\n" + cv.text()
    return out, text
