"""A comparison's recording: the measured machine and the twin overlaid, with its own blueprint.

write_comparison_recording("logs/compare_table.rrd", comparison, title="lab-lead-lag: twin vs table.csv")

Timeline ``time``: the log's own clock, s, one row per compared log row.
``<run>`` is ``measured`` or ``twin``; the entities follow the recordings'
names (docs/recording.md):

=================================  =====  ==================================================
entity                             unit   what
=================================  =====  ==================================================
``x/position/reference``           mm     Scalars: the logged reference (also ``y/...``)
``x/position/<run>``               mm     Scalars: measured and twin positions
``xy/reference``, ``xy/<run>``     mm     LineStrips2D (static) and Points2D (per row)
``xy/largest_difference``          mm     Points2D (static): where the contour errors differ most
``x/error/<run>``                  µm     Scalars: tracking error, position − reference
``x/error/difference``             µm     Scalars: twin − measured tracking error
``contour_error/<run>``            µm     Scalars: contour error against the reference's path
``x/command/<run>``                V      Scalars: the twin's command; the log's if it has one
``fit``                            —      TextDocument (static): the comparison's numbers
=================================  =====  ==================================================

This module imports :mod:`rerun`; the comparison itself
(:mod:`twin.measured.compare`) does not.
"""

from __future__ import annotations

import inspect

import numpy as np

from twin.recording.core import (  # Rerun imported on first use
    M_TO_MM,
    M_TO_UM,
    TIMELINE,
    recording_stream,
    rr,
    rrb,
)

__all__ = ["comparison_blueprint", "write_comparison_recording", "calibration_blueprint", "write_calibration_recording"]

_COLORS = {"reference": (200, 200, 200), "measured": (31, 119, 180), "twin": (214, 39, 40),
           "difference": (148, 103, 189)}
_PALETTE = ((214, 39, 40), (31, 119, 180), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75))


def comparison_blueprint() -> rrb.Blueprint:
    """The layout: the path and the numbers; the tracking errors and their difference; positions, contour, commands."""
    left = rrb.Vertical(rrb.Spatial2DView(name="XY path (mm)", origin="xy"),
                        rrb.TextDocumentView(name="Twin vs measured", origin="fit"), row_shares=[2, 1])
    middle = rrb.Vertical(
        rrb.TimeSeriesView(name="Tracking error X (µm)", origin="x/error"),
        rrb.TimeSeriesView(name="Tracking error Y (µm)", origin="y/error"),
        rrb.TimeSeriesView(name="Contour error (µm)", origin="contour_error"),
    )
    right = rrb.Vertical(
        rrb.Tabs(rrb.TimeSeriesView(name="X position (mm)", origin="x/position"),
                 rrb.TimeSeriesView(name="Y position (mm)", origin="y/position"), active_tab=0),
        rrb.Tabs(rrb.TimeSeriesView(name="Command X (V)", origin="x/command"),
                 rrb.TimeSeriesView(name="Command Y (V)", origin="y/command"), active_tab=0),
    )
    kw = {"play_state": "following"} if "play_state" in _time_panel_parameters() else {}
    return rrb.Blueprint(rrb.Horizontal(left, middle, right, column_shares=[3, 3, 2.2]),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE, **kw), auto_views=False)


def _time_panel_parameters():
    return inspect.signature(rrb.TimePanel.__init__).parameters


def _series(rec, entity: str, time, values, name: str, color, width: float = 1.5) -> None:
    rec.log(entity, rr.SeriesLines(names=name, colors=[color], widths=width), static=True)
    rec.send_columns(entity, indexes=[time], columns=rr.Scalars.columns(scalars=np.asarray(values, float)))


def _path(rec, entity: str, time, xy_mm: np.ndarray, name: str, color, width: float) -> None:
    rec.log(entity, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)  # the table's +y up
    rec.log(entity, rr.LineStrips2D([xy_mm], colors=[color], radii=[-width], labels=[name], show_labels=False),
            static=True)
    rec.log(entity, rr.Points2D.from_fields(colors=[color], radii=[-3.0 * width]), static=True)
    rec.send_columns(entity, indexes=[time], columns=rr.Points2D.columns(positions=xy_mm))


def _document(cmp) -> str:
    def pct(v):
        return "n/a" if v is None else f"{v:.2f}"

    d = cmp.to_dict()
    rms, mx = d["rms_tracking_error_mm"], d["max_tracking_error_mm"]
    rows = [
        f"**{cmp.controller}** on the reference of `{cmp.log.source}`"
        + (f"; alignment finds {cmp.time_offset_s * 1e3:+.4g} ms (applied to no fit)" if cmp.aligned else ""),
        "",
        "| | X | Y |",
        "|---|---|---|",
        f"| tracking-error fit, % | {pct(d['tracking_error_fit_percent']['x'])} | "
        f"{pct(d['tracking_error_fit_percent']['y'])} |",
        f"| position fit, % | {pct(d['fit_percent']['x'])} | {pct(d['fit_percent']['y'])} |",
        f"| RMS tracking error measured / twin, µm | {rms['measured']['x'] * 1e3:.2f} / {rms['twin']['x'] * 1e3:.2f} | "
        f"{rms['measured']['y'] * 1e3:.2f} / {rms['twin']['y'] * 1e3:.2f} |",
        f"| max tracking error measured / twin, µm | {mx['measured']['x'] * 1e3:.2f} / {mx['twin']['x'] * 1e3:.2f} | "
        f"{mx['measured']['y'] * 1e3:.2f} / {mx['twin']['y'] * 1e3:.2f} |",
        "",
        f"Contour error RMS {cmp.rms_contour_error_m.measured * M_TO_UM:.2f} / {cmp.rms_contour_error_m.twin * M_TO_UM:.2f}"
        f" µm, max {cmp.max_contour_error_m.measured * M_TO_UM:.2f} / {cmp.max_contour_error_m.twin * M_TO_UM:.2f} µm"
        f" (measured / twin).",
    ]
    for key in ("x", "y", "contour"):
        ld = cmp.largest_difference[key]
        rows.append(f"Largest {key} difference {ld.difference_m * M_TO_UM:+.2f} µm at t = {ld.time_s:.4f} s.")
    return "\n".join(rows)


def write_comparison_recording(path_rrd, cmp, *, title: str):
    """Write a :class:`twin.measured.Comparison` to ``path_rrd`` (atomically; the caller checks the path first)."""
    ns = np.rint(np.asarray(cmp.t_s, float) * 1e9).astype(np.int64)
    time = rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))
    ref_mm = cmp.reference_xy_m * M_TO_MM
    runs = {"measured": cmp.measured_xy_m, "twin": cmp.twin_xy_m}
    traj = cmp.run.trajectory
    with recording_stream(path_rrd, title=title, blueprint=comparison_blueprint()) as rec:
        for i, ax in enumerate("xy"):
            _series(rec, f"{ax}/position/reference", time, ref_mm[:, i], "reference", _COLORS["reference"], 1.0)
        _path(rec, "xy/reference", time, ref_mm, "reference", _COLORS["reference"], 1.0)
        for name, xy in runs.items():
            err_um = (xy - cmp.reference_xy_m) * M_TO_UM
            for i, ax in enumerate("xy"):
                _series(rec, f"{ax}/position/{name}", time, xy[:, i] * M_TO_MM, name, _COLORS[name])
                _series(rec, f"{ax}/error/{name}", time, err_um[:, i], name, _COLORS[name])
            _path(rec, f"xy/{name}", time, xy * M_TO_MM, name, _COLORS[name], 1.5)
        diff_um = (cmp.twin_xy_m - cmp.measured_xy_m) * M_TO_UM
        for i, ax in enumerate("xy"):
            _series(rec, f"{ax}/error/difference", time, diff_um[:, i], "twin - measured", _COLORS["difference"], 1.0)
        _series(rec, "contour_error/measured", time, cmp.measured_contour_m * M_TO_UM, "measured", _COLORS["measured"])
        _series(rec, "contour_error/twin", time, cmp.twin_contour_m * M_TO_UM, "twin", _COLORS["twin"])
        # Commands on the compared rows: the twin's from its servo grid, the log's own where it has them.
        t_log = cmp.log.t_s[cmp.rows]
        u_twin = np.column_stack([np.interp(t_log, traj.t_s, traj.u_v[:, i]) for i in range(2)])
        for i, ax in enumerate("xy"):
            _series(rec, f"{ax}/command/twin", time, u_twin[:, i], "twin", _COLORS["twin"])
            if cmp.log.u_v is not None:
                _series(rec, f"{ax}/command/measured", time, cmp.log.u_v[cmp.rows, i], "measured", _COLORS["measured"])
        ld = cmp.largest_difference["contour"]
        rec.log("xy/largest_difference", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log("xy/largest_difference", rr.Points2D([np.array(ld.reference_xy_m) * M_TO_MM], colors=[(0, 0, 0)],
                                                      radii=[-6.0], labels=["largest contour difference"]), static=True)
        rec.log("fit", rr.TextDocument(_document(cmp), media_type=rr.MediaType.MARKDOWN), static=True)
    return path_rrd


def calibration_blueprint(axes) -> rrb.Blueprint:
    """The layout of a calibration's recording: the mismatch per axis over time, its spectra, the numbers."""
    views = [rrb.TimeSeriesView(name=f"{ax.upper()}: twin − measured tracking error (µm)", origin=f"{ax}/mismatch")
             for ax in axes]
    spectra = [rrb.BarChartView(name=f"{ax.upper()}: its spectrum (mm²/Hz per bin)", origin=f"{ax}/spectrum")
               for ax in axes]
    return rrb.Blueprint(rrb.Horizontal(rrb.Vertical(*views), rrb.Vertical(*spectra),
                                        rrb.TextDocumentView(name="Calibration", origin="calibration"),
                                        column_shares=[3, 2, 2]),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         auto_views=False)


def write_calibration_recording(path_rrd, cal):
    """Write a :class:`twin.measured.Calibration`'s remaining mismatch and spectra to ``path_rrd`` (atomically)."""
    axes = [ax for ax in "xy" if ax in cal.spectrum]
    with recording_stream(path_rrd, title=f"calibration of {cal.source}", blueprint=calibration_blueprint(axes)) as rec:
        for k, (name, (t, _, mm)) in enumerate(cal.mismatch.items()):
            ns = np.rint(np.asarray(t, float) * 1e9).astype(np.int64)
            time = rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))
            label = f"log{k}"
            for ax in axes:
                i = "xy".index(ax)
                _series(rec, f"{ax}/mismatch/{label}", time, mm[:, i] * M_TO_UM, name, _PALETTE[k % len(_PALETTE)])
        for ax in axes:
            s = cal.spectrum[ax]
            rec.log(f"{ax}/spectrum", rr.BarChart(s.psd_mm2_per_hz), static=True)
        rec.log("calibration", rr.TextDocument("```\n" + cal.text() + "\n```\n\nSpectrum bins: "
                                               + ", ".join(f"{ax.upper()} {cal.spectrum[ax].frequency_hz[1]:.3g} Hz"
                                                           for ax in axes) + " apart.",
                                               media_type=rr.MediaType.MARKDOWN), static=True)
    return path_rrd
