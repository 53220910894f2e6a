"""A study's result as terminal text: per case a matrix of indices (parameters x KPIs), then warnings and files."""

from __future__ import annotations

import math

SHORT = {
    "fit_x_percent": "fit X %", "fit_y_percent": "fit Y %", "max_contour_error_um": "max CE um",
    "rms_contour_error_um": "RMS CE um", "reversal_spike_um": "spike um", "circular_deviation_um": "G um",
}
_W = 15


def _cell(v: float, conf: float | None, mark: bool, fixed: bool) -> str:
    if not (math.isfinite(v) and (conf is None or math.isfinite(conf))):
        return f"{'n/a':>{_W}}"
    f = ".3f" if fixed else ".3g"  # Sobol' indices share out 1: three decimals; Morris' are in the KPI's unit
    text = (format(v, f) if conf is None else f"{format(v, f)}±{format(conf, f)}") + ("*" if mark else " ")
    return f"{text:>{_W}}"


def _matrix(study, analyses, names, title: str, pick, *, mark: bool = True) -> list[str]:
    head = f"{'parameter':<22}" + "".join(f"{SHORT.get(a.kpi, a.kpi)[:_W - 1]:>{_W}}" for a in analyses)
    lines = [title, head]
    for n in names:
        cells = []
        for a in analyses:
            if not a.defined:
                cells.append(f"{'—':>{_W}}")
                continue
            v, c = pick(a.index(n))
            cells.append(_cell(v, c, mark and n in a.influential(), bool(a.sobol)))
        lines.append(f"{n:<22}" + "".join(cells))
    return lines


def result_text(res) -> str:
    """The terminal text of a :class:`~twin.gsa.result.SensitivityResult`."""
    st = res.study
    method = (f"Sobol' (Saltelli sampling, N = {st.n} base samples{', second order' if st.second_order else ''})"
              if st.method == "sobol" else f"Morris ({st.n} trajectories, {st.num_levels} levels)")
    ran = (f"{res.ran} run now on {res.executor}, {res.skipped} already in the file" if res.ran
           else "all already in the file")
    path = st.path if st.path.startswith("gcode:") else f"{st.path} {st.size_mm:g} mm at {st.feed_mm_s:g} mm/s"
    subject = f"; {path}; design from the {res.model_source} model" if res.model_source else ""
    lines = [
        f"Sensitivity study {res.sweep_id}: {method}; {res.points} runs ({ran}) in {res.wall_s:.1f} s{subject}",
        "Parameters: " + "; ".join(p.label() for p in st.inputs),
    ]
    for case in st.cases:
        group = [a for a in res.analyses if (a.controller, a.friction_comp) == case]
        name = case[0] + (" + Coulomb feed-forward" if case[1] else "")
        lines.append("")
        if st.method == "sobol":
            lines += _matrix(st, group, st.names, f"{name}: total index ST ± half-width ({st.conf_level:.0%} "
                             f"bootstrap; * = influential: interval above {st.screen:g} and the dummy's)",
                             lambda ix: (ix.ST, ix.ST_conf))
            lines += _matrix(st, group, st.names, f"{name}: first-order index S1 ± half-width",
                             lambda ix: (ix.S1, ix.S1_conf), mark=False)
        else:
            lines += _matrix(st, group, st.names, f"{name}: mu* ± half-width (KPI units over a parameter's whole "
                             f"range; * = influential: interval above {st.screen:g} of the largest and the dummy's)",
                             lambda ix: (ix.mu_star, ix.mu_star_conf))
            lines += _matrix(st, group, st.names, f"{name}: sigma (spread of the effects: interactions or "
                             f"non-linearity)", lambda ix: (ix.sigma, None), mark=False)
        scale = [f"{SHORT.get(a.kpi, a.kpi)} {a.mean:.4g}±{a.std:.2g}" for a in group if a.mean is not None]
        if scale:
            lines.append("KPI mean ± std over the study: " + ", ".join(scale))
        for a in group:
            if a.note:
                lines.append(f"{SHORT.get(a.kpi, a.kpi)}: {a.note}")
    if res.warnings:
        lines.append("")
        lines += [f"warning: {w}" for w in res.warnings]
    lines.append("")
    lines.append(f"runs: {res.out} (database {res.database})")
    if res.indices is not None:
        lines.append(f"indices: {res.indices}")
    if res.plots:
        lines.append(f"plots: {', '.join(str(p) for p in res.plots)}")
    if res.rrd is not None:
        lines.append(f"recording: {res.rrd}")
    return "\n".join(lines)
