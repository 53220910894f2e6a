"""The plain-SciPy twin a competent Python user would write instead of the MuJoCo one.

The model is the rigid-screw twin's: per axis the first-order drive of eq. 17
(the machine's own K_M, T_M and cross-coupling, ``GantryParams.linear_model``),
the guides' viscous friction, and the nut's and the guides' Coulomb friction
as a *sticking* law (Karnopp): an axis at rest stays at rest while the drive's
torque is below the friction torque, and slides against ``tau_c sign(omega)``
otherwise. The command is held over each servo tick (zero-order hold), the
encoders are the same quantised ones (noise-free) and the controller is the
same runtime object. Between ticks ``scipy.integrate.solve_ivp`` integrates
the sliding axes with a terminal event at each zero crossing of a speed;
there the stick test decides whether the axis stops for the rest of the tick.
A stuck axis stays stuck within a tick (its net drive torque is constant
there: the command is held and its speed is zero), so whole ticks of rest
cost no integration at all. The solver and its tolerances are arguments
(``benchmarks/run.py`` picks the loosest that meets its accuracy target).
Used only by ``benchmarks/run.py``.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from twin.machine.params import GantryParams
from twin.paths import Reference

_SPEEDS = (0, 2)  # rows of omega_x, omega_y in the state (omega_x, theta_x, omega_y, theta_y)


def run_scipy_twin(params: GantryParams, controller, path: Reference, *, method: str = "RK45",
                   rtol: float = 1e-6, atol: float = 1e-9) -> np.ndarray:
    """Carriage positions (N, 2), m, of the SciPy twin along ``path`` (rigid screws, noise-free encoders)."""
    A, B, _, _ = params.linear_model()
    d = params.derived()
    J = np.array([d.x.inertia_kg_m2, d.y.inertia_kg_m2])
    fric = np.array([d.x.friction_torque_n_m, d.y.friction_torque_n_m]) / J  # Coulomb, as rad/s^2 at the rotor
    A = A.copy()
    A[0, 0] -= d.x.viscous_n_m_s_rad / J[0]  # the guides' viscous friction, on top of the drive's own damping
    A[2, 2] -= d.y.viscous_n_m_s_rad / J[1]
    r = np.array([params.x.m_per_rad, params.y.m_per_rad])
    cpr = np.array([params.x.counts_per_rad, params.y.counts_per_rad])
    lim = params.drive.command_limit_v
    T = params.sim.servo_period_s
    theta_ref = path.xy_m / r
    omega_ref = path.v_m_s / r
    n = path.n_samples
    x = np.zeros(4)
    x[1], x[3] = path.start_xy_m / r
    xy = np.empty((n, 2))
    u = np.zeros(2)
    controller.reset()

    def make_rhs(drive: np.ndarray, mode: tuple[float, float]):
        # mode per axis: +1 / -1 sliding (friction against it), 0 stuck (speed and angle held)
        slide = np.array([mode[0] != 0, True, mode[1] != 0, True], float)
        slide[1], slide[3] = slide[0], slide[2]
        bias = drive - np.array([fric[0] * mode[0], 0.0, fric[1] * mode[1], 0.0])

        def rhs(t, s):
            return (A @ s + bias) * slide

        return rhs

    def crossing(w: int, direction: float):
        def ev(t, s):
            return s[w]

        ev.terminal = True
        ev.direction = -direction
        return ev

    for k in range(n):
        xy[k] = x[[1, 3]] * r
        meas = np.rint(x[[1, 3]] * cpr) / cpr
        controller(meas, theta_ref[k], omega_ref[k], out=u)
        drive = B @ np.clip(u, -lim, lim)  # constant over the tick
        t = 0.0
        while t < T:
            mode = [0.0, 0.0]
            for i, w in enumerate(_SPEEDS):
                if x[w] != 0.0:
                    mode[i] = float(np.sign(x[w]))
                else:  # at rest: it breaks away where the drive beats the friction
                    a = A[w] @ x + drive[w]
                    if abs(a) > fric[i]:
                        mode[i] = float(np.sign(a))
            if mode == [0.0, 0.0]:
                break  # both at rest for the rest of the tick
            events = [crossing(w, m) for w, m in zip(_SPEEDS, mode) if m]
            sol = solve_ivp(make_rhs(drive, tuple(mode)), (t, T), x, method=method, rtol=rtol, atol=atol,
                            events=events)
            x = sol.y[:, -1].copy()
            if sol.status != 1:
                break
            t = float(sol.t[-1])
            for w, m in zip(_SPEEDS, mode):  # the axis whose speed reached zero stops there
                if m and abs(x[w]) <= 1e-9 * max(1.0, abs(sol.y[w, 0])):
                    x[w] = 0.0
    return xy
