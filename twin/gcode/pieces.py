"""The look-ahead planner's path (steps 1 to 4 of :mod:`twin.gcode.planner`): pieces, speed limits, junction speeds.

pieces = _pieces(program, tolerance_m); stop, phi = _classify(pieces, program.blocks)

Every move becomes a :class:`Piece` (a line or an arc; runs of collinear G1
lines merged within G64 Q, line-line corners in G64 blended by a tangent
arc within P); each piece gets its speed, tangential acceleration and jerk
limits; each junction its speed, from the pieces around it and from the
backward, forward and look-ahead passes. Everything here is SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from twin.gcode.blocks import Block, Program
from twin.gcode.limits import MachineLimits, PlannerConfig
from twin.gcode.profile import reach_m_s
from twin.paths.segments import Arc, Line

KINK_RAD = 0.01
"""Largest turn at a non-blended junction that is passed without stopping, rad (0.57 deg)."""
KINK_RESERVE = 0.1
"""Fraction of the acceleration limit kept for the velocity step at such a kink."""
TANGENTIAL_SHARE = 0.5
"""Share of the acceleration limit for the tangential acceleration on arcs (LinuxCNC tp: 0.5)."""
_TANGENT_RAD = 1e-9


# --- pieces --------------------------------------------------------------------------------


@dataclass(eq=False)
class Piece:
    """One element of the planned path (a programmed move, a trimmed line, a blend, a dwell)."""

    seg: Line | Arc | None  # None: a dwell
    block: int  # index of the program block it belongs to
    feed_m_s: float | None  # None: rapid
    prog_s0: float  # programmed arc length at its start and end, m
    prog_s1: float
    dwell_s: float = 0.0
    kind: str = "move"  # "move", "blend", "dwell"
    vmax: float = 0.0
    a_t: float = 0.0
    j_t: float | None = None

    @property
    def length_m(self) -> float:
        return 0.0 if self.seg is None else self.seg.length_m


def _turn(u: np.ndarray, w: np.ndarray) -> float:
    """Angle between two unit directions, rad (0 = straight on)."""
    return math.atan2(abs(u[0] * w[1] - u[1] * w[0]), float(u @ w))


def _merge_naive(blocks: Sequence[Block], moves: list[Piece]) -> list[Piece]:
    """LinuxCNC's naive-CAM detector: runs of G1 lines within G64 Q of their chord become one line."""
    out: list[Piece] = []
    i = 0
    while i < len(moves):
        p = moves[i]
        b = blocks[p.block]
        q = b.naive_tolerance_m
        if p.kind != "move" or not isinstance(p.seg, Line) or p.feed_m_s is None or b.mode != "G64" or not q:
            out.append(p)
            i += 1
            continue
        j = i
        while j + 1 < len(moves):
            n = moves[j + 1]
            nb = blocks[n.block]
            if (n.kind != "move" or not isinstance(n.seg, Line) or n.feed_m_s != p.feed_m_s or nb.mode != "G64"
                    or nb.naive_tolerance_m != q):
                break
            a, c = p.seg.start_m, n.seg.end_m
            chord = c - a
            L = math.hypot(*chord)
            if L == 0.0:
                break
            u = chord / L
            pts = np.array([moves[k].seg.end_m for k in range(i, j + 1)])
            rel = pts - a
            along = rel @ u
            off = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
            if np.any(off > q) or np.any(along < 0.0) or np.any(along > L) or np.any(np.diff(along) < 0.0):
                break
            j += 1
        if j == i:
            out.append(p)
        else:
            seg = Line(p.seg.start_m, moves[j].seg.end_m, line=p.seg.line, kind="G1")
            out.append(Piece(seg, p.block, p.feed_m_s, p.prog_s0, moves[j].prog_s1))
        i = j + 1
    return out


def _blend(a: Piece, b: Piece, tol: float, a_avail: float, b_avail: float):
    """The blend arc of a line-line corner within ``tol``: (trim of a, trim of b, Arc) or None."""
    u, w = a.seg.unit, b.seg.unit
    phi = _turn(u, w)
    if phi <= _TANGENT_RAD or phi >= math.pi - 1e-6:
        return None
    half = 0.5 * phi
    # Deviation of the tangent arc from the corner: r (1/cos(phi/2) - 1) = tol; 1 - cos(h) = 2 sin(h/2)^2
    # keeps a nearly straight corner (a CAM post's rounding) from dividing by zero.
    r = tol * math.cos(half) / (2.0 * math.sin(0.5 * half) ** 2) if math.isfinite(tol) else math.inf
    t = min(r * math.tan(half), 0.5 * a_avail, 0.5 * b_avail)
    r = t / math.tan(half)
    if r < 1e-9 or t < 1e-12:
        return None
    corner = a.seg.end_m
    p0 = corner - t * u
    p1 = corner + t * w
    left = u[0] * w[1] - u[1] * w[0] > 0.0  # turning left: the centre is to the left
    n = np.array([-u[1], u[0]]) if left else np.array([u[1], -u[0]])
    center = p0 + r * n
    arc = Arc.through(p0, p1, center, "ccw" if left else "cw", line=a.seg.line, kind="blend")
    if abs(arc.sweep_rad) > math.pi:  # rounding put the end just behind the start
        return None
    return t, arc


def _pieces(program: Program, tol_default: float) -> list[Piece]:
    blocks = program.blocks
    geo_s = 0.0
    moves: list[Piece] = []
    for k, b in enumerate(blocks):
        if b.kind == "G4":
            moves.append(Piece(None, k, None, geo_s, geo_s, dwell_s=b.dwell_s, kind="dwell"))
            continue
        seg = b.segment
        if seg is None:
            continue
        L = seg.length_m
        moves.append(Piece(seg, k, b.feed_m_s, geo_s, geo_s + L))
        geo_s += L
    moves = _merge_naive(blocks, moves)
    # Blends at line-line corners in G64.
    out: list[Piece] = []
    trim_start = 0.0  # how much of the current line's start a previous blend took
    for i, p in enumerate(moves):
        nxt = moves[i + 1] if i + 1 < len(moves) else None
        cur = p
        if trim_start > 0.0:
            s0 = cur.seg.start_m + trim_start * cur.seg.unit
            cur = Piece(Line(s0, cur.seg.end_m, line=cur.seg.line, kind=cur.seg.kind), cur.block, cur.feed_m_s,
                        cur.prog_s0 + trim_start * (cur.prog_s1 - cur.prog_s0) / p.seg.length_m, cur.prog_s1)
        trim_start = 0.0
        bl = None
        b = blocks[p.block]
        if (nxt is not None and isinstance(p.seg, Line) and isinstance(nxt.seg, Line) and p.feed_m_s is not None
                and nxt.feed_m_s is not None and b.mode == "G64" and blocks[nxt.block].mode == "G64"):
            tol = tol_default if b.tolerance_m is None else b.tolerance_m
            # The blend may use up to half of each line that is not taken by the blend at its other end.
            bl = _blend(cur, nxt, tol, 2.0 * min(cur.seg.length_m, 0.5 * p.seg.length_m), nxt.seg.length_m)
        if bl is None:
            out.append(cur)
            continue
        t, arc = bl
        e0 = cur.seg.end_m - t * cur.seg.unit
        frac = (cur.seg.length_m - t) / cur.seg.length_m
        ps_mid = cur.prog_s0 + frac * (cur.prog_s1 - cur.prog_s0)
        if cur.seg.length_m - t > 1e-12:
            out.append(Piece(Line(cur.seg.start_m, e0, line=cur.seg.line, kind=cur.seg.kind), cur.block, cur.feed_m_s,
                             cur.prog_s0, ps_mid))
        nxt_ps = nxt.prog_s0 + t * (nxt.prog_s1 - nxt.prog_s0) / nxt.seg.length_m
        out.append(Piece(arc, cur.block, min(cur.feed_m_s, nxt.feed_m_s), ps_mid, nxt_ps, kind="blend"))
        trim_start = t
    return [p for p in out if p.kind == "dwell" or p.length_m > 1e-12]


# --- speed limits and junction speeds ---------------------------------------------------


def _classify(pieces: list[Piece], blocks) -> tuple[np.ndarray, np.ndarray]:
    """Per junction (n + 1): whether the machine stops there, and the turn angle where it does not (rad)."""
    n = len(pieces)
    stop = np.ones(n + 1, dtype=bool)
    phi = np.zeros(n + 1)
    for i in range(1, n):
        a, b = pieces[i - 1], pieces[i]
        if a.seg is None or b.seg is None or a.feed_m_s is None or b.feed_m_s is None:
            continue  # dwells and rapids stop
        if blocks[a.block].mode == "G61.1" and a.kind != "blend" and b.kind != "blend":
            continue
        turn = _turn(a.seg.end_tangent, b.seg.start_tangent)
        if turn > KINK_RAD:
            continue
        stop[i] = False
        phi[i] = turn if turn > _TANGENT_RAD else 0.0
    return stop, phi


def _limits(pieces: list[Piece], lim: MachineLimits, cfg: PlannerConfig, blocks, phi: np.ndarray) -> list[tuple]:
    """Per-piece speed, tangential acceleration and jerk limits; returns the clamped feeds.

    A piece next to a kink keeps :data:`KINK_RESERVE` of the acceleration for the kink's velocity step.
    """
    V, J = lim.speed_m_s, lim.jerk_m_s3
    scurve = cfg.kind == "scurve"
    clamped = []

    def along(limit, u) -> float:  # the largest tangential value keeping every axis within its limit
        return min(limit[0] / u[0] if u[0] > 0 else math.inf, limit[1] / u[1] if u[1] > 0 else math.inf)

    for i, p in enumerate(pieces):
        if p.seg is None:
            continue
        share = (1.0 - KINK_RESERVE) if (phi[i] > 0 or phi[i + 1] > 0) else 1.0
        A = (lim.accel_m_s2[0] * share, lim.accel_m_s2[1] * share)
        if isinstance(p.seg, Line):
            u = (abs(float(p.seg.unit[0])), abs(float(p.seg.unit[1])))
            v_dir = along(V, u)
            p.a_t = along(A, u)
            p.j_t = along(J, u) if scurve else None
            speed_cap = v_dir
        else:
            speed_cap = min(V)
            p.a_t = TANGENTIAL_SHARE * min(A)
            a_n = math.sqrt(1.0 - TANGENTIAL_SHARE**2) * min(A)
            v_dir = min(speed_cap, math.sqrt(a_n * p.seg.radius_m))
            p.j_t = min(J) if scurve else None
        if p.feed_m_s is None:
            want = cfg.rapid_m_s if cfg.rapid_m_s is not None else math.inf
        else:
            want = p.feed_m_s
        if p.feed_m_s is not None and want > speed_cap * (1 + 1e-12) and p.kind == "move":
            clamped.append((blocks[p.block].line, want, speed_cap))
        p.vmax = min(want, v_dir)
    return clamped


def _junctions(pieces: list[Piece], stop: np.ndarray, phi: np.ndarray, lim: MachineLimits, T: float) -> np.ndarray:
    """Upper bound of the speed at each junction (n + 1 values; 0 at the ends and at stops)."""
    vj = np.zeros(len(pieces) + 1)
    a_min = float(min(lim.accel_m_s2))
    for i in np.flatnonzero(~stop):
        v = min(pieces[i - 1].vmax, pieces[i].vmax)
        if phi[i] > 0.0:
            # The direction steps by phi within one servo period: keep v * phi / T within the reserve.
            v = min(v, KINK_RESERVE * a_min * T / phi[i])
        vj[i] = v
    return vj


def _passes(pieces: list[Piece], vj: np.ndarray, lookahead: int) -> np.ndarray:
    n = len(pieces)
    if n == 0:  # a program whose moves are all of zero length
        return vj
    lookahead = min(lookahead, n)  # a queue longer than the program sees what a queue of the whole program sees
    L = np.array([p.length_m for p in pieces])
    a = np.array([p.a_t if p.seg is not None else math.inf for p in pieces])
    jt = np.array([p.j_t if p.j_t is not None else math.inf for p in pieces])
    # The queue: from junction i the machine must be able to stop within pieces i .. i + lookahead - 1,
    # with the smallest acceleration (and jerk) among them.
    k = np.minimum(np.arange(n) + lookahead, n)
    cum = np.concatenate([[0.0], np.cumsum(L)])
    S = cum[k] - cum[:n]
    pad = np.full(lookahead - 1, np.inf)
    a_w = sliding_window_view(np.concatenate([a, pad]), lookahead).min(axis=1)
    j_w = sliding_window_view(np.concatenate([jt, pad]), lookahead).min(axis=1)
    for i in range(n):
        if math.isfinite(a_w[i]) and vj[i] > 0.0:
            vj[i] = min(vj[i], reach_m_s(0.0, float(S[i]), float(a_w[i]), float(j_w[i]) if math.isfinite(j_w[i]) else None))
    for i in range(n - 1, -1, -1):  # backward: decelerate into every junction
        p = pieces[i]
        if p.seg is None:
            vj[i] = 0.0
            continue
        vj[i] = min(vj[i], reach_m_s(vj[i + 1], p.length_m, p.a_t, p.j_t))
    for i in range(n):  # forward: accelerate out of every junction
        p = pieces[i]
        if p.seg is None:
            continue
        vj[i + 1] = min(vj[i + 1], reach_m_s(vj[i], p.length_m, p.a_t, p.j_t))
    return vj
