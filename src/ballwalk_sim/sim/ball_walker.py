"""One MuJoCo rollout of the ball walker: the planned cyclic gait under the LQR stance law,
the swing leg and the impact-time reset, given its plant, theory (with the plan) and options.

Two swing-leg modes (every result says which):

``kinematic``
    The swing leg is massless (foot mass 1e-5 kg) and driven kinematically by joint equalities;
    its sole does not collide. MuJoCo carries the contact-rich single support (cylinder rolling
    on the floor, the stance sole rolling on the cylinder, the stance hip locked); at the step
    time T the impact is applied from the collision model (``solve_impact``) on the measured
    pre-impact state and the new stance leg is placed at the touchdown pose with the post-impact
    velocities. This is exactly the paper's model assumption, simulated with real contacts.
``contact``
    A real swing foot (m1), a servoed swing leg that reaches the reset's touchdown pose and
    velocity at T, and a real MuJoCo impact (``sim.ball_walker_contact``); support exchange
    when the swing sole's contact appears.

The single support runs as one compiled loop per step in either mode (kinematic:
``sim.ball_walker_loop``; contact: ``sim.ball_walker_contact_loop`` through
``ContactSwing.phase``); ``control_period`` is the same period on the per-period Python API (the
environment, the tests' Python references), built from the same compiled observer, checks and
swing servo.

The run never builds a model or a plan: ``sim.ball_walker_setup`` assembles them.
Frames: MuJoCo x forward, z up (the paper's y); clockwise angles = positive about +y.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.control.ball_walker import (
    LEGS,
    Actuation,
    Layout,
    Observer,
    Placer,
    StanceLQR,
    SwingServo,
    planar_angle,
    world_pose,
)
from ballwalk_sim.control.ball_walker_touchdown import SwingPlan, TouchdownPlanner
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim import ball_walker_loop as loop
from ballwalk_sim.sim.ball_walker_contact import ContactSwing
from ballwalk_sim.sim.ball_walker_mjcf import build_models
from ballwalk_sim.sim.ball_walker_monitor import (
    MONITOR_EVERY,
    NO_CONTACT,
    OFF_SOLE,
    OK_CODE,
    USE_FIELDS,
    StepMonitor,
    check_state,
    failure,
)
from ballwalk_sim.sim.ball_walker_options import STATE_NAMES, BallWalkerOptions
from ballwalk_sim.sim.ball_walker_record import (
    CollisionImpact,
    Impact,
    RunTotals,
    StepRecord,
    SwingFailure,
    summarize,
)
from ballwalk_sim.sim.result import ERROR, FALL, OK, SLIP, RolloutResult, TraceRecorder
from ballwalk_sim.theory.ball_walker.collision import ImpactOptions, ImpactResult, solve_impact
from ballwalk_sim.theory.ball_walker.nominal import Theory

WALKER = "ball-walker"
SLIP_TOL = 5e-3  # m of accumulated slip per step at either contact before it is a slip


class BallWalkerRun:
    """One MuJoCo rollout of the ball walker (either swing mode)."""

    def __init__(
        self,
        plant: Plant,
        theory: Theory,
        opts: BallWalkerOptions,
        record_trace: bool = False,
        *,
        models: list[mujoco.MjModel] | None = None,
        data: mujoco.MjData | None = None,
    ) -> None:
        """``models``/``data``: run on these (the environment's physics) instead of fresh
        copies of ``build_models(plant, opts.swing)`` and a new MjData."""
        self.plant = plant
        self.th = theory
        self.opts = opts
        beta = theory.cspec.collision.beta
        self.models = build_models(plant, opts.swing, beta) if models is None else models
        self.m = self.models[0]
        self.d = mujoco.MjData(self.m) if data is None else data
        self.lay = Layout.from_model(self.m)
        self.act = Actuation.from_model(self.m)
        pn, pp = theory.p_nom, theory.p_plant
        self.obs = Observer(self.m, self.lay, pp.r0, pp.L0)
        self.placer = Placer(self.m, self.lay)
        self.lqr = StanceLQR(theory.K, pn.m_carried * pn.g, self.lay, self.act)
        self.monitor = StepMonitor(self.m, self.lay, pp.r0, pp.l_heel, pp.l_toe)
        self.dt = float(self.m.opt.timestep)
        self.nsub = max(1, round(theory.period / self.dt))
        self.period = self.nsub * self.dt
        self.n_ctrl = round(opts.step_time / self.period)
        self.rng = np.random.default_rng(opts.seed)
        self.recorder = TraceRecorder() if record_trace else None
        self.nq_trace = plant.model.nq  # the trace is the plant's qpos (contact: lump hinge cut)
        self.swing_eq = {
            (leg, j): self.m.equality(f"swing_{j}_{s}").id
            for leg, s in enumerate(LEGS)
            for j in ("leg", "ankle")
            if opts.swing == "kinematic"
        }
        self.stance = 0
        self.hip_lock = 0.0
        self.swing_from = np.zeros(3)
        self.swing_to = np.zeros(3)
        self.t_step_start = 0.0
        self.touchdown = TouchdownPlanner(
            theory, opts.step_time, opts.reset, opts.reset_bounded, opts.speed_correction
        )
        self._partial: tuple[float, float] = (math.inf, -math.inf)
        # the servo's gains are the controller's: from the nominal model, not the plant
        self.servo = SwingServo(self.lay, self.act, pn.m1, pn.I1, pn.L0)
        # the largest |ctrl| per actuator the compiled stance loop commanded (held over a
        # control period; N m, N): the ctrlrange check (tests/test_envs.py)
        self.ctrl_max = np.zeros(self.m.nu)
        self.contact = ContactSwing(self)

    # -- state helpers --------------------------------------------------------------------------

    def leg_q(self, leg: int) -> np.ndarray:
        """Joints (hip, slide, ankle) of leg ``leg`` (0 = a, 1 = b)."""
        L = self.lay.legs[leg]
        return self.d.qpos[[L.hip_q, L.leg_q, L.ankle_q]].copy()

    def _torso_angle(self) -> float:
        return planar_angle(self.d.xmat[self.lay.torso])

    def noise(self) -> float:
        """This control period's ankle-torque noise (N m), from the run's seeded generator."""
        sigma = self.opts.noise_sigma
        return sigma * self.rng.standard_normal() if sigma > 0 else 0.0

    def noise_block(self, n: int) -> tuple[np.ndarray, Callable[[int], None]]:
        """The next n control periods' ankle-torque noise (N m) drawn ahead for a compiled
        loop, and ``settle(used)``: leaves the run's generator as if only the first ``used``
        had been drawn (period by period, as ``noise``: the same stream)."""
        sigma = self.opts.noise_sigma
        if not sigma > 0:
            return np.zeros(n), lambda used: None
        rng = self.rng
        state = rng.bit_generator.state
        block = sigma * rng.standard_normal(n)

        def settle(used: int) -> None:
            if used < n:
                rng.bit_generator.state = state
                rng.standard_normal(used)

        return block, settle

    def stance_params(self) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """The compiled loops' common parameters of the current stance leg: (cylinder, torso,
        foot, sole, cylinder geom, floor, ankle actuator, leg actuator) and (r0, L0, heel, toe
        (m), m2 g (N), ankle and leg ctrl scales, control period (s))."""
        lay, st, p = self.lay, self.stance, self.th.p_plant
        leg = lay.legs[st]
        ia, sa, il, sl = self.lqr._map[st]
        ints = (lay.cylinder, lay.torso, leg.foot, leg.sole, lay.cylinder_geom, lay.floor, ia, il)
        floats = (p.r0, p.L0, p.l_heel, p.l_toe, self.lqr.m2_g, sa, sl, self.period)
        return ints, floats

    def record_rows(self, rec_t: np.ndarray, rec_q: np.ndarray, count: int, step: int) -> None:
        """Offer a compiled loop's first ``count`` trace rows (time s, qpos) to the recorder."""
        nq = self.nq_trace
        for t, q in zip(rec_t[:count].tolist(), rec_q[:count]):
            self.recorder.maybe_record(t, q[:nq], step)

    def phase_failure(self, code: int, value: float) -> tuple[str, str]:
        """(status, message) of a compiled single support's failure code (``failure``; value:
        the failing check's) at the data's time; a divergence after the contact point left the
        sole is that fall."""
        status, msg = failure(code, float(self.d.time), value)
        if code not in (OFF_SOLE, NO_CONTACT) and self.monitor.off_sole_since is not None:
            return FALL, f"contact point off the sole, then {msg}"
        return status, msg

    def set_stance(self, stance: int) -> None:
        """Switch to the model copy for this stance leg and set the equalities (locks)."""
        self.stance = stance
        self.m = self.models[stance]
        m, d, act = self.m, self.d, self.act
        sw = 1 - stance
        d.eq_active[:] = 0
        d.eq_active[act.lock_hip[stance]] = 1
        m.eq_data[act.lock_hip[stance], 0] = self.hip_lock
        if self.opts.swing == "kinematic":
            d.eq_active[act.lock_hip[sw]] = 1
            for j in ("leg", "ankle"):
                d.eq_active[self.swing_eq[(sw, j)]] = 1
        else:
            self.contact.hold_lump()
        d.ctrl[:] = 0.0

    def swing_joint_targets(self, tau: float) -> np.ndarray:
        """Kinematic swing leg at step fraction tau: joint targets (hip, slide, ankle) blended
        from lift-off to touchdown, with a lift."""
        q = np.empty(3)
        leg_sign = self.lay.legs[1 - self.stance].leg_sign
        loop.swing_q(tau, self.swing_from, self.swing_to, leg_sign, q)
        return q

    def swing_equalities(self, stance: int | None = None) -> tuple[int, int, int]:
        """The equality ids whose eq_data[:, 0] hold the swing leg's targets (hip, slide,
        ankle) in kinematic mode, on stance leg ``stance`` (default: the current one)."""
        sw = 1 - (self.stance if stance is None else stance)
        return self.act.lock_hip[sw], self.swing_eq[(sw, "leg")], self.swing_eq[(sw, "ankle")]

    def _swing_targets(self, tau: float) -> None:
        """Kinematic swing leg: write the joint targets to the model's equalities."""
        if self.opts.swing != "kinematic":
            return
        q = self.swing_joint_targets(tau)
        m = self.m
        for eq, v in zip(self.swing_equalities(), q):
            m.eq_data[eq, 0] = v

    def _nominal_touchdown_joints(self, x_start: np.ndarray) -> np.ndarray:
        """Swing joints (hip, slide, ankle) at the planned touchdown (plan x0 on the predicted
        end state of this step): only shapes the massless leg's path in kinematic mode."""
        xf = self.th.end_state(x_start)
        b_f = float(np.sum(xf[:3]))
        psi = b_f - self.hip_lock
        x0 = self.th.x0
        L = self.lay.legs[1 - self.stance]
        return np.array([float(np.sum(x0[:3])) - psi, x0[3] * L.leg_sign, x0[2] / L.ankle_sign])

    def place(
        self,
        stance: int,
        x: np.ndarray,
        c: np.ndarray,
        phi: float,
        cdot: np.ndarray | None = None,
        swing_q: np.ndarray | None = None,
    ) -> None:
        """Put leg ``stance`` in linear state ``x`` on the cylinder (centre c, rotation phi);
        the swing leg keeps its joints (or takes ``swing_q``) at rest relative to the torso."""
        p = self.th.p_plant
        pose = world_pose(x, c, phi, p.r0, p.L0, cdot)
        q = self.leg_q(1 - stance) if swing_q is None else np.asarray(swing_q, float)
        self.placer.place(self.d, stance, pose, self.hip_lock, q, np.zeros(3))

    def previous_foot_joints(self, x0: np.ndarray) -> np.ndarray:
        """Swing joints at a step start in the planned gait: the old leg at the planned
        pre-impact state (Phi(T) x0, or the nonlinear step with plan_model nonlinear; the
        cyclic gait puts both legs' lump at one point)."""
        xf = self.th.end_state(x0)
        L = self.lay.legs[1 - self.stance]
        return np.array(
            [
                float(np.sum(xf[:3]) - np.sum(x0[:3])) + self.hip_lock,
                xf[3] * L.leg_sign,
                xf[2] / L.ankle_sign,
            ]
        )

    def start_at(self, x: np.ndarray) -> None:
        """Place stance leg a in state x on the cylinder at the origin, swing leg as planned."""
        self.set_stance(0)
        p = self.th.p_plant
        self.place(0, x, np.array([0.0, p.r0]), 0.0, swing_q=self.previous_foot_joints(x))

    # -- support exchange ---------------------------------------------------------------------

    def swing_plan(
        self, x_now: np.ndarray, t_in_step: float, x_step_start: np.ndarray
    ) -> SwingPlan:
        """The controller's touchdown for this impact (``TouchdownPlanner.plan``)."""
        return self.touchdown.plan(x_now, t_in_step, x_step_start)

    def impact_options(self, theta_c: np.ndarray) -> ImpactOptions:
        """Collision-model options for touchdown pose theta_c: cones, and the qc-/impulse
        bounds when the plan (or ``reset_bounded``) is bounded."""
        th, bounded = self.th, self.opts.reset_bounded
        if bounded is None:
            bounded = th.plan is None or th.plan.bounded
        return ImpactOptions(
            theta_c=np.asarray(theta_c, float),
            target_rates=np.asarray(th.x0[4:], float),
            collision=th.cspec.collision,
            bounds=th.cspec.bounds if bounded else None,
        )

    def exchange_kinematic(
        self, x_minus: np.ndarray, x_step_start: np.ndarray
    ) -> tuple[Impact, str | None]:
        """The controller's touchdown (``swing_plan``), then the plant's impact (``impact``).

        Returns the impact record and an error message (None if the impact succeeded).
        """
        sp = self.swing_plan(x_minus, self.opts.step_time, x_step_start)
        if sp.error is not None:
            return SwingFailure(sp.reset_status), sp.error
        imp, err = self.impact(x_minus, sp.theta_c, sp.qc_minus)
        rec = collision_record(imp, sp.reset_status, sp.reset_wall_s, sp.predicted_x_plus)
        return rec, err

    def impact(
        self, x_minus: np.ndarray, theta_c: np.ndarray, qc_minus: np.ndarray
    ) -> tuple[ImpactResult, str | None]:
        """The plant's support exchange for a commanded touchdown (pose theta_c, pre-impact
        swing velocity qc-): the collision model on the measured pre-impact state x_minus with
        the plant's parameters; on success the new stance leg is placed at the touchdown pose
        with the post-impact velocities. Returns the impact and an error message (or None)."""
        imp = solve_impact(self.th.p_plant, x_minus, qc_minus, self.impact_options(theta_c))
        if imp.status != "ok" or not np.all(np.isfinite(imp.x_plus)):
            return imp, f"collision model failed: {imp.status}"
        c, phi = self.cylinder_state()
        new = 1 - self.stance
        self.swing_from = self.leg_q(self.stance)
        self.hip_lock = float(np.sum(imp.x_plus[:3])) - self._torso_angle()
        self.set_stance(new)
        cdot = np.asarray(imp.qo_plus[:2], float)
        self.place(new, imp.x_plus, c, phi, cdot)
        mujoco.mj_step1(self.m, self.d)
        self.swing_to = self._nominal_touchdown_joints(self.obs.leg_state(self.d, new))
        return imp, None

    # -- phases ---------------------------------------------------------------------------------

    def contacts_check(self, k: int) -> tuple[str, str] | None:
        """Before control period k's ``mj_step1``: the last physics step's contacts every
        ``MONITOR_EVERY`` periods (friction use, sole contact points, loss of the stance
        contact)."""
        if k % MONITOR_EVERY == MONITOR_EVERY - 1:
            msg = self.monitor.sample_contacts(self.m, self.d, self.stance)
            if msg is not None:
                return FALL, msg
        return None

    def state_checks(self, k: int, x: np.ndarray, tau2: float) -> tuple[str, str] | None:
        """After control period k's ``mj_step1``: the step monitor's sample of the observed
        stance state x (theta1 range, contact point on the sole, energy of the ankle torque
        tau2 held over the period) and the divergence / fall checks."""
        st = self.stance
        # a foot rolling off the sole is a fall even when the state then runs away
        msg = self.monitor.sample(self.m, self.d, st, x, tau2, self.period)
        if msg is not None:
            return FALL, msg
        p = self.th.p_plant
        fail = check_state(self.d, self.lay, x, p.r0, p.L0, k % MONITOR_EVERY == 0)
        if fail is not None:
            if self.monitor.off_sole_since is not None:
                return FALL, f"contact point off the sole, then {fail[1]}"
            return fail
        return None

    def advance(self, step: int, k: int, tau: float, nsub: int | None = None) -> None:
        """The physics of control period k of step ``step`` (ctrl already written): the
        swing leg (kinematic path at 200 Hz, or the servo), the push on the torso in the
        period's first physics step, ``mj_step2`` and the period's other physics steps.
        nsub: physics steps of the period (default: the control period's)."""
        m, d = self.m, self.d
        nsub = self.nsub if nsub is None else nsub
        if self.opts.swing == "kinematic":
            if k % MONITOR_EVERY == 0:  # the massless leg's path is cosmetic: 200 Hz is plenty
                self._swing_targets(tau)
        else:
            self.servo.apply(d, float(d.time))
        push = self.opts.push
        kick = push is not None and push[0] == step and k == 0
        if kick:
            d.xfrc_applied[self.lay.torso, 0] = push[1] / self.dt
        mujoco.mj_step2(m, d)
        if kick:
            d.xfrc_applied[self.lay.torso, 0] = 0.0
        if nsub > 1:
            mujoco.mj_step(m, d, nsub - 1)

    def control_period(self, step: int, k: int, tau: float) -> tuple[str, str] | None:
        """One control period: observe, check, command, step the physics (nsub steps); the
        per-period Python API (the kinematic ``stance_phase`` runs its compiled twin)."""
        fail = self.contacts_check(k)
        if fail is not None:
            return fail
        m, d, st = self.m, self.d, self.stance
        mujoco.mj_step1(m, d)
        x = self.obs.leg_state(d, st)
        u = self.lqr.command(x, self.noise())
        fail = self.state_checks(k, x, float(u[0]))
        if fail is not None:
            return fail
        self.lqr.apply(d, st, u)
        self.advance(step, k, tau)
        if self.recorder is not None:
            self.recorder.maybe_record(float(d.time), d.qpos[: self.nq_trace], step)
        return None

    def stance_phase(self, step: int) -> tuple[str, str] | None:
        """Single support for the step time T (kinematic) under the LQR law: the compiled
        loop (``sim.ball_walker_loop.stance``), control_period's steps period by period."""
        m, d = self.m, self.d
        self.monitor.start(float(d.time))
        n = self.n_ctrl
        noise, _ = self.noise_block(n)  # every period's value is used
        push = self.opts.push
        kick = push is not None and push[0] == step
        record = self.recorder is not None
        ints, floats = self.stance_params()
        ints = np.array((*ints, self.nsub, n, kick, record), dtype=np.int64)
        f_push = push[1] / self.dt if kick else 0.0
        sw_sign = self.lay.legs[1 - self.stance].leg_sign
        floats = np.array((*floats, f_push, sw_sign))
        views = (d.xpos, d.xipos, d.xmat, d.qpos, d.qvel, d.ctrl, d.xfrc_applied)
        uses = np.zeros((n // MONITOR_EVERY + 1, USE_FIELDS))
        rec_t = np.zeros(n if record else 0)
        rec_q = np.zeros((n, m.nq) if record else (0, m.nq))
        out = np.zeros(4)
        code = loop.stance(
            *native.addresses(m, d),
            ints,
            floats,
            (*views, d.warning.number),
            m.eq_data,
            np.array(self.swing_equalities(), dtype=np.int64),
            self.lqr.K,
            noise,
            self.swing_from,
            self.swing_to,
            self.monitor.state,
            uses,
            rec_t,
            rec_q,
            self.ctrl_max,
            out,
        )
        self.monitor.fold_uses(uses[: int(out[2])])
        if record:
            self.record_rows(rec_t, rec_q, int(out[3]), step)
        return None if code == OK_CODE else self.phase_failure(code, float(out[1]))

    def cylinder_state(self) -> tuple[np.ndarray, float]:
        """Cylinder centre (x, z) and rotation (rad, clockwise positive)."""
        d, lay = self.d, self.lay
        c = d.xpos[lay.cylinder]
        return np.array([c[0], c[2]]), float(d.qpos[self._cyl_rot_q])

    @functools.cached_property
    def _cyl_rot_q(self) -> int:
        m = self.m
        body = self.lay.cylinder
        for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                return int(m.jnt_qposadr[j])
        raise BallwalkError("cylinder has no hinge joint")

    def mechanical_energy(self) -> float:
        """Kinetic + gravitational potential energy of the whole MuJoCo system (J)."""
        mujoco.mj_energyPos(self.m, self.d)
        mujoco.mj_energyVel(self.m, self.d)
        return float(self.d.energy[0] + self.d.energy[1])

    # -- the whole rollout ------------------------------------------------------------------

    def initial_state(self) -> np.ndarray:
        x0 = np.array(self.th.x0, dtype=float)
        for k, v in self.opts.init_perturbation.items():
            x0[STATE_NAMES.index(k)] += v
        return x0

    def begin(self) -> np.ndarray:
        """Place the walker at the start state (plan x0 plus ``init_perturbation``) on stance
        leg a, the swing leg as planned; returns the measured start state."""
        x_start = self.initial_state()
        self.hip_lock = 0.0
        self.start_at(x_start)
        self.swing_from = self.leg_q(1)
        self.swing_to = self._nominal_touchdown_joints(x_start)
        mujoco.mj_step1(self.m, self.d)
        return self.obs.leg_state(self.d, 0)

    def stance_record(
        self, i: int, stance: int, x_start: np.ndarray, c0: np.ndarray, phi0: float
    ) -> tuple[StepRecord, float]:
        """The record of the single support just completed (before the support exchange),
        and the cylinder's measured roll over it (rad)."""
        p = self.th.p_plant
        x_minus = self.obs.leg_state(self.d, stance)
        c1, phi1 = self.cylinder_state()
        roll_stance = phi1 - phi0
        predicted_roll = float(self.th.end_state(x_start)[0] - x_start[0])
        mon = self.monitor
        slip_floor = (c1[0] - c0[0]) - p.r0 * roll_stance
        slip_sole = p.r0 * ((x_minus[0] - x_start[0]) - roll_stance)
        rec = StepRecord(
            step=i,
            stance=LEGS[stance],
            time=float(self.d.time),
            x0=x_start,
            x_minus=x_minus,
            roll_prediction=predicted_roll,  # by the plan_model (summary)
            theta1_min=mon.theta1_min,
            theta1_max=mon.theta1_max,
            contact_min=mon.contact_min if math.isfinite(mon.contact_min) else None,
            contact_max=mon.contact_max if math.isfinite(mon.contact_max) else None,
            contact_on_sole=bool(mon.on_sole),
            friction_use_floor=mon.use_floor,
            friction_use_sole=mon.use_sole,
            slip_floor_m=slip_floor,
            slip_sole_m=slip_sole,
            energy=mon.energy,
            mech_energy=self.mechanical_energy(),
            slip=bool(max(abs(slip_floor), abs(slip_sole)) > SLIP_TOL),
        )
        return rec, roll_stance

    def close_step(
        self, rec: StepRecord, err: str | None, phi0: float, t0: float
    ) -> tuple[str, str] | None:
        """After the support exchange of step ``rec.step`` (started at time t0 with cylinder
        rotation phi0): the step's roll, duration and post-impact state; the run's end
        (status, message) for a failed exchange, an impact outside the friction cone or a
        slip, else None."""
        i = rec.step
        _, phi2 = self.cylinder_state()
        rec.roll = phi2 - phi0  # step start to the next step's start (after the impact)
        rec.duration = float(self.d.time) - t0
        if err is None:
            x_plus = self.obs.leg_state(self.d, self.stance)
            rec.x_plus = x_plus
            rec.x_plus_error = float(np.max(np.abs(x_plus - self.th.x0)))
        if err is not None:
            return ERROR, f"step {i}: {err}"
        if isinstance(rec.impact, CollisionImpact) and rec.impact.impact_cones_ok is False:
            rec.slip = True
            return SLIP, f"step {i}: impact impulse outside the friction cone (foot would slip)"
        if rec.slip:
            slip = max(abs(rec.slip_floor_m), abs(rec.slip_sole_m))
            return SLIP, (
                f"step {i}: contact slipped {slip * 1e3:.1f} mm (tolerance {SLIP_TOL * 1e3:g} mm)"
            )
        return None

    def start_step(self, i: int, x_start: np.ndarray) -> StepStart:
        """What step i's record needs from its start (measured start state ``x_start``)."""
        c0, phi0 = self.cylinder_state()
        t0 = float(self.d.time)
        self.t_step_start = t0
        return StepStart(i, self.stance, x_start, c0, phi0, t0)

    def finish_step(
        self, st: StepStart, sp: SwingPlan | None = None
    ) -> tuple[StepRecord, tuple[str, str] | None]:
        """After step ``st.step``'s single support: its record, the support exchange (contact
        swing: MuJoCo's impact under the swing plan ``sp``; kinematic: ``exchange_kinematic``)
        and ``close_step``'s end of the run (or None)."""
        rec, roll_stance = self.stance_record(st.step, st.stance, st.x_start, st.c0, st.phi0)
        self.touchdown.note_roll(roll_stance, rec.roll_prediction)
        if sp is not None:
            rec.impact, err = self.contact.exchange(rec.x_minus, sp), None
        else:
            rec.impact, err = self.exchange_kinematic(rec.x_minus, st.x_start)
        return rec, self.close_step(rec, err, st.phi0, st.t0)

    def walk_step(
        self, i: int, x_start: np.ndarray
    ) -> tuple[StepRecord | None, tuple[str, str] | None]:
        """Step i from the measured start state ``x_start``: single support and support
        exchange. Returns its record (None when the step failed before the exchange) and the
        run's end (status, message), or None when the walk goes on."""
        st = self.start_step(i, x_start)
        sp = None
        if self.opts.swing == "contact":
            sp = self.contact.plan_swing(x_start)
            if sp.error is not None:
                return None, (ERROR, f"step {i}: {sp.error}")
            fail = self.contact.phase(i)
        else:
            fail = self.stance_phase(i)
        if fail is not None:
            self._partial = (self.monitor.theta1_min, self.monitor.theta1_max)
            return None, fail
        return self.finish_step(st, sp)

    def run(self) -> RolloutResult:
        """Walk ``opts.steps`` steps; never raises for a physical failure (status instead)."""
        wall0 = time.perf_counter()
        x_start = self.begin()
        steps: list[StepRecord] = []
        status, message = OK, ""
        for i in range(self.opts.steps):
            rec, end = self.walk_step(i, x_start)
            if rec is not None:
                steps.append(rec)
            if end is not None:
                status, message = end
                break
            x_start = rec.x_plus
        result = self.result(steps, status, message, time.perf_counter() - wall0)
        if self.recorder is not None:
            result.trace = self.recorder.trace()
        return result

    def result(
        self, steps: list[StepRecord], status: str, message: str, wall: float
    ) -> RolloutResult:
        """The rollout's result from its completed steps, at the run's current time."""
        total_roll = total_time = 0.0
        for rec in steps:
            total_roll += rec.roll
            total_time += rec.duration
        totals = RunTotals(
            roll=total_roll,
            duration=total_time,
            partial_theta1=self._partial,
            wall_s=wall,
            physics_steps=round(float(self.d.time) / self.dt),
            control_period=self.period,
            timestep=self.dt,
        )
        summary = summarize(
            steps, totals, self.opts, self.th.p_plant, self.plant.overrides, self.th.x0
        )
        return RolloutResult(WALKER, status, message, steps, summary)


@dataclass(frozen=True)
class StepStart:
    """A step's start: its index, stance leg, measured start state, cylinder centre (x, z) and
    rotation (rad), and time (s)."""

    step: int
    stance: int
    x_start: np.ndarray
    c0: np.ndarray
    phi0: float
    t0: float


def collision_record(
    imp: ImpactResult,
    reset_status: str,
    reset_wall_s: float,
    predicted_x_plus: np.ndarray | None = None,
) -> CollisionImpact:
    """The step record's impact part for a collision-model exchange (kinematic swing)."""
    return CollisionImpact(
        reset_status=reset_status,
        reset_wall_s=reset_wall_s,
        impact_status=imp.status,
        qc_minus=imp.qc_minus,
        impulses={k: getattr(imp, k) for k in ("F0", "F1", "F2", "F3")},
        impact_cones_ok=imp.cone_ok,
        x_plus_collision=imp.x_plus,
        x_plus_reset_prediction=predicted_x_plus,
    )
