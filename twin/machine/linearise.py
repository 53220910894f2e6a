"""The twin linearised at rest with friction off: the physical model and the reduced, eq. 17-shaped one.

``mjd_transitionFD`` gives the discrete transition of one physics step on the
full state (joint positions, speeds, PI activations). :func:`full_model` is
its continuous form (the matrix logarithm of the zero-order-hold block divided
by the step). :func:`linearise` reduces it to the paper's four states by modal
truncation: the slow invariant subspace (per axis the integrator and the
drive pole) is kept, the axial modes (hundreds of Hz) are dropped, and the
result is written in the rotor's speed and angle. Never imports
python-control or Rerun.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from controllers.states import INPUTS, STATES
from twin.errors import SimulationError
from twin.machine.drivetrain import friction_at_motor
from twin.machine.linear import paper_model
from twin.machine.params import GantryParams
from twin.machine.sim import Twin


@dataclass(frozen=True)
class FullModel:
    """The physical linearisation: ``ẋ = A x + B u``, ``y = C x`` (continuous, SI, u in V).

    Attributes
    ----------
    A, B, C : ndarray
        (n, n), (n, 2), (2, n); ``C`` reads what the controller sees (motor
        encoder or scale, in motor radians).
    states : tuple of str
        State names with units: joint positions, then speeds, then PI activations.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...] = INPUTS
    outputs: tuple[str, ...] = ("feedback_x_rad", "feedback_y_rad")

    def to_dict(self) -> dict[str, Any]:
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(), "states": list(self.states),
                "inputs": list(self.inputs), "outputs": list(self.outputs)}


def _transition(params: GantryParams, eps: float):
    """One physics step at rest, friction and backlash off: (twin, A_d, B_d) with B_d per input (u_x, u_y)."""
    tw = Twin(params.without_friction().without_noise().without_backlash(), seed=0)
    m, d = tw.model, tw.data
    m.opt.noslip_iterations = 0
    nx = 2 * m.nv + m.na
    A = np.zeros((nx, nx))
    B = np.zeros((nx, m.nu))
    mujoco.mj_forward(m, d)
    mujoco.mjd_transitionFD(m, d, eps, True, A, B, None, None)
    return tw, A, B @ tw.ctrl_matrix


def _continuous(A_d: np.ndarray, B_d: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    import scipy.linalg

    n = A_d.shape[0]
    M = np.eye(n + B_d.shape[1])
    M[:n, :n] = A_d
    M[:n, n:] = B_d
    with warnings.catch_warnings():
        # SciPy's own error estimate is pessimistic with the integrators' unit eigenvalues: checked below.
        warnings.simplefilter("ignore", RuntimeWarning)
        L = scipy.linalg.logm(M).real
    if not np.max(np.abs(scipy.linalg.expm(L) - M)) <= 1e-8 * np.max(np.abs(M)):
        raise SimulationError("the twin's one-step transition has no real matrix logarithm; expected a stable, "
                              "resolved physics step: check [sim] timestep_s against the machine's fastest mode")
    L /= h
    return L[:n, :n], L[:n, n:]


def _state_names(tw) -> tuple[str, ...]:
    m = tw.model
    pos, vel = [None] * m.nv, [None] * m.nv
    for ax, i in (("x", 0), ("y", 1)):
        pos[tw.rotor_qvel_index[i]], vel[tw.rotor_qvel_index[i]] = f"theta_{ax}_rad", f"omega_{ax}_rad_s"
        if not tw.params.axis(ax).rigid_screw:
            pos[tw.carriage_qvel_index[i]], vel[tw.carriage_qvel_index[i]] = f"{ax}_carriage_m", f"v_{ax}_m_s"
    acts = [f"{m.actuator(i).name}_v_s" for i in range(m.nu) if m.actuator_actadr[i] >= 0]
    return tuple(pos + vel + acts)


def full_model(params: GantryParams | None = None, *, eps: float = 1e-9) -> FullModel:
    """The physical linearisation at rest, friction and backlash off, continuous.

    full = full_model(params)
    """
    base = params if params is not None else GantryParams()
    tw, A_d, B_d = _transition(base, eps)
    A, B = _continuous(A_d, B_d, tw.timestep_s)
    n = A.shape[0]
    C = np.zeros((2, n))
    for i, ax in enumerate((base.x, base.y)):
        if ax.feedback == "scale":
            C[i, tw.carriage_qvel_index[i]] = tw._carriage_gain[i] / ax.m_per_rad  # carriage at the nominal lead
        else:
            C[i, tw.rotor_qvel_index[i]] = 1.0
    return FullModel(A=A, B=B, C=C, states=_state_names(tw))


def linearise(params: GantryParams | None = None, *, eps: float = 1e-9) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The twin's reduced linear model at rest with friction off: the paper's states, from MuJoCo's derivatives.

    A, B, C, D = linearise(params)

    Parameters
    ----------
    params : GantryParams, optional
        The machine (default: the paper's). Friction and backlash are switched off first.
    eps : float
        Finite-difference step of ``mjd_transitionFD``.

    Returns
    -------
    A : (4, 4) ndarray
        Continuous state matrix, states (ω_x, θ_x, ω_y, θ_y) of the rotors.
    B : (4, 2) ndarray
        Continuous input matrix, inputs (u_x, u_y) in V.
    C : (2, 4) ndarray
        Outputs (θ_x, θ_y) of the motor encoders, rad.
    D : (2, 2) ndarray

    Notes
    -----
    Modal truncation of the one-step transition: its four slowest
    eigenvalues (per axis the position integrator and the drive pole) span
    the slow invariant subspace; with ``V`` their right and ``W`` their left
    eigenvectors and ``P`` reading the rotors' speeds and angles, the
    reduced step is ``T Λ T⁻¹``, ``T W B`` with ``T = P V``. This is exact
    for the slow modes and drops only the axial modes' share of the response
    (their static compliance, µrad). Semi-implicit Euler updates θ with the
    new ω, so the angle leads the zero-order-hold sampling by about half a
    step: in ``θ̃ = θ + c ω``, ``c = h φ/(1 − φ) − T_M`` (``φ`` the speed
    pole per step), the reduced step is exactly the zero-order hold of the
    continuous model, whose generator is then the matrix logarithm over ``h``;
    the measured ``θ = θ̃ − c ω`` carries ``c`` in ``C``.
    """
    base = params if params is not None else GantryParams()
    tw, A_d, B_d = _transition(base, eps)
    h = tw.timestep_s
    if not np.all(np.isfinite(A_d)) or np.max(np.abs(np.linalg.eigvals(A_d))) > 1.0 + 1e-9:
        raise SimulationError(
            f"the twin cannot be linearised: its physics step is unstable at timestep_s = {h:g} s; expected a "
            f"stable step: check the masses, the inertias, the screw stiffness and [sim] timestep_s"
        )
    nv = tw.model.nv
    lam, V = np.linalg.eig(A_d)
    with np.errstate(divide="ignore"):
        rate = np.abs(np.log(lam.astype(complex))) / h
    slow = np.argsort(rate, kind="stable")[:4]
    W = np.linalg.inv(V)[slow, :]
    P = np.zeros((4, A_d.shape[0]))
    for i in range(2):
        P[2 * i, nv + tw.rotor_qvel_index[i]] = 1.0
        P[2 * i + 1, tw.rotor_qvel_index[i]] = 1.0  # hinge: the qpos index is the dof index
    T = P @ V[:, slow]
    A_r = (T @ np.diag(lam[slow]) @ np.linalg.inv(T)).real
    B_r = (T @ W @ B_d).real
    c = []
    for i in range(2):
        phi = A_r[2 * i, 2 * i]
        c.append(h * phi / (1.0 - phi) + h / math.log(phi))
    M = np.eye(4)
    M[1, 0], M[3, 2] = c
    A, B = _continuous(M @ A_r @ np.linalg.inv(M), M @ B_r, h)
    C = np.array([[-c[0], 1.0, 0.0, 0.0], [0.0, 0.0, -c[1], 1.0]])
    D = np.zeros((2, 2))
    return A, B, C, D


@dataclass(frozen=True)
class ModelReport:
    """``twin model``: the reduced model, the physical one, and the drive train's numbers (SI)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    A_requested: np.ndarray
    B_requested: np.ndarray
    full: FullModel
    moving_mass_kg: dict[str, float]
    inertia_kg_m2: dict[str, float]
    axial_stiffness_n_m: dict[str, float]
    axial_mode_hz: dict[str, float]
    axial_mode_hz_linearised: dict[str, float]
    torque_limit_n_m: dict[str, float]
    drive: dict[str, dict[str, Any]]
    friction: dict[str, dict[str, float]]
    timestep_s: float
    timestep: dict[str, Any] = field(default_factory=dict)
    timestep_text: str = ""
    sources: dict[str, str] = field(default_factory=dict)
    single_axis: bool = False

    @property
    def max_rel_error_vs_requested(self) -> float:
        errs = []
        for M, R in ((self.A, self.A_requested), (self.B, self.B_requested)):
            nz = R != 0
            errs.append(float(np.max(np.abs(M - R)[nz] / np.abs(R[nz]))))
        return max(errs)

    def to_dict(self) -> dict[str, Any]:
        return {
            "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(), "D": self.D.tolist(),
            "states": list(STATES), "inputs": list(INPUTS), "outputs": ["theta_x", "theta_y"],
            "units": {"omega": "rad/s", "theta": "rad at the motor", "u": "V", "time": "s"},
            "requested": {"A": self.A_requested.tolist(), "B": self.B_requested.tolist()},
            "max_rel_error_vs_requested": self.max_rel_error_vs_requested,
            "reduction": "modal truncation of the one-step linearisation to its four slowest modes",
            "full": self.full.to_dict(),
            "moving_mass_kg": self.moving_mass_kg, "inertia_kg_m2": self.inertia_kg_m2,
            "axial_stiffness_n_m": self.axial_stiffness_n_m, "axial_mode_hz": self.axial_mode_hz,
            "axial_mode_hz_linearised": self.axial_mode_hz_linearised, "torque_limit_n_m": self.torque_limit_n_m,
            "drive": self.drive, "friction": self.friction, "timestep_s": self.timestep_s, "timestep": self.timestep,
            "sources": self.sources,
            "paper_eq17": {"A": paper_model()[0].tolist(), "B": paper_model()[1].tolist()},
            **({"warning": self.warning} if self.warning else {}),
        }

    @property
    def warning(self) -> str | None:
        """Why runs will not follow the stated K_M, T_M and coupling, when the model is off them by over 1 %."""
        err = self.max_rel_error_vs_requested
        if err <= 0.01:
            return None
        return (f"the twin is off its own first-order model by up to {err:.0%} (largest relative error of A and B): "
                f"these masses, inertias and screws are outside what the MuJoCo model resolves at timestep_s = "
                f"{self.timestep_s:g} s, so runs will not follow the stated K_M, T_M and coupling")

    def text(self) -> str:
        """The report for the terminal: A, B beside eq. 17, C, the error against the first-order model, the drive
        train per axis, and the warning if any."""
        A_p, B_p = paper_model()[:2]
        lines = [
            "Twin linearised at rest, friction off, backlash closed (MuJoCo mjd_transitionFD, reduced to its four "
            "slowest modes)",
            "states (omega_x, theta_x, omega_y, theta_y) [rad/s, rad]; inputs (u_x, u_y) [V]",
            "",
            "A (twin)" + " " * 44 + "A (paper, eq. 17)",
            *(_row(self.A[i]) + "    " + _row(A_p[i]) for i in range(4)),
            "", "B (twin)" + " " * 20 + "B (paper, eq. 17 with B[0,1] = 26.65; it prints 267)",
            *(_row(self.B[i]) + "    " + _row(B_p[i]) for i in range(4)),
            "", "C (twin; the 5e-5 s entries are the half physics step of semi-implicit Euler)",
            *(_row(self.C[i]) for i in range(2)),
            "", f"largest relative error against the machine's own first-order model: "
                f"{self.max_rel_error_vs_requested:.2e}", "",
            "drive train (per axis x / y" + ("; a table of one axis: Y is held at home" if self.single_axis else "") + "):",
        ]

        def both(values: dict[str, float], fmt: str, scale: float = 1.0) -> str:
            return " / ".join("rigid" if values[ax] is None else fmt.format(values[ax] * scale) for ax in ("x", "y"))

        lines += [
            f"  moving mass               {both(self.moving_mass_kg, '{:.3f}')} kg",
            f"  inertia at the motor      {both(self.inertia_kg_m2, '{:.4g}')} kg m^2",
            f"  axial stiffness           {both(self.axial_stiffness_n_m, '{:.1f}', 1e-6)} N/um",
            f"  first axial mode          {both(self.axial_mode_hz, '{:.0f}')} Hz analytic, "
            f"{both(self.axial_mode_hz_linearised, '{:.0f}')} Hz linearised",
            f"  torque limit              {both(self.torque_limit_n_m, '{:.3g}')} N m",
        ]
        for ax in ("x", "y"):
            dc = self.drive[ax]
            how = "derived from K_M, T_M" if dc["derived_from_K_M_T_M"] else "as stated"
            extra = ", ".join(f"{k} {v:.4g}" for k, v in dc.items() if isinstance(v, float))
            lines.append(f"  {ax} drive: {dc['drive_mode']} mode ({how}): {extra}")
        for ax in ("x", "y"):
            f = self.friction[ax]
            lines.append(
                f"  {ax} friction at the motor: nut {f['nut_drag_n_m'] * 1e3:.2f} mN m + guides "
                f"{f['guide_coulomb_n_m'] * 1e3:.2f} mN m = {f['total_coulomb_n_m'] * 1e3:.2f} mN m "
                f"({f['coulomb_v']:.3f} V of command); viscous {f['viscous_n_m_s_rad']:.3g} N m s/rad")
        if self.timestep_text:
            lines.append(f"  {self.timestep_text}")
        return "\n".join(lines + ([self.warning] if self.warning else []))


def _row(values, width: int = 12, prec: int = 5) -> str:
    return "".join(f"{v:>{width}.{prec}g}" for v in values)


def _mode_hz(full: FullModel) -> dict[str, float | None]:
    """Frequency of each axis' fastest oscillatory mode of the linearisation (its axial mode), Hz; None if rigid."""
    lam, V = np.linalg.eig(full.A)
    out: dict[str, float | None] = {}
    osc = [k for k in range(len(lam)) if lam[k].imag > 0]
    for ax in ("x", "y"):
        if f"{ax}_carriage_m" not in full.states or not osc:  # a rigid screw has no axial mode
            out[ax] = None
            continue
        i = full.states.index(f"{ax}_carriage_m")
        k = max(osc, key=lambda k: abs(V[i, k]) / np.linalg.norm(V[:, k]))
        out[ax] = float(abs(lam[k]) / (2 * math.pi))
    return out


def model_report(params: GantryParams | None = None) -> ModelReport:
    """Everything ``twin model`` prints. ``report = model_report(params)``."""
    p = params if params is not None else GantryParams()
    A, B, C, D = linearise(p)
    A_req, B_req, _, _ = p.linear_model()
    full = full_model(p)
    d = p.derived()
    per = {"x": d.x, "y": d.y}
    return ModelReport(
        A=A, B=B, C=C, D=D, A_requested=A_req, B_requested=B_req, full=full,
        moving_mass_kg={k: v.moving_mass_kg for k, v in per.items()},
        inertia_kg_m2={k: v.inertia_kg_m2 for k, v in per.items()},
        axial_stiffness_n_m={k: v.axial_stiffness_n_m for k, v in per.items()},
        axial_mode_hz={k: None if p.axis(k).rigid_screw else v.axial_mode_hz for k, v in per.items()},
        axial_mode_hz_linearised=_mode_hz(full),
        torque_limit_n_m={k: v.torque_limit_n_m for k, v in per.items()},
        drive={k: p.drive_constants(k).to_dict() for k in per},
        friction=friction_at_motor(p.derived()),
        timestep_s=p.sim.timestep_s,
        timestep=p.timestep().to_dict(),
        timestep_text=p.timestep().text(),
        sources=p.sources(),
        single_axis=p.machine.single_axis,
    )
