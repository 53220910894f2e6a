"""The physics wrapper: owns ``MjModel``/``MjData``, steps, reads the machine.

Never imports python-control or Rerun.

Readers return the state *now*: MuJoCo's ``sensordata`` after ``mj_step`` is
computed at the start of that step, one physics step old, so the named
readers read ``qpos``/``qvel`` directly. What the controller sees
(:meth:`Twin.read_feedback`: the motor encoder, or a linear scale in motor
radians) is sampled at the servo rate with seeded Gaussian noise added before
quantisation (MuJoCo's own sensor ``noise`` attribute does nothing in
simulation); where the tool is (:meth:`Twin.tool_position_m`: the carriages
with the cyclic lead error and the out-of-squareness) is what metrics score.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from twin.errors import SimulationError
from twin.machine.drive import TickPlan
from twin.machine.mjcf import (
    ACTUATORS,
    CARRIAGE_JOINTS,
    CROSS_FEEDS,
    INTEGRALS,
    ROTOR_JOINTS,
    build_model,
)
from twin.machine.params import GantryParams
from twin.machine.ticks import run_ticks

_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)

_NOISE_BLOCK = 4096


def quiet_mujoco_warnings() -> None:
    """Silence MuJoCo's own printing of warnings (on stdout, it would break ``--json``).

    The twin reads MuJoCo's warning counters after every servo tick and
    reports them as errors itself, so nothing is lost. Called by the command
    line at start and by every worker process of a sweep, study or calibration.
    """
    mujoco.set_mju_user_warning(lambda message: None)


class Twin:
    """The simulated gantry.

    twin = Twin(params, seed=0)

    Parameters
    ----------
    params : GantryParams, optional
        The machine (default: the paper's).
    seed : int, optional
        Seed of the feedback noise; the same seed gives bit-identical runs.

    Examples
    --------
    >>> tw = Twin(seed=0)
    >>> tw.tick([1.0, 0.0])          # one servo period at 1 V on X
    >>> theta = tw.read_feedback()   # what the controller sees: quantised, noisy, rad at the motor
    >>> xy = tw.tool_position_m()    # where the tool is, m
    """

    def __init__(self, params: GantryParams | None = None, *, seed: int | None = 0):
        self.params = params if params is not None else GantryParams()
        p = self.params
        self.model = build_model(p)
        self.data = mujoco.MjData(self.model)
        m = self.model
        der = p.derived()
        axes = (p.x, p.y)
        self._qpos_rotor = np.array([m.jnt_qposadr[m.joint(n).id] for n in ROTOR_JOINTS])
        self._qvel_rotor = np.array([m.jnt_dofadr[m.joint(n).id] for n in ROTOR_JOINTS])
        # A carriage is read from its own joint, or (a rigid screw) from its rotor through the lead.
        self._rigid = tuple(a.rigid_screw for a in axes)
        r_actual = (der.x.m_per_rad, der.y.m_per_rad)
        self._qpos_carriage = np.array([self._qpos_rotor[i] if rg else m.jnt_qposadr[m.joint(n).id]
                                        for i, (n, rg) in enumerate(zip(CARRIAGE_JOINTS, self._rigid))])
        self._qvel_carriage = np.array([self._qvel_rotor[i] if rg else m.jnt_dofadr[m.joint(n).id]
                                        for i, (n, rg) in enumerate(zip(CARRIAGE_JOINTS, self._rigid))])
        self._carriage_gain = np.array([r_actual[i] if rg else 1.0 for i, rg in enumerate(self._rigid)])
        self._ctrl = np.array([m.actuator(n).id for n in ACTUATORS])
        # Which command feeds each actuator: an axis' own loop (and PI part) its own, a cross-feed the other's.
        names = [m.actuator(i).name for i in range(m.nu)]
        self._from_x = tuple(i for i, n in enumerate(names) if n in (ACTUATORS[0], INTEGRALS[0], CROSS_FEEDS[1]))
        self._from_y = tuple(i for i, n in enumerate(names) if n in (ACTUATORS[1], INTEGRALS[1], CROSS_FEEDS[0]))
        # PI integral parts: activation = ∫u dt, so that s·act − θ is the integrated speed error.
        self._integral = [(int(m.actuator_actadr[m.actuator(INTEGRALS[i]).id]), i, getattr(der, ax).speed_scale_rad_s_per_v)
                          for i, ax in enumerate("xy") if INTEGRALS[i] in names]
        self._home = m.key("home").id
        self._r = np.array([der.x.m_per_rad, der.y.m_per_rad])  # actual lead / 2π
        self._r_nominal = np.array([a.m_per_rad for a in axes])
        self._pitch_m = np.array([a.pitch_error_m for a in axes])
        self._cyclic = bool(np.any(self._pitch_m > 0))
        alpha = p.geometry.squareness_rad
        self._sin_a, self._cos_a = math.sin(alpha), math.cos(alpha)
        self._iqx, self._iqy = (int(i) for i in self._qpos_rotor)
        self._scale = tuple(a.feedback == "scale" for a in axes)
        # Feedback counts per unit of what is read: rad of the rotor (encoder) or m of the carriage (scale).
        self._fb_counts = (
            1.0 / p.x.scale_resolution_m if self._scale[0] else p.x.counts_per_rad,
            1.0 / p.y.scale_resolution_m if self._scale[1] else p.y.counts_per_rad,
        )
        # A reading in counts back to motor radians (a scale at the nominal lead the controller assumes).
        self._fb_rad_per_count = tuple(
            (a.scale_resolution_m / a.m_per_rad) if sc else 1.0 / a.counts_per_rad for a, sc in zip(axes, self._scale)
        )
        self._noise_counts = np.array([p.x.encoder_noise_counts, p.y.encoder_noise_counts])
        self._noisy = bool(np.any(self._noise_counts > 0))
        self._friction_axes = friction_terms(self)
        self._friction_dynamic = bool(self._friction_axes)
        self._nstep = p.sim.steps_per_tick
        # Delays, LuGre bristles, velocity loops of their own period: stepped by a plan (twin.machine.drive).
        self._plan = TickPlan(self) if TickPlan.needed(p) else None
        # Live views of MuJoCo's warning counters, read once per tick (cheap).
        self._warnings = [(kind, self.data.warning[kind]) for kind in _FATAL_WARNINGS]
        self._warning_stats = [w for _, w in self._warnings]
        self._ctrl_view = self.data.ctrl  # a live view: MjData's buffers never move
        self._seed = seed
        self.reset()

    # ------------------------------------------------------------- timing
    @property
    def timestep_s(self) -> float:
        return self.model.opt.timestep

    @property
    def steps_per_tick(self) -> int:
        return self.params.sim.steps_per_tick

    @property
    def servo_period_s(self) -> float:
        """The servo period, s: ``timestep_s * steps_per_tick``."""
        return self.timestep_s * self.steps_per_tick

    @property
    def time_s(self) -> float:
        return self.data.time

    # ---------------------------------------------------- where the state sits
    @property
    def rotor_qpos_index(self) -> np.ndarray:
        """Indices of the rotor angles (x, y) in ``data.qpos`` (and in a logged qpos row)."""
        return self._qpos_rotor

    @property
    def rotor_qvel_index(self) -> np.ndarray:
        """Indices of the rotor speeds (x, y) in ``data.qvel``."""
        return self._qvel_rotor

    @property
    def carriage_qpos_index(self) -> np.ndarray:
        """Indices of the carriage joints (x, y) in ``data.qpos`` (without the cyclic lead error)."""
        return self._qpos_carriage

    @property
    def carriage_qvel_index(self) -> np.ndarray:
        """Indices of the carriage speeds (x, y) in ``data.qvel``."""
        return self._qvel_carriage

    @property
    def actuator_index(self) -> np.ndarray:
        """Indices of the drives' own actuators (x, y) in ``data.ctrl``: the commands applied."""
        return self._ctrl

    @property
    def ctrl_matrix(self) -> np.ndarray:
        """(nu, 2) map from the commands (u_x, u_y) to ``data.ctrl``: ``ctrl = ctrl_matrix @ u``.

        Each drive's own actuators take its command, each cross-feed the other's; use it to drive
        the model outside :meth:`tick` (``mujoco.rollout``, ``mjd_transitionFD``).
        """
        S = np.zeros((self.model.nu, 2))
        S[list(self._from_x), 0] = 1.0
        S[list(self._from_y), 1] = 1.0
        return S

    # -------------------------------------------------------------- state
    def reset(self, seed: int | None = None) -> None:
        """Back to the ``home`` keyframe, at rest; reseed the feedback noise."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._home)
        mujoco.mj_forward(self.model, self.data)
        if seed is not None:
            self._seed = seed
        self._rng = np.random.default_rng(self._seed)
        self._noise: list = []
        self._noise_i = 0
        self._update_friction()
        if getattr(self, "_plan", None) is not None:
            self._plan.reset()

    def set_state(self, theta_rad, omega_rad_s=(0.0, 0.0)) -> None:
        """Place both axes at rotor angles ``theta_rad``, speeds ``omega_rad_s``, the screws unloaded.

        The carriages sit where the nuts put them (actual lead, backlash centred); a
        PI velocity loop's integral starts balanced (no torque).
        """
        d = self.data
        theta = np.asarray(theta_rad, float)
        omega = np.asarray(omega_rad_s, float)
        for i in range(2):
            if not self._rigid[i]:
                d.qpos[self._qpos_carriage[i]] = theta[i] * self._r[i]
                d.qvel[self._qvel_carriage[i]] = omega[i] * self._r[i]
        d.qpos[self._qpos_rotor] = theta
        d.qvel[self._qvel_rotor] = omega
        for adr, i, s in self._integral:
            d.act[adr] = theta[i] / s
        mujoco.mj_forward(self.model, d)
        if self._plan is not None:
            self._plan.reset()

    def rotor_angle_rad(self) -> np.ndarray:
        """True rotor angles (θ_x, θ_y), rad: what a motor encoder measures."""
        return self.data.qpos[self._qpos_rotor]

    def rotor_speed_rad_s(self) -> np.ndarray:
        """True rotor speeds (ω_x, ω_y), rad/s."""
        return self.data.qvel[self._qvel_rotor]

    def nut_position_m(self) -> np.ndarray:
        """Where the screws put the nuts (x, y), m: actual lead times rotor angle plus the cyclic lead error."""
        theta = self.rotor_angle_rad()
        return theta * self._r + self._pitch_m * np.sin(theta)

    def carriage_position_m(self) -> np.ndarray:
        """Carriage positions along their own guides (x, y), m: what a linear scale measures."""
        q = self.data.qpos
        return self.carriage_xy_m(q[None, :])[0]

    def carriage_speed_m_s(self) -> np.ndarray:
        """Carriage speeds along their guides, m/s (without the cyclic error's rate)."""
        return self.data.qvel[self._qvel_carriage] * self._carriage_gain

    def tool_position_m(self) -> np.ndarray:
        """Where the tool is in the table frame (x, y), m: the carriages with the out-of-squareness."""
        return self.tool_xy_m(self.data.qpos[None, :])[0]

    def screw_deflection_m(self) -> np.ndarray:
        """Carriage minus nut (x, y), m: the screws' axial deflection plus the travel in the backlash (0 if rigid)."""
        q = self.data.qpos
        return q[self._qpos_carriage] * self._carriage_gain - q[self._qpos_rotor] * self._r

    def carriage_xy_m(self, qpos: np.ndarray) -> np.ndarray:
        """Carriage positions along their guides (N, 2), m, from logged ``qpos`` rows (N, nq)."""
        xy = qpos[:, self._qpos_carriage] * self._carriage_gain
        if self._cyclic:
            # The cyclic lead error, one period per screw turn, is a µm-scale kinematic offset of
            # the nut (its inertial force, m·e·ω², is below 0.3 N): applied to the readings.
            xy = xy + self._pitch_m * np.sin(qpos[:, self._qpos_rotor])
        return xy

    def tool_xy_m(self, qpos: np.ndarray) -> np.ndarray:
        """Tool positions in the table frame (N, 2), m, from logged ``qpos`` rows (N, nq).

        X is the reference direction; the Y carriage moves along ``(sin α, cos α)``
        with α = ``[geometry] squareness_rad`` (positive leans Y toward +X), so
        the tool is at ``(x + y sin α, y cos α)``, home at the origin.
        """
        c = self.carriage_xy_m(qpos)
        return np.column_stack([c[:, 0] + c[:, 1] * self._sin_a, c[:, 1] * self._cos_a])

    def command_v(self) -> np.ndarray:
        """The drive commands being applied, V (after saturation)."""
        lim = self.params.drive.command_limit_v
        return np.clip(self.data.ctrl[self._ctrl], -lim, lim)

    # -------------------------------------------------------------- sensors
    def read_feedback(self, out: np.ndarray | None = None) -> np.ndarray:
        """What the controller sees (θ_x, θ_y), rad at the motor: noise added, then rounded to whole counts.

        Per axis the motor encoder (``feedback = "motor"``) or the linear scale
        on the carriage (``"scale"``) in motor radians at the nominal lead.
        ``out`` (2,) is filled in place if given (no allocation on the hot path).
        """
        q = self.data.qpos
        cx, cy = self._fb_counts
        sx, sy = self._scale
        if sx or sy:
            c = self.carriage_position_m()
            nx = (c[0] if sx else q.item(self._iqx)) * cx
            ny = (c[1] if sy else q.item(self._iqy)) * cy
        else:
            nx = q.item(self._iqx) * cx
            ny = q.item(self._iqy) * cy
        if self._noisy:
            i = self._noise_i
            if i >= len(self._noise):
                self._noise, i = self._noise_block(), 0
            ex, ey = self._noise[i], self._noise[i + 1]
            self._noise_i = i + 2
            nx += ex
            ny += ey
        if out is None:
            out = np.empty(2)
        out[0] = round(nx) * self._fb_rad_per_count[0]
        out[1] = round(ny) * self._fb_rad_per_count[1]
        return out

    # The controller's input has always been read here; with a linear scale it is not an encoder.
    read_encoders = read_feedback

    # -------------------------------------------------------------- stepping
    def _set_ctrl(self, u_v) -> None:
        c = self._ctrl_view
        ux, uy = u_v[0], u_v[1]
        for i in self._from_x:
            c[i] = ux
        for i in self._from_y:
            c[i] = uy

    def tick(self, u_v) -> None:
        """Hold the command ``u_v`` (V, saturated by the actuators) for one servo period."""
        if self._plan is not None:  # delays, LuGre, a velocity loop of its own period: twin.machine.drive
            self._plan.tick(u_v)
            return
        # The hot path of every run: the ctrl routing of _set_ctrl inlined, live views cached.
        c = self._ctrl_view
        ux, uy = u_v[0], u_v[1]
        for i in self._from_x:
            c[i] = ux
        for i in self._from_y:
            c[i] = uy
        if self._friction_dynamic:
            self._update_friction()
        d = self.data
        t0 = d.time  # MuJoCo resets the state (and the time) when it finds a bad one
        mujoco.mj_step(self.model, d, self._nstep)
        for w in self._warning_stats:
            if w.number:
                self._raise_diverged(t0, self._nstep)

    def run_ticks(self, controller, theta_ref_rad: np.ndarray, omega_ref_rad_s: np.ndarray, state_log: np.ndarray,
                  theta_meas: np.ndarray, u_demand: np.ndarray) -> None:
        """Run one servo tick per row: read the feedback, call ``controller``, hold its command one period.

        tw.run_ticks(controller, theta_ref_rad, omega_ref_rad_s, state_log, theta_meas, u_demand)

        Row ``k`` of ``state_log`` (N, nq + nv) gets qpos and qvel at the tick (before the step), of
        ``theta_meas`` (N, 2) the feedback the controller saw, of ``u_demand`` (N, 2) what it asked for, in
        the order of :meth:`read_feedback` then :meth:`tick` (the same numbers bit for bit). The common machine
        (motor encoders, no tick plan, static friction) runs a fused loop with no call but the controller's
        and MuJoCo's per tick (on plain floats for a controller with ``step_floats``); the others, and a
        subclass that overrides them, call :meth:`read_feedback` and :meth:`tick`
        (:mod:`twin.machine.ticks`). A :class:`SimulationError` carries the tick it happened in as
        ``exc.tick``.
        """
        cls = type(self)
        generic = (self._plan is not None or self._friction_dynamic or any(self._scale)
                   or cls.tick is not Twin.tick or cls.read_feedback is not Twin.read_feedback)  # a subclass's own
        run_ticks(self, generic, controller, theta_ref_rad, omega_ref_rad_s, state_log, theta_meas, u_demand)

    def _noise_block(self) -> list[float]:
        """The next block of encoder noise, counts: x and y of each tick, flat (floats only: the garbage
        collector has nothing to track, where 4,096 pairs as lists were a collection each time)."""
        return (self._rng.standard_normal((_NOISE_BLOCK, 2)) * self._noise_counts).ravel().tolist()

    def step(self, u_v, nstep: int = 1) -> None:
        """Hold ``u_v`` for ``nstep`` physics steps."""
        self._set_ctrl(u_v)
        t0 = self.data.time
        mujoco.mj_step(self.model, self.data, nstep)
        for _, w in self._warnings:
            if w.number:
                self._raise_diverged(t0, nstep)

    def _raise_diverged(self, t0: float, nstep: int) -> None:
        names = [mujoco.mjtWarning(kind).name for kind, w in self._warnings if w.number]
        t1 = t0 + nstep * self.model.opt.timestep
        raise SimulationError(
            f"the simulation diverged between t = {t0:.4f} s and {t1:.4f} s (MuJoCo warning {', '.join(names)}); "
            f"expected a finite, bounded state: check the parameters and the controller"
        )

    def _update_friction(self) -> None:
        """Direction-dependent, Stribeck and position-dependent friction, set once per servo tick.

        MuJoCo's ``frictionloss`` is symmetric and constant; the magnitude for
        the current direction of travel (by the speed, or by the command at
        rest) and the carriage's position replaces it each servo tick: the sum
        of the terms acting on each dof (:func:`friction_terms`).
        """
        m, d = self.model, self.data
        q, qv = d.qpos, d.qvel
        for dof, ctrl, terms in self._friction_axes:
            v = qv[dof]
            direction = v if v != 0.0 else d.ctrl[ctrl]
            total = 0.0
            for scale, to_m_s, fc_pos, fc_neg, fs, vs, profile, pos_adr, pos_gain in terms:
                if profile is not None:
                    fc = profile.at(q[pos_adr] * pos_gain, direction)
                    fs_ = max(fs if fs is not None else fc, fc)
                else:
                    fc = fc_pos if direction >= 0 else fc_neg
                    fs_ = max(fs, fc)
                r = abs(float(v)) * to_m_s / vs
                # Beyond 30 Stribeck velocities the term is below 1e-390: zero (and r * r cannot overflow).
                total += scale * (fc + (fs_ - fc) * math.exp(-r * r) if r < 30.0 else fc)
            m.dof_frictionloss[dof] = total


def friction_terms(tw: Twin) -> list[tuple[int, int, list[tuple]]]:
    """The friction MuJoCo's constant ``frictionloss`` cannot hold, per dof: ``(dof, ctrl, terms)``.

    A term is ``(scale, to_m_s, fc_pos, fc_neg, fs, vs, profile, pos_adr, pos_gain)``: a Coulomb
    magnitude (per direction, or along the travel by ``profile`` at the carriage position
    ``qpos[pos_adr] * pos_gain``) with its Stribeck rise to ``fs`` below ``vs`` of sliding speed
    (``to_m_s`` turns the dof's speed into it), times ``scale`` into the dof's units. The guides
    act on the carriage (N), or through the lead on the rotor of a rigid screw (N m); the nut on
    the rotor. LuGre's guides are not here: the plan applies them (:mod:`twin.machine.drive`).
    """
    out = []
    for i, ax in enumerate((tw.params.x, tw.params.y)):
        r = float(tw._r[i])
        nut = (1.0, r, ax.nut_drag_torque_n_m, ax.nut_drag_torque_n_m, ax.nut_breakaway_n_m,
               ax.stribeck_velocity_m_s, None, 0, 0.0)
        fs = ax.breakaway_n if (ax.friction_profile is None or ax.static_n is not None) else None
        guide = (r if tw._rigid[i] else 1.0, r if tw._rigid[i] else 1.0, ax.coulomb_n, ax.coulomb_negative_n, fs,
                 ax.stribeck_velocity_m_s, ax.friction_profile, int(tw._qpos_carriage[i]), float(tw._carriage_gain[i]))
        guide_dynamic = ax.friction_model == "static" and not ax.friction_is_simple
        ctrl = int(tw._ctrl[i])
        if tw._rigid[i]:
            if guide_dynamic or not ax.nut_friction_is_simple:
                # One dof carries both: the nut's and the guides' (whichever is static) together.
                terms = [nut] + ([guide] if ax.friction_model == "static" else [])
                out.append((int(tw._qvel_rotor[i]), ctrl, terms))
            continue
        if guide_dynamic:
            out.append((int(tw._qvel_carriage[i]), ctrl, [guide]))
        if not ax.nut_friction_is_simple:
            out.append((int(tw._qvel_rotor[i]), ctrl, [nut]))
    return out
