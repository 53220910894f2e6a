"""Closed loop on the twin: a runtime controller at the servo rate against the physics.

Per servo tick ``k`` (time ``t_k = k T``): the encoders are sampled, the
controller computes ``u_k`` from them and the reference at ``t_k``, and the
command is held (zero-order hold) over ``[t_k, t_{k+1})`` while MuJoCo takes
``T / h`` physics steps. A machine's ``command_delay_s`` (computation, DAC,
amplifier) delays it on its way to the drive, inside the twin's tick
(:mod:`twin.machine.drive`). A controller that reads the reference ahead
(one with ``prepare(reference, servo_period_s)``: the contouring controllers)
is handed the whole path once, before the first tick.

Never imports python-control or Rerun.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from twin.errors import SimulationError, TwinError
from twin.machine.params import GantryParams
from twin.machine.sim import Twin
from twin.paths import Reference


class RuntimeController(Protocol):
    """What the runner calls once per servo tick."""

    def reset(self) -> None: ...

    def __call__(self, theta_meas_rad, theta_ref_rad, omega_ref_rad_s=None, out=None) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One closed-loop run, sampled at the servo ticks (arrays of N rows).

    Attributes
    ----------
    t_s : (N,) ndarray
        Tick times, s.
    ref_xy_m : (N, 2) ndarray
        Reference tool positions, m.
    xy_m : (N, 2) ndarray
        Actual tool positions at the tick, m: the carriages with the cyclic
        lead error and the out-of-squareness (what every metric scores).
    theta_rad : (N, 2) ndarray
        True rotor angles, rad.
    theta_meas_rad : (N, 2) ndarray
        Feedback readings (quantised, noisy) the controller saw, rad at the
        motor: the motor encoders, or the linear scales at the nominal lead.
    omega_rad_s : (N, 2) ndarray
        True rotor speeds, rad/s.
    u_v : (N, 2) ndarray
        The controller's commands after saturation (the DAC's output over
        ``[t_k, t_{k+1})``), V; the drive sees them ``command_delay_s`` later.
    u_demand_v : (N, 2) ndarray
        Commands the controller asked for (before the actuator's limit), V.
    controller : str
        Name of the controller.
    path : Reference
        The reference path.
    carriage_m : (N, 2) ndarray or None
        Carriage positions along their own guides, m (what a linear scale
        reads; differs from ``xy_m`` by the out-of-squareness).
    feedback_m : (N, 2) ndarray or None
        ``theta_meas_rad`` as a position at the nominal lead, m: where the
        controller believes each axis is.
    """

    t_s: np.ndarray
    ref_xy_m: np.ndarray
    xy_m: np.ndarray
    theta_rad: np.ndarray
    theta_meas_rad: np.ndarray
    omega_rad_s: np.ndarray
    u_v: np.ndarray
    u_demand_v: np.ndarray
    controller: str
    path: Reference = field(repr=False)
    command_limit_v: float = 10.0
    carriage_m: np.ndarray | None = field(default=None, repr=False)
    feedback_m: np.ndarray | None = field(default=None, repr=False)

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def xy_mm(self) -> np.ndarray:
        """Tool positions, mm (the edge unit of :attr:`xy_m`)."""
        return self.xy_m * 1e3

    @property
    def ref_xy_mm(self) -> np.ndarray:
        """Reference positions, mm."""
        return self.ref_xy_m * 1e3

    @property
    def error_xy_m(self) -> np.ndarray:
        """Tracking error, actual minus reference, m."""
        return self.xy_m - self.ref_xy_m

    @property
    def saturated_fraction(self) -> float:
        """Fraction of ticks in which either command was at the limit."""
        lim = self.command_limit_v
        return float(np.mean(np.any(np.abs(self.u_demand_v) >= lim, axis=1)))


def _start(controller: RuntimeController, path: Reference, servo_period_s: float) -> None:
    """Reset the controller; one that reads the reference ahead (``prepare``) gets the whole path once."""
    controller.reset()
    prepare = getattr(controller, "prepare", None)
    if prepare is not None:
        prepare(path, servo_period_s)


def run_closed_loop(
    params: GantryParams,
    controller: RuntimeController,
    path: Reference,
    *,
    name: str = "controller",
    seed: int | None = 0,
    twin: Twin | None = None,
) -> Trajectory:
    """Run ``controller`` on the twin along ``path``.

    traj = run_closed_loop(params, controller, path, name="pole-placement", seed=0)

    Parameters
    ----------
    params : GantryParams
        The machine.
    controller : RuntimeController
        Called once per tick with the encoder angles (rad), the reference
        rotor angles (rad) and reference rotor speeds (rad/s); returns volts.
    path : Reference
        Reference in table coordinates, sampled at the servo period.
    name : str
        The controller's name, kept in the trajectory.
    seed : int or None
        Encoder-noise seed (same seed, same run, bit for bit).
    twin : Twin, optional
        A twin to reuse (reset here); built from ``params`` if not given.

    Returns
    -------
    Trajectory
    """

    T = params.sim.servo_period_s
    if abs(path.servo_period_s - T) > 1e-12:
        raise TwinError(f"the path is sampled every {path.servo_period_s} s but the servo period is {T} s")
    tw = twin if twin is not None else Twin(params, seed=seed)
    tw.reset(seed)
    start_rad = np.asarray(path.start_xy_m) / np.array([params.x.m_per_rad, params.y.m_per_rad])
    tw.set_state(start_rad)
    _start(controller, path, T)

    n = path.n_samples
    r = np.array([params.x.m_per_rad, params.y.m_per_rad])
    theta_ref = path.xy_m / r
    omega_ref = path.v_m_s / r
    lim = params.drive.command_limit_v

    # Hot path (Twin.run_ticks): per tick one state copy, one controller call and one mj_step of T/h steps;
    # the state is logged as whole rows and split after.
    nq = tw.model.nq
    state = np.empty((n, nq + tw.model.nv))
    theta_meas = np.empty((n, 2))
    u_dem = np.empty((n, 2))
    try:
        tw.run_ticks(controller, theta_ref, omega_ref, state, theta_meas, u_dem)
    except SimulationError as exc:
        k = exc.tick
        th = state[k, tw.rotor_qpos_index]
        om = state[k, nq + tw.rotor_qvel_index]
        raise SimulationError(
            f"{name} on the {path.kind} path: {exc}; last good state at t = {path.t_s[k]:.4f} s: "
            f"theta = ({th[0]:.6g}, {th[1]:.6g}) rad, omega = ({om[0]:.6g}, {om[1]:.6g}) rad/s, "
            f"command = ({u_dem[k, 0]:.4g}, {u_dem[k, 1]:.4g}) V"
        ) from None
    qlog, vlog = state[:, :nq], state[:, nq:]
    xy = tw.tool_xy_m(qlog)
    theta = qlog[:, tw.rotor_qpos_index]
    omega = vlog[:, tw.rotor_qvel_index]
    u_applied = np.clip(u_dem, -lim, lim)  # the DAC's output (the drive sees it command_delay_s later)
    return Trajectory(
        t_s=np.array(path.t_s),
        ref_xy_m=np.array(path.xy_m),
        xy_m=xy,
        theta_rad=theta,
        theta_meas_rad=theta_meas,
        omega_rad_s=omega,
        u_v=u_applied,
        u_demand_v=u_dem,
        controller=name,
        path=path,
        command_limit_v=lim,
        carriage_m=tw.carriage_xy_m(qlog),
        feedback_m=theta_meas * r,
    )
