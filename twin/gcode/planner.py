"""Look-ahead planner: a program's blocks to a continuous XY reference at the servo rate.

plan = plan_program(program, params, PlannerConfig(kind="scurve"))

What it does, as a CNC's trajectory planner does:

1. **Pieces.** Every move is a line or an arc (rapids G0 too); in G64 with Q,
   runs of collinear G1 moves within Q are merged (LinuxCNC's naive-CAM
   detector). In G64 each corner between two feed lines is blended by the
   circular arc tangent to both that passes within the tolerance P of the
   corner (LinuxCNC's circular blends), its tangent points at most half-way
   along either line. Arcs keep their geometry; a junction with an arc is
   continuous where tangent, and an exact stop where not (a kink below
   :data:`~twin.gcode.pieces.KINK_RAD` is passed at the speed that keeps its
   velocity step within :data:`~twin.gcode.pieces.KINK_RESERVE` of the
   acceleration limit in one servo period).
2. **Speed limits per piece.** The feed (clamped to the machine's speed for
   the direction, and reported), on arcs and blends the speed at which the
   centripetal acceleration ``v**2/R`` uses its share of the limit (LinuxCNC's
   split: half the limit for the tangential, ``sqrt(3)/2`` for the normal
   acceleration, so their vector sum is within it). Per-axis limits enter a
   line through its direction: ``a_t <= min_i a_i / |u_i|``.
3. **Junction speeds** are the smaller of the two pieces' limits, zero at an
   exact stop (G61.1 everywhere, G61 where the path turns, around rapids and
   dwells, at the program's ends).
4. **Look-ahead.** A backward pass (each junction slow enough to stop, or
   reach the next junction's speed, within the remaining pieces) and a forward
   pass (each junction reachable from the last); a real controller sees only
   its queue, so each junction is also capped to the speed from which the
   machine can stop within the next ``lookahead`` pieces.
5. **Profiles** per piece: trapezoidal or jerk-limited S-curve
   (:mod:`twin.gcode.profile`), sampled on the servo grid.

Steps 1 to 4 are :mod:`twin.gcode.pieces`; this module samples the result.
Everything here is SI; the program arrives in m and m/s from the parser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twin.errors import GcodeError, TwinError
from twin.gcode.blocks import Program
from twin.gcode.limits import (  # noqa: F401 (re-exported: the planner's settings live beside it)
    DEFAULT_ACCEL_M_S2,
    DEFAULT_JERK_M_S3,
    DEFAULT_LOOKAHEAD,
    DEFAULT_TOLERANCE_M,
    MachineLimits,
    PlannerConfig,
    drive_limits,
    machine_limits,
)
from twin.gcode.pieces import Piece, _classify, _junctions, _limits, _passes, _pieces
from twin.gcode.profile import integrate, move_phases
from twin.loop.results import EdgeResult
from twin.paths import Reference, check_travel_geometry
from twin.paths.geometry import Geometry
from twin.paths.segments import Arc, Line
from twin.paths.spec import MAX_PATH_S

DWELL_S = (0.05, 0.2)
"""Rest before and after the program, s (as the named paths)."""


# --- sampling ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Plan(EdgeResult):
    """A planned part program: the reference and what the planner did.

    Attributes
    ----------
    program : Program
        The program in table coordinates (m).
    reference : Reference
        Kind "program": the sampled reference with the programmed geometry;
        ``s_m`` is the reference's arc length along the programmed path.
    planned : Geometry
        The planned path (trimmed lines, blends, arcs), m.
    config : PlannerConfig
    limits : MachineLimits
    block_index : (N,) ndarray of int
        Program block each reference sample belongs to (-1 in the rests).
    cycle_time_s : float
        From the first motion to the end of the last block, s.
    clamped_feeds : tuple of (line, programmed m/s, clamped m/s)
        Feeds above the machine's speed for their direction.
    n_pieces : int
        Pieces planned (moves, blends, dwells).
    """

    program: Program
    reference: object
    planned: Geometry
    config: PlannerConfig
    limits: MachineLimits
    block_index: np.ndarray = field(repr=False)
    cycle_time_s: float = 0.0
    clamped_feeds: tuple = ()
    n_pieces: int = 0

    @property
    def path_length_m(self) -> float:
        """Length of the programmed path (rapids included), m."""
        return float(sum(b.length_m for b in self.program.blocks))

    def to_dict(self) -> dict:
        """The plan at the edge: mm, mm/s, s."""
        p = self.program
        return {
            "program": p.source,
            "cycle_time_s": self.cycle_time_s,
            "path_length_mm": self.path_length_m * 1e3,
            "end_position_mm": {"x": float(p.end_xy_m[0] * 1e3), "y": float(p.end_xy_m[1] * 1e3)},
            "planner": planner_dict(self.config, self.limits),
            "n_blocks": len(p.blocks),
            "n_pieces": self.n_pieces,
            "clamped_feeds": [{"line": ln, "feed_mm_s": f * 1e3, "clamped_to_mm_s": c * 1e3}
                              for ln, f, c in self.clamped_feeds],
            "ignored": [{"word": w, "first_line": first, "lines": n} for w, first, n in p.ignored],
        }

    def text(self) -> str:
        d = self.to_dict()
        pl = d["planner"]
        return (f"{d['program']} planned ({pl['kind']}): cycle time {d['cycle_time_s']:.3f} s, path "
                f"{d['path_length_mm']:.1f} mm, {d['n_blocks']} blocks in {d['n_pieces']} pieces, end at "
                f"({d['end_position_mm']['x']:.3f}, {d['end_position_mm']['y']:.3f}) mm")

    def table_rows(self) -> list[dict]:
        """The planned reference, one row per servo tick: time, position, speed."""
        r = self.reference
        return [{"t_s": float(t), "x_mm": float(p[0] * 1e3), "y_mm": float(p[1] * 1e3), "v_x_mm_s": float(v[0] * 1e3),
                 "v_y_mm_s": float(v[1] * 1e3)} for t, p, v in zip(r.t_s, r.xy_m, r.v_m_s)]


def planner_dict(config: PlannerConfig, limits: MachineLimits) -> dict:
    return {
        "kind": config.kind,
        "max_feed_mm_s": {"x": limits.speed_m_s[0] * 1e3, "y": limits.speed_m_s[1] * 1e3},
        "accel_mm_s2": config.accel_m_s2 * 1e3,
        "axis_accel_mm_s2": {"x": limits.accel_m_s2[0] * 1e3, "y": limits.accel_m_s2[1] * 1e3},
        "drive_accel_mm_s2": {"x": limits.drive_accel_m_s2[0] * 1e3, "y": limits.drive_accel_m_s2[1] * 1e3},
        "jerk_mm_s3": config.jerk_m_s3 * 1e3,
        "tolerance_mm": config.tolerance_m * 1e3,
        "lookahead": config.lookahead,
    }


def _phase_table(pieces: list[Piece], vj: np.ndarray, cfg: PlannerConfig):
    """Constant-jerk phases of the whole program: arrays over phases, and the total time."""
    cols = [[] for _ in range(7)]  # t0, s0 (planned arc length), v0, a0, jerk, piece, s_end
    t, s = 0.0, 0.0
    for i, p in enumerate(pieces):
        if p.seg is None:
            for c, val in zip(cols, (t, s, 0.0, 0.0, 0.0, i, s)):
                c.append(val)
            t += p.dwell_s
            continue
        L = p.length_m
        ph = move_phases(L, vj[i], vj[i + 1], p.vmax, p.a_t, p.j_t)
        t0, s0, v0, a0, jk, dur, total = integrate(ph, s, vj[i])
        for c, arr in zip(cols, (t + t0, s0, v0, a0, jk, np.full(len(ph), i), np.full(len(ph), s + L))):
            c.extend(arr.tolist())
        t += total
        s += L
    return [np.asarray(c) for c in cols], t


def _evaluate(pieces: list[Piece], table, t_s: np.ndarray):
    """Position along the planned path and its derivatives at times ``t_s``."""
    t0, s0, v0, a0, jk, piece, s_end = table
    k = np.clip(np.searchsorted(t0, t_s, side="right") - 1, 0, len(t0) - 1)
    tau = t_s - t0[k]
    s = s0[k] + v0[k] * tau + 0.5 * a0[k] * tau**2 + jk[k] * tau**3 / 6.0
    v = np.maximum(v0[k] + a0[k] * tau + 0.5 * jk[k] * tau**2, 0.0)
    a = a0[k] + jk[k] * tau
    return np.minimum(s, s_end[k]), v, a, piece[k].astype(int)


def _place(pieces: list[Piece], s_glob: np.ndarray, v: np.ndarray, a_t: np.ndarray, idx: np.ndarray):
    """XY, velocity, acceleration and programmed arc length of samples, all pieces at once."""
    starts = np.zeros(len(pieces) + 1)
    starts[1:] = np.cumsum([p.length_m for p in pieces])
    n = s_glob.shape[0]
    kind = np.array([0 if isinstance(p.seg, Line) else (1 if isinstance(p.seg, Arc) else 2) for p in pieces])
    P0 = np.array([p.seg.start_m if isinstance(p.seg, Line) else (p.seg.center_m if p.seg is not None else
                   np.zeros(2)) for p in pieces])
    U = np.array([p.seg.unit if isinstance(p.seg, Line) else np.zeros(2) for p in pieces])
    R = np.array([p.seg.radius_m if isinstance(p.seg, Arc) else 1.0 for p in pieces])
    TH0 = np.array([p.seg.start_angle_rad if isinstance(p.seg, Arc) else 0.0 for p in pieces])
    SG = np.array([math.copysign(1.0, p.seg.sweep_rad) if isinstance(p.seg, Arc) else 1.0 for p in pieces])
    L = np.diff(starts)
    PS0 = np.array([p.prog_s0 for p in pieces])
    PS1 = np.array([p.prog_s1 for p in pieces])
    DW = np.array([p.seg is None for p in pieces])
    # A dwell sits where the previous piece ended.
    last_xy = np.zeros((len(pieces), 2))
    prev = np.zeros(2)
    for i, p in enumerate(pieces):
        if p.seg is None:
            last_xy[i] = prev
        else:
            prev = p.seg.end_m
    loc = np.clip(s_glob - starts[idx], 0.0, L[idx])
    k = kind[idx]
    th = TH0[idx] + SG[idx] * loc / R[idx]
    radial = np.column_stack([np.cos(th), np.sin(th)])
    xy = np.where((k == 0)[:, None], P0[idx] + loc[:, None] * U[idx], P0[idx] + R[idx][:, None] * radial)
    tang = np.where((k == 0)[:, None], U[idx], SG[idx][:, None] * np.column_stack([-np.sin(th), np.cos(th)]))
    curv = np.where(k == 1, 1.0 / R[idx], 0.0)
    dw = DW[idx]
    xy[dw] = last_xy[idx[dw]]
    tang[dw] = 0.0
    vel = v[:, None] * tang
    acc = a_t[:, None] * tang - (v**2 * curv)[:, None] * np.where((k == 1)[:, None], radial, 0.0)
    frac = np.where(L[idx] > 0, loc / np.where(L[idx] > 0, L[idx], 1.0), 0.0)
    prog_s = PS0[idx] + frac * (PS1[idx] - PS0[idx])
    del n
    return xy, vel, acc, prog_s


def plan_program(program: Program, params, config: PlannerConfig | None = None, *,
                 travel_check: bool = True) -> Plan:
    """Plan a program (in table coordinates) into a reference at the servo rate.

    plan = plan_program(program, params, PlannerConfig(kind="scurve"))

    Parameters
    ----------
    program : Program
        Blocks in table coordinates, m (see :func:`twin.gcode.load_program`).
    params : GantryParams
        The machine: servo period, travel and the drives' top speeds.
    config : PlannerConfig, optional
        Profile kind and limits (default: trapezoid, 500 mm/s^2).
    travel_check : bool
        Refuse a program whose programmed geometry leaves the travel (default).

    Returns
    -------
    Plan

    Raises
    ------
    PathError
        ``FILE:LINE: ...`` for the first block that leaves the travel.
    TwinError
        For a program with no motion or one longer than an hour.
    """

    cfg = config or PlannerConfig()
    T = params.sim.servo_period_s
    geometry = program.geometry()
    if travel_check:
        travel = ((params.x.travel_min_m, params.x.travel_max_m), (params.y.travel_min_m, params.y.travel_max_m))
        check_travel_geometry(geometry, travel)
    lim = machine_limits(params, cfg)
    pieces = _pieces(program, cfg.tolerance_m)
    if not any(p.seg is not None for p in pieces):
        b = program.blocks[0]
        raise GcodeError(program.source, b.line, f"the program's moves are too short to plan (the longest is "
                         f"{max(g.length_m for g in geometry.segments):.3g} m); expected a move of a resolvable length")
    stop, phi = _classify(pieces, program.blocks)
    clamped = _limits(pieces, lim, cfg, program.blocks, phi)
    vj = _passes(pieces, _junctions(pieces, stop, phi, lim, T), cfg.lookahead)
    table, total = _phase_table(pieces, vj, cfg)
    if total > MAX_PATH_S:
        raise TwinError(f"{program.source}: the program takes {total:.4g} s; expected at most {MAX_PATH_S:g} s")
    d0, d1 = DWELL_S
    n0 = int(math.ceil(d0 / T - 1e-9))
    n_move = int(math.ceil(total / T - 1e-9))
    n_end = int(math.ceil(d1 / T - 1e-9))
    n = n0 + n_move + n_end + 1
    t = np.arange(n) * T
    tm = np.clip(t - n0 * T, 0.0, total)
    s, v, a, idx = _evaluate(pieces, table, tm)
    xy, vel, acc, prog_s = _place(pieces, s, v, a, idx)
    rest = (t < n0 * T) | (t - n0 * T >= total)
    start = program.start_xy_m
    vel[rest] = 0.0
    acc[rest] = 0.0
    xy[t < n0 * T] = start
    if np.any(t - n0 * T >= total):
        xy[t - n0 * T >= total] = program.end_xy_m
    block_of_piece = np.array([p.block for p in pieces])
    block_index = np.where(rest, -1, block_of_piece[idx])
    planned = Geometry(tuple(p.seg for p in pieces if p.seg is not None), source=program.source)
    feeds = [b.feed_m_s for b in program.blocks if b.feed_m_s]
    ref = Reference(kind="program", t_s=t, xy_m=xy, v_m_s=vel, a_m_s2=acc, s_m=prog_s, size_m=geometry.length_m,
                    feed_m_s=max(feeds) if feeds else float(min(lim.speed_m_s)), accel_m_s2=cfg.accel_m_s2,
                    start_xy_m=start, servo_period_s=T, move_start_s=n0 * T, move_end_s=n0 * T + total,
                    geometry=geometry)
    return Plan(program=program, reference=ref, planned=planned, config=cfg, limits=lim, block_index=block_index,
                cycle_time_s=float(total), clamped_feeds=tuple(clamped), n_pieces=len(pieces))
