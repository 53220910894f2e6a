"""The friction laws against their own analytic behaviour: LuGre's presliding, hysteresis, breakaway, sliding."""

import dataclasses
import math

import numpy as np
import pytest

from twin.errors import ParamsError
from twin.machine.friction import lugre_bristle, lugre_force_n, stribeck_n
from twin.machine.params import GantryParams, SimParams, params_from_dict
from twin.machine.sim import Twin

FC, FS, VS, SIGMA0 = 50.0, 70.0, 0.002, 2e6  # N, N, m/s, N/m


def _axis(**friction):
    """A rigid current-mode X axis (torque per volt 0.5 N m/V, 10 mm lead) with the given guide friction."""
    x = dict(drive_mode="current", amplifier_gain_a_per_v=1.0, torque_constant_n_m_per_a=0.5, peak_current_a=20.0,
             motor_damping_n_m_s_per_rad=1e-9, lead_m=0.010, rigid_screw=True, equivalent_inertia_kg_m2=3e-4,
             encoder_noise_counts=0.0, coulomb_n=FC, static_n=FS, stribeck_velocity_m_s=VS, **friction)
    return params_from_dict({"x": x, "sim": {"servo_period_s": 1e-4}})


LUGRE = dict(friction_model="lugre", presliding_stiffness_n_m=SIGMA0, presliding_damping_n_s_m=0.0)


def _push(p: GantryParams, force_n, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """Carriage positions and speeds under an applied guide-direction force (N) per tick."""
    tw = Twin(p, seed=0)
    d = p.derived().x
    x, v = np.empty(ticks), np.empty(ticks)
    f = np.broadcast_to(np.asarray(force_n, float), (ticks,))
    for k in range(ticks):
        tw.tick([f[k] * d.m_per_rad / d.torque_per_volt_n_m_v, 0.0])  # a force F at the carriage is F r at the motor
        x[k], v[k] = tw.carriage_position_m()[0], tw.carriage_speed_m_s()[0]
    return x, v


def test_the_bristle_step_is_exact_for_a_constant_speed():
    # dz/dt = v - sigma0 |v| z / g has z(t) = z_ss + (z0 - z_ss) exp(-sigma0 |v| t / g): one step or a thousand small ones.
    v, g, h = 1e-4, 60.0, 1e-4
    z_big = lugre_bristle(0.0, v, 1000 * h, SIGMA0, g)
    z = 0.0
    for _ in range(1000):
        z = lugre_bristle(z, v, h, SIGMA0, g)
    assert z == pytest.approx(z_big, rel=1e-12)
    assert z_big == pytest.approx(g / SIGMA0 * (1 - math.exp(-SIGMA0 * v * 0.1 / g)), rel=1e-12)
    assert lugre_bristle(z_big, 0.0, h, SIGMA0, g) == z_big  # at rest the bristles hold


def test_a_force_below_breakaway_gives_the_presliding_displacement_of_the_law():
    """Pushed from rest by F < F_c (no Stribeck rise: g = F_c at any speed), the carriage creeps to the law's
    x = -(F_c/sigma0) ln(1 - F/F_c): about F/sigma0 for a small force."""
    # The bristles' own damping at critical makes the approach monotonic (the formula is the monotonic branch);
    # like the viscous term, it holds no static force.
    m = 3e-4 / (0.010 / (2 * math.pi)) ** 2
    p = _axis(friction_model="lugre", presliding_stiffness_n_m=SIGMA0,
              presliding_damping_n_s_m=2 * math.sqrt(SIGMA0 * m)).replace_axis("x", static_n=FC)
    for frac in (0.1, 0.5):
        F = frac * FC
        x, v = _push(p, F, 5000)
        exact = -(FC / SIGMA0) * math.log(1.0 - F / FC)
        assert x[-1] == pytest.approx(exact, rel=0.02)
        assert abs(v[-1]) < 1e-6  # it stopped: no sliding below breakaway
    assert F / SIGMA0 < exact < 1.5 * F / SIGMA0  # of the order of F/sigma0, larger as F nears the breakaway


def test_the_axis_breaks_away_at_the_stated_force():
    """The static law holds a force 3 % below the breakaway and slides 3 % above it; LuGre under a slowly rising
    force peaks at the breakaway (its bristles' force sigma0 z) and falls to the Coulomb level once sliding."""
    static = _axis(viscous_n_s_m=2000.0)
    _, v_hold = _push(static, 0.97 * FS, 3000)
    x_slide, v_slide = _push(static, 1.03 * FS, 3000)
    assert np.max(np.abs(v_hold)) == 0.0  # MuJoCo's friction loss holds it exactly
    assert v_slide[-1] > 1e-3 and x_slide[-1] > 1e-4
    m = 3e-4 / (0.010 / (2 * math.pi)) ** 2
    stiff = 10 * SIGMA0
    sigma1 = 2 * math.sqrt(stiff * m)  # the presliding mode critically damped: no ringing on the way up
    p = _axis(friction_model="lugre", presliding_stiffness_n_m=stiff, presliding_damping_n_s_m=sigma1,
              viscous_n_s_m=2000.0)
    tw = Twin(p, seed=0)
    d = p.derived().x
    bristle = []
    for f in np.linspace(0.0, 1.2 * FS, 24000):  # 35 N/s
        tw.tick([f * d.m_per_rad / d.torque_per_volt_n_m_v, 0.0])
        bristle.append(stiff * tw._plan.lugre[0].z)
    bristle = np.array(bristle)
    # It runs away where the creep speed F'/(sigma0 (1 - F/F_s)) nears the Stribeck velocity: the slower the force
    # rises against stiffer bristles, the nearer F_s (a rate effect of the law).
    assert bristle.max() == pytest.approx(FS, rel=0.02)
    assert bristle[-1] == pytest.approx(stribeck_n(tw.carriage_speed_m_s()[0], FC, FS, VS), rel=0.01)
    assert tw.carriage_speed_m_s()[0] > 5 * VS  # sliding, at the Coulomb level


def test_at_speed_lugre_gives_the_static_laws_force():
    # Steady sliding: dz/dt = 0, z = g(v)/sigma0, F = g(v): the Stribeck curve itself.
    for v in (1e-4, 1e-3, 5e-3, 0.1):
        g = stribeck_n(v, FC, FS, VS)
        z = lugre_bristle(0.0, v, 1e3, SIGMA0, g)  # a long step: converged
        assert lugre_force_n(z, z, 1e-4, SIGMA0, 500.0) == pytest.approx(g, rel=1e-9)
    # On the twin: the same constant force drives both laws to the same sliding speed (viscous 2000 N s/m).
    F = 2.0 * FC
    _, v_lugre = _push(_axis(**LUGRE, viscous_n_s_m=2000.0), F, 6000)
    _, v_static = _push(_axis(viscous_n_s_m=2000.0), F, 6000)
    assert v_lugre[-1] == pytest.approx((F - FC) / 2000.0, rel=0.01)
    assert v_lugre[-1] == pytest.approx(v_static[-1], rel=0.01)


def test_a_small_sinusoidal_motion_traces_the_laws_hysteresis_loop():
    """Displacement A sin(wt) with A ~ F_c/sigma0: the force-displacement loop opens, its branches the exponentials."""
    A, w, h = 1.5 * FC / SIGMA0, 2 * math.pi * 2.0, 1e-5
    t = np.arange(0.0, 1.0, h)
    xs = A * np.sin(w * t)
    vs = A * w * np.cos(w * t)
    z, F = 0.0, []
    for v in vs:
        g = stribeck_n(v, FC, FC, VS)  # no Stribeck rise: g = F_c, the loop's branches are exact exponentials
        z_new = lugre_bristle(z, v, h, SIGMA0, g)
        F.append(lugre_force_n(z_new, z, h, SIGMA0, 0.0))
        z = z_new
    F, last = np.array(F), t >= 0.5  # the second cycle: the loop has settled
    area = float(np.sum(F[last] * vs[last]) * h)  # the work friction takes over a cycle, J
    assert area > 0.05 * 4 * A * FC  # a loop, not a line
    assert np.max(np.abs(F)) < FC  # presliding: the force never reaches the sliding level at this amplitude
    # The rising branch from the lowest point: z(x) = z_ss + (z_min - z_ss) exp(-sigma0 (x - x_min) / F_c).
    k0 = int(np.argmin(np.where(last, xs, np.inf)))
    rise = slice(k0, k0 + int(0.25 / h))
    z_min, x_min = F[k0] / SIGMA0, xs[k0]
    model = FC / SIGMA0 + (z_min - FC / SIGMA0) * np.exp(-SIGMA0 * (xs[rise] - x_min) / FC)
    np.testing.assert_allclose(F[rise] / SIGMA0, model, atol=0.01 * FC / SIGMA0)


def test_stiff_bristles_are_stable_at_the_step_and_too_stiff_ones_are_refused():
    p = _axis(friction_model="lugre", presliding_stiffness_n_m=1e9, presliding_damping_n_s_m=0.0, viscous_n_s_m=2000.0)
    x, v = _push(p, np.linspace(0.0, 3 * FC, 4000), 4000)
    assert np.all(np.isfinite(x)) and np.max(np.abs(v)) < 1.0
    # Stiffer still: left to the twin, the step shrinks to resolve them; a stated 0.1 ms is refused, naming the mode.
    stiffer = _axis(friction_model="lugre", presliding_stiffness_n_m=1e13)
    omega = math.sqrt(1e13 / (3e-4 / (0.010 / (2 * math.pi)) ** 2))
    assert 0.5 < omega * stiffer.sim.timestep_s <= 0.6 and stiffer.timestep().limited_by.key == "x.presliding"
    with pytest.raises(ParamsError, match=r"^\[sim\] timestep_s = 0.0001 s under-resolves the X presliding mode "
                                          r"\(LuGre sigma_0 = 1e\+13 N/m against 118.4 kg\) at 46\d\d\d Hz "
                                          r"\(omega\*h = 29, at most 1 is accepted\)"):
        dataclasses.replace(stiffer, sim=SimParams(timestep_s=1e-4, servo_period_s=1e-4))
    with pytest.raises(ParamsError, match=r"friction_model \"lugre\" needs presliding_stiffness_n_m > 0"):
        _axis(friction_model="lugre")


def test_without_the_new_keys_the_default_machine_is_the_static_one():
    p = GantryParams()
    assert p.x.friction_model == "static" and p.x.command_delay_s == 0.0 and not p.x.rigid_screw
    assert Twin(p)._plan is None  # no per-step plan: the default machine steps exactly as before
