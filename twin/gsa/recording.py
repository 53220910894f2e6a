"""The Rerun recording of a sensitivity study: the indices beside the traces of a few of its runs.

write_study_recording("logs/study.rrd", runs, analyses, title="Sobol' study ...", params=params)

On top of a run's recording (:func:`twin.loop.recording.write_recording`, its
entities and blueprint), which holds the runs that show what the indices
mean (per case: the machine at the centre of every range, and the most
influential parameter at the low and high end of its range):

====================================  =====  ====================================================
entity                                unit   what
====================================  =====  ====================================================
``gsa/<kpi>/<case>/ST``, ``.../S1``   --     BarChart: Sobol' total and first-order indices,
                                             one bar per parameter (in the table's order)
``gsa/<kpi>/<case>/mu_star``,         KPI    BarChart: Morris mu* and sigma
``.../sigma``
``gsa/<kpi>/table``                   --     TextDocument: every index with its interval
====================================  =====  ====================================================

One tab per KPI (after the tracking errors) holds its bar charts and table.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from twin.gsa.points import kpi_label
from twin.loop.recording import write_recording
from twin.recording.core import entity_name, rr, rrb  # Rerun imported on first use

__all__ = ["write_study_recording", "index_document"]

_COLORS = {"ST": (221, 132, 82), "S1": (76, 114, 176), "mu_star": (76, 114, 176), "sigma": (129, 114, 179)}


def index_document(kpi: str, analyses: Sequence) -> str:
    """A markdown table of one KPI's indices for every case (intervals as ``value ± half-width``)."""

    lines = [f"# {kpi_label(kpi)}", ""]
    for a in analyses:
        lines.append(f"**{a.case}** — {a.blocks_used}/{a.blocks_total} blocks"
                     + (f", KPI mean {a.mean:.4g}, std {a.std:.3g}" if a.mean is not None else ""))
        lines.append("")
        if not a.defined:
            lines += [a.note or "no indices", ""]
            continue
        if a.sobol:
            lines += ["| parameter | S1 | ST |", "|---|---|---|"]
            lines += [f"| {ix.parameter} | {ix.S1:.3f} ± {ix.S1_conf:.3f} | {ix.ST:.3f} ± {ix.ST_conf:.3f} |"
                      for ix in a.sobol]
        else:
            lines += ["| parameter | mu* | sigma |", "|---|---|---|"]
            lines += [f"| {ix.parameter} | {ix.mu_star:.4g} ± {ix.mu_star_conf:.3g} | {ix.sigma:.4g} |"
                      for ix in a.morris]
        lines.append("")
    return "\n".join(lines)


class _IndexStreams:
    """The ``extra`` of :func:`write_recording`: the indices' bar charts and tables, a tab per KPI."""

    def __init__(self, analyses: Sequence) -> None:
        self.analyses = [a for a in analyses]
        self.kpis = list(dict.fromkeys(a.kpi for a in analyses))
        views = []
        for kpi in self.kpis:
            charts = []
            for a in (a for a in self.analyses if a.kpi == kpi and a.defined):
                for which in (("ST", "S1") if a.sobol else ("mu_star", "sigma")):
                    charts.append(rrb.BarChartView(name=f"{a.case}: {which}",
                                                   origin=f"gsa/{kpi}/{entity_name(a.case)}/{which}"))
            views.append(rrb.Horizontal(rrb.Grid(*charts, grid_columns=2) if charts else
                                        rrb.TextDocumentView(name="no indices", origin=f"gsa/{kpi}/table"),
                                        rrb.TextDocumentView(name=f"{kpi} indices", origin=f"gsa/{kpi}/table"),
                                        column_shares=[3, 2], name=kpi))
        self.views = tuple(views)

    def log(self, rec, time) -> None:
        for a in self.analyses:
            if not a.defined:
                continue
            case = entity_name(a.case)
            pairs = ((("ST", [ix.ST for ix in a.sobol]), ("S1", [ix.S1 for ix in a.sobol])) if a.sobol else
                     (("mu_star", [ix.mu_star for ix in a.morris]), ("sigma", [ix.sigma for ix in a.morris])))
            for which, vals in pairs:
                rec.log(f"gsa/{a.kpi}/{case}/{which}",
                        rr.BarChart(np.asarray(vals, dtype=np.float64), color=_COLORS[which]), static=True)
        for kpi in self.kpis:
            doc = index_document(kpi, [a for a in self.analyses if a.kpi == kpi])
            rec.log(f"gsa/{kpi}/table", rr.TextDocument(doc, media_type=rr.MediaType.MARKDOWN), static=True)


def write_study_recording(path_rrd, runs, analyses: Sequence, *, title: str, params=None, notes: str | None = None):
    """Write a study's indices and the traces of its representative runs to one Rerun file, atomically.

    Parameters
    ----------
    path_rrd : path-like
        Destination ``.rrd``.
    runs : sequence of Trajectory
        Runs on the study's path, each named by its ``controller`` field (names must differ).
    analyses : sequence of twin.gsa.Analysis
    title : str
    params : GantryParams, optional
        The base machine (the travel drawn in 3-D).
    notes : str, optional
        Markdown under the fit table (what the runs are).

    Returns
    -------
    pathlib.Path
    """
    return write_recording(path_rrd, list(runs), title=title, params=params, notes=notes,
                           extra=_IndexStreams(analyses))
