"""The servo ticks' loops: per tick the feedback read, the controller called, its command held one period.

run_ticks(tw, generic, controller, theta_ref_rad, omega_ref_rad_s, state_log, theta_meas, u_demand)

:meth:`twin.machine.sim.Twin.run_ticks` is this function. Three loops, the same numbers bit for bit
(:meth:`Twin.read_feedback` then :meth:`Twin.tick`, in that order, every tick):

- **generic**: a machine with a tick plan, dynamic friction or linear scales, or a :class:`Twin` subclass
  with its own ``read_feedback``/``tick``, calls them;
- **fused**: the common machine (motor encoders, static friction) with the two inlined;
- **fused on floats**: the same, for a controller with ``step_floats`` (the runtime state feedback and
  servo loop): the controller takes and returns plain floats, the references are flat lists, and the
  feedback and commands are logged as flat lists of floats.

The fused loops log the state as the bytes of ``qpos`` and ``qvel`` (two ``tobytes`` calls, 0.2 us,
where ``mj_getState`` into a row costs 0.5-0.7 us through the bindings). What is logged in Python is
written into the arrays every :data:`_CHUNK` ticks and when the loop ends, by an error too: the rows up to
the failing tick are there for the caller to read.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twin.errors import SimulationError

__all__ = ["run_ticks"]


def run_ticks(tw, generic: bool, controller, theta_ref_rad: np.ndarray, omega_ref_rad_s: np.ndarray,
              state_log: np.ndarray, theta_meas: np.ndarray, u_demand: np.ndarray) -> None:
    """The loop of :meth:`twin.machine.sim.Twin.run_ticks` (which documents it); ``generic`` when the twin
    needs its own ``read_feedback`` and ``tick`` called."""
    fast = getattr(controller, "step_floats", None)
    if fast is not None and getattr(type(controller), "_floats_call", None) is not type(controller).__call__:
        fast = None  # a subclass with its own __call__: that is what is called
    if theta_meas.dtype != np.float64 or u_demand.dtype != np.float64:
        fast = None  # the arrays loop hands the controller what such a log holds (float32, say), as it always did
    tick = [0]  # the tick being run, for the error
    try:
        if generic:
            _generic(tw, controller, theta_ref_rad, omega_ref_rad_s, state_log, theta_meas, u_demand, tick)
        elif fast is not None:
            _fused_floats(tw, fast, theta_ref_rad, omega_ref_rad_s, state_log, theta_meas, u_demand, tick)
        else:
            _fused(tw, controller, theta_ref_rad, omega_ref_rad_s, state_log, theta_meas, u_demand, tick)
    except SimulationError as exc:
        exc.tick = tick[0]
        raise


def _generic(tw, controller, theta_ref, omega_ref, state_log, theta_meas, u_demand, tick) -> None:
    m, d = tw.model, tw.data
    spec = mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL
    get_state, read, step = mujoco.mj_getState, tw.read_feedback, tw.tick
    for k, (s_row, meas_row, ref_row, wref_row, u_row) in enumerate(
            zip(state_log, theta_meas, theta_ref, omega_ref, u_demand)):
        tick[0] = k
        get_state(m, d, s_row, spec)
        controller(read(meas_row), ref_row, wref_row, out=u_row)
        step(u_row)


_CHUNK = 4096
"""Ticks logged in Python (bytes, lists of floats) before they are written into the arrays: the logs of a long
run (a part program of minutes) stay about 1 MB, and the loop pays one write per chunk."""


class _States:
    """The state at each tick as bytes (qpos then qvel), written into ``state_log``'s rows chunk by chunk."""

    def __init__(self, d: mujoco.MjData, state_log: np.ndarray) -> None:
        self.chunks: list[bytes] = []
        self.add = self.chunks.append
        self.qpos, self.qvel = d.qpos.tobytes, d.qvel.tobytes  # live views: MjData's buffers never move
        self.log = state_log

    def write(self, start: int) -> None:
        """The rows logged since the last write, into ``state_log`` from row ``start``."""
        if self.chunks:
            rows = np.frombuffer(b"".join(self.chunks), dtype=np.float64).reshape(-1, self.log.shape[1])
            self.log[start:start + len(rows)] = rows
            self.chunks.clear()


def _write_pairs(flat: list[float], out: np.ndarray, start: int) -> None:
    """A flat list of x, y floats into ``out``'s rows from ``start``; the list emptied."""
    if flat:
        out[start:start + len(flat) // 2] = np.array(flat).reshape(-1, 2)
        flat.clear()


class _Warnings:
    """Every warning counter of MjData, live, against the counts already looked at: one comparison of two
    memoryviews (30 ns) finds any new warning, and only then are the fatal ones read (0.4 us)."""

    def __init__(self, tw) -> None:
        counts = tw.data.warning.number
        self.counts, self.seen = counts, np.zeros_like(counts)
        self.now, self.before = memoryview(counts), memoryview(self.seen)
        self.t_start, self.h_tick = tw.data.time, tw._nstep * tw.model.opt.timestep

    def check(self, tw, k: int) -> None:
        for w in tw._warning_stats:
            if w.number:
                tw._raise_diverged(self.t_start + k * self.h_tick, tw._nstep)
        self.seen[:] = self.counts  # a warning that is not fatal: not looked at again until another comes


def _loop_locals(tw, state_log: np.ndarray) -> tuple:
    """What both fused loops read per tick, as they hold it in local variables: the model and data, MjData's
    qpos and ctrl as memoryviews (item access 40 ns, numpy's 70-90), the encoders' indices, counts per rad and
    rad per count, the actuators each command feeds, the steps per tick and ``mj_step``, the noise stream
    and where it stands, the state and warning loggers and their bound methods."""
    d = tw.data
    states, warn = _States(d, state_log), _Warnings(tw)
    return (tw.model, d, memoryview(d.qpos), memoryview(tw._ctrl_view), tw._iqx, tw._iqy, *tw._fb_counts,
            *tw._fb_rad_per_count, tw._from_x, tw._from_y, tw._nstep, mujoco.mj_step, tw._noisy, tw._noise,
            tw._noise_i, states, warn, states.add, states.qpos, states.qvel, warn.now, warn.before)


def _fused_floats(tw, fast, theta_ref, omega_ref, state_log, theta_meas, u_demand, tick) -> None:
    (m, d, q, c, iqx, iqy, cx, cy, rx, ry, from_x, from_y, nstep, step, noisy, noise, ni, states, warn,
     add_state, qpos, qvel, now, before) = _loop_locals(tw, state_log)
    meas_log, u_log = [], []  # flat: x, y of each tick (a list of floats converts 2.5 times faster than of tuples)
    add_meas, add_u = meas_log.append, u_log.append
    refs_all, start = np.hstack((theta_ref, omega_ref)), 0
    try:
        for start in range(0, len(refs_all), _CHUNK):
            refs = iter(refs_all[start:start + _CHUNK].ravel().tolist())
            for r_x, r_y, wr_x, wr_y in zip(refs, refs, refs, refs):
                # The feedback's lines are _fused's too, inlined in both: a call per tick would cost 0.1 us.
                add_state(qpos())
                add_state(qvel())
                nx = q[iqx] * cx
                ny = q[iqy] * cy
                if noisy:
                    if ni >= len(noise):
                        noise, ni = tw._noise_block(), 0
                    nx += noise[ni]
                    ny += noise[ni + 1]
                    ni += 2
                mx = round(nx) * rx
                my = round(ny) * ry
                add_meas(mx)
                add_meas(my)
                ux, uy = fast(mx, my, r_x, r_y, wr_x, wr_y)
                add_u(ux)
                add_u(uy)
                for i in from_x:
                    c[i] = ux
                for i in from_y:
                    c[i] = uy
                step(m, d, nstep)
                if now != before:
                    warn.check(tw, start + len(meas_log) // 2 - 1)
            states.write(start)
            _write_pairs(meas_log, theta_meas, start)
            _write_pairs(u_log, u_demand, start)
    finally:
        tw._noise, tw._noise_i = noise, ni  # the noise stream goes on from here in the next run
        # The tick that failed: its feedback was logged before the controller was called (the lists still hold
        # its chunk); the command is logged after, so it does not count a tick whose controller raised.
        tick[0] = start + max(len(meas_log) // 2 - 1, 0)
        states.write(start)
        _write_pairs(meas_log, theta_meas, start)
        _write_pairs(u_log, u_demand, start)


def _fused(tw, controller, theta_ref, omega_ref, state_log, theta_meas, u_demand, tick) -> None:
    (m, d, q, c, iqx, iqy, cx, cy, rx, ry, from_x, from_y, nstep, step, noisy, noise, ni, states, warn,
     add_state, qpos, qvel, now, before) = _loop_locals(tw, state_log)
    k = start = 0
    n = len(theta_ref)
    try:
        for start in range(0, n, _CHUNK):
            end = start + _CHUNK
            for k, (meas_row, ref_row, wref_row, u_row) in enumerate(
                    zip(theta_meas[start:end], theta_ref[start:end], omega_ref[start:end], u_demand[start:end]), start):
                add_state(qpos())
                add_state(qvel())
                nx = q[iqx] * cx
                ny = q[iqy] * cy
                if noisy:
                    if ni >= len(noise):
                        noise, ni = tw._noise_block(), 0
                    nx += noise[ni]
                    ny += noise[ni + 1]
                    ni += 2
                meas_row[0] = round(nx) * rx
                meas_row[1] = round(ny) * ry
                controller(meas_row, ref_row, wref_row, out=u_row)
                ux, uy = u_row.tolist()
                for i in from_x:
                    c[i] = ux
                for i in from_y:
                    c[i] = uy
                step(m, d, nstep)
                if now != before:
                    warn.check(tw, k)
            states.write(start)
    finally:
        tw._noise, tw._noise_i = noise, ni
        tick[0] = k
        states.write(start)
