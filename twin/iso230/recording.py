"""The Rerun recording of a ballbar test: the polar plot, the traces against angle, the diagnosis.

path = write_ballbar_recording("logs/ballbar.rrd", result)

One of the twin's recording modules (with :mod:`twin.recording.core`, whose stream,
names and colours it uses): the only place a ballbar test meets Rerun. Per
test (one per feed, ``<test>`` = ``feed_10mm_s`` and so on):

=======================================  =====  ==============================================
entity                                   unit   content
=======================================  =====  ==============================================
``ballbar/<test>/polar/ccw``, ``/cw``    —      LineStrips2D (static): the polar plot, the
                                                deviation magnified about the nominal circle
                                                drawn at radius 100 (display units)
``ballbar/<test>/polar/nominal``         —      the nominal circle; ``band_min``/``band_max``:
                                                the G(b) band's circles
``ballbar/<test>/radial/ccw``, ``/cw``   µm     Scalars: radial deviation, on the timelines
                                                ``time`` (s) and ``angle_cdeg`` (0.01 deg)
``ballbar/<test>/model/ccw``, ``/cw``    µm     Scalars: the diagnosis' fitted model (bins)
``ballbar/<test>/xy/reference``, ``/run`` mm    LineStrips2D (static): the motion and the tool path
``ballbar/<test>/diagnosis``             —      TextDocument (markdown): ISO 230-4 results and
                                                the diagnosis
=======================================  =====  ==============================================

The blueprint (:func:`make_ballbar_blueprint`) opens on the first test's polar
plot beside its traces against angle and its diagnosis; further tests are tabs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from twin.io import check_output_path
from twin.iso230.iso import radii_about
from twin.recording.core import (  # Rerun imported on first use
    M_TO_MM,
    recording_stream,
    rr,
    rrb,
    run_color,
)

__all__ = ["ANGLE_TIMELINE", "make_ballbar_blueprint", "test_entity", "write_ballbar_recording"]

ANGLE_TIMELINE = "angle_cdeg"
"""Sequence timeline of the traces: the angle about the pivot in hundredths of a degree."""
_POLAR_RADIUS = 100.0  # display radius of the nominal circle
_COLORS = {"ccw": (31, 119, 180), "cw": (214, 39, 40)}


def test_entity(test, index: int) -> str:
    """The entity part of one test: ``feed_10mm_s`` (or ``test_2`` for an unknown feed)."""
    if test.feed_m_s is None:
        return f"test_{index + 1}"
    return "feed_" + f"{test.feed_m_s * 1e3:g}".replace(".", "p") + "mm_s"


def make_ballbar_blueprint(tests: list[str]) -> rrb.Blueprint:
    """The default layout: per test, the polar plot beside the traces against angle, above the diagnosis.

    bp = make_ballbar_blueprint(["feed_10mm_s", "feed_30mm_s"])
    """
    pages = []
    for name in tests:
        pages.append(rrb.Horizontal(
            rrb.Spatial2DView(name=f"Polar plot {name}", origin=f"ballbar/{name}/polar"),
            rrb.Vertical(
                rrb.TimeSeriesView(name=f"Radial deviation {name} (µm)", origin=f"ballbar/{name}",
                                   contents=[f"ballbar/{name}/radial/**", f"ballbar/{name}/model/**"]),
                rrb.Tabs(
                    rrb.TextDocumentView(name=f"Diagnosis {name}", origin=f"ballbar/{name}/diagnosis"),
                    rrb.Spatial2DView(name=f"Tool path {name} (mm)", origin=f"ballbar/{name}/xy"),
                ),
                row_shares=[3, 2],
            ),
            column_shares=[1, 1],
            name=name,
        ))
    layout = pages[0] if len(pages) == 1 else rrb.Tabs(*pages, active_tab=0)
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=ANGLE_TIMELINE),
        auto_views=False,
    )


def _strip(rec, entity, angle, dev_um, scale, color, width, label) -> None:
    r = _POLAR_RADIUS + dev_um * scale
    pts = np.column_stack([r * np.cos(angle), -r * np.sin(angle)])  # 2-D views draw +y downwards
    rec.log(entity, rr.LineStrips2D([pts], colors=[color], radii=[-width], labels=[label], show_labels=False),
            static=True)


def _document(test, title: str) -> str:
    d = test.to_dict()
    g = d["diagnosis"]
    fl = g["noise_floor"]

    def f(v, digits=2):
        return "n/a" if v is None else f"{v:.{digits}f}"

    lines = [f"## {title}", "",
             "| ISO 230-4 | µm |", "|---|---|",
             f"| G ccw | {f(d['G_um']['ccw'])} |", f"| G cw | {f(d['G_um']['cw'])} |",
             f"| G(b) | {f(d['G_b_um'])} |", f"| H | {f(d['H_um'])} |",
             f"| F max / min | {f(d['F_um']['max'])} / {f(d['F_um']['min'])} |", "",
             "| diagnosis | value | noise floor |", "|---|---|---|",
             f"| backlash X | {f(g['backlash_um']['x'])} µm | {f(fl['backlash_x_um'])} |",
             f"| backlash Y | {f(g['backlash_um']['y'])} µm | {f(fl['backlash_y_um'])} |"]
    for e in ("x+", "x-", "y+", "y-"):
        lines.append(f"| reversal spike {e} | {f(g['reversal_spike_um'][e])} µm, "
                     f"{f(g['reversal_spike_width_deg'][e], 1)}° | {f(fl[f'reversal_spike_{e}_um'])} |")
    lines += [
        f"| servo mismatch | {f(g['servo_mismatch_ms'], 3)} ms | {f(fl['servo_mismatch_ms'], 3)} |",
        f"| squareness | {f(g['squareness_um_per_m'], 1)} µm/m | {f(fl['squareness_um_per_m'], 1)} |",
        f"| scale mismatch | {f(g['scale_mismatch_ppm'], 1)} ppm | {f(fl['scale_mismatch_ppm'], 1)} |",
        f"| cyclic error | {f(g['cyclic_error_um'])} µm | |",
        f"| centre offset X / Y | {f(g['center_offset_um']['x'])} / {f(g['center_offset_um']['y'])} µm | |",
        f"| residual | {f(g['residual_um'])} µm RMS | |",
    ]
    return "\n".join(lines)


def write_ballbar_recording(path_rrd, result, *, title: str | None = None) -> Path:
    """Write a ballbar result's tests to a Rerun file, atomically.

    path = write_ballbar_recording("logs/ballbar.rrd", result)

    Parameters
    ----------
    path_rrd : str or pathlib.Path
        Destination ``.rrd``; its folder must exist; replaced if it exists
        (the caller decides about overwriting).
    result : twin.iso230.BallbarResult
        The tests (from the twin or from a measured trace).
    title : str, optional
        Recording name shown by the viewer.

    Returns
    -------
    pathlib.Path
    """
    path_rrd = check_output_path(path_rrd, force=True, what="recording")
    names = [test_entity(t, i) for i, t in enumerate(result.tests)]
    title = title or f"ballbar R = {result.radius_m * 1e3:g} mm" + (f", {result.controller}" if result.controller else "")
    with recording_stream(path_rrd, title=title, blueprint=make_ballbar_blueprint(names)) as rec:
        for test, name in zip(result.tests, names):
            base = f"ballbar/{name}"
            tr, iso = test.trace, test.iso
            center = iso.lsc["both"].center_offset_m
            devs = {dt.direction: radii_about(dt.angle_rad, dt.radial_m, tr.radius_m, center) * 1e6
                    for dt in tr.directions}
            lo = min(float(v.min()) for v in devs.values())
            hi = max(float(v.max()) for v in devs.values())
            # The band of deviations spans a fifth of the nominal radius on the screen.
            scale = 0.2 * _POLAR_RADIUS / max(hi - lo, 1e-3)
            ring = np.linspace(0.0, 2.0 * math.pi, 721)
            _strip(rec, f"{base}/polar/nominal", ring, np.zeros_like(ring), scale, (150, 150, 150), 0.5, "nominal")
            _strip(rec, f"{base}/polar/band_min", ring, np.full_like(ring, lo), scale, (200, 200, 200), 0.4, "G(b) band")
            _strip(rec, f"{base}/polar/band_max", ring, np.full_like(ring, hi), scale, (200, 200, 200), 0.4, "G(b) band")
            for dt in tr.directions:
                color = _COLORS[dt.direction]
                _strip(rec, f"{base}/polar/{dt.direction}", np.unwrap(dt.angle_rad), devs[dt.direction], scale,
                       color, 0.6, dt.direction.upper())
                style = rr.SeriesLines(names=f"{dt.direction.upper()} measured", colors=[color], widths=1.0)
                rec.log(f"{base}/radial/{dt.direction}", style, static=True)
                angle = rr.TimeColumn(ANGLE_TIMELINE, sequence=np.rint(np.degrees(dt.angle_rad) * 100).astype(np.int64))
                indexes = [angle]
                if dt.t_s is not None:
                    ns = np.rint(np.asarray(dt.t_s) * 1e9).astype(np.int64)
                    indexes.append(rr.TimeColumn("time", duration=ns.astype("timedelta64[ns]")))
                rec.send_columns(f"{base}/radial/{dt.direction}", indexes=indexes,
                                 columns=rr.Scalars.columns(scalars=dt.radial_m * 1e6))
                a, _, model = test.diagnosis.curves[dt.direction]
                order = np.argsort(a)
                style = rr.SeriesLines(names=f"{dt.direction.upper()} diagnosis model",
                                       colors=[tuple(int(c + 0.5 * (255 - c)) for c in color)], widths=1.5)
                rec.log(f"{base}/model/{dt.direction}", style, static=True)
                rec.send_columns(f"{base}/model/{dt.direction}",
                                 indexes=[rr.TimeColumn(ANGLE_TIMELINE,
                                                        sequence=np.rint(np.degrees(a[order]) * 100).astype(np.int64))],
                                 columns=rr.Scalars.columns(scalars=model[order] * 1e6))
            if test.motion is not None and test.trajectory is not None:
                ref = test.motion.reference.xy_m * M_TO_MM
                act = test.trajectory.xy_m * M_TO_MM
                flip = np.array([1.0, -1.0])
                rec.log(f"{base}/xy/reference", rr.LineStrips2D([ref * flip], colors=[(200, 200, 200)], radii=[-1.0]),
                        static=True)
                color, _ = run_color(test.trajectory.controller, 0)
                rec.log(f"{base}/xy/run", rr.LineStrips2D([act * flip], colors=[color], radii=[-1.5]), static=True)
            feed = "" if test.feed_m_s is None else f", feed {test.feed_m_s * 1e3:g} mm/s"
            rec.log(f"{base}/diagnosis", rr.TextDocument(_document(test, f"{title}{feed}"),
                                                         media_type=rr.MediaType.MARKDOWN), static=True)
    return path_rrd
