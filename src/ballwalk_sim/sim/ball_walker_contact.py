"""The ball walker's contact swing in MuJoCo: a servoed real swing foot sent to the touchdown
pose and velocity at T, single support until its sole touches the cylinder, and MuJoCo's own
impact with the collision model's prediction beside it.

The impact is taken as the collision model (Zheng & Yamane, (17)-(29)) takes it, as far as a
physical simulation can: it starts at the instant of touchdown (``locate_touchdown``: a contact
found a physics step late would throw the foot back by its penetration), and during it each
half of the lump turns with its own leg, the halves pinned at the hip (constraint (22); the
run-ready model's split lump, ``sim.ball_walker_mjcf.split_lump``). What MuJoCo cannot take:
the model's swing-side lump half turning with the swing leg BEFORE the impact (a rigid lump
turns with the stance leg), measured in ``analysis.ball_walker_impact``.

``ContactSwing`` works on the ``BallWalkerRun`` that owns it (its model, data, observer, LQR,
servo and monitor). Frames: MuJoCo x forward, z up; impulses in world (x, z), N s.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.control.ball_walker import leg_coordinates, named_id
from ballwalk_sim.control.ball_walker_swing_reaction import SAMPLES as SWING_SAMPLES
from ballwalk_sim.control.ball_walker_swing_reaction import (
    SwingGeometry,
    SwingReactionPredictor,
    feedforward_table,
)
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim import ball_walker_contact_loop as cloop
from ballwalk_sim.sim.ball_walker_mjcf import LOCK_LUMP, LUMP_HALF, LUMP_HINGE
from ballwalk_sim.sim.ball_walker_monitor import MONITOR_EVERY, USE_FIELDS
from ballwalk_sim.sim.ball_walker_record import MujocoImpact
from ballwalk_sim.sim.result import FALL
from ballwalk_sim.theory.ball_walker.collision import solve_impact

if TYPE_CHECKING:  # the run owns its contact swing; imported for the annotation only
    from ballwalk_sim.sim.ball_walker import BallWalkerRun, SwingPlan

FINE_WINDOW = 0.04  # s before T from which the phase runs physics step by physics step
# how the lump is held during the impact window (``ContactSwing.exchange``):
#   split      each lump half rotates with its leg, the halves pinned at the hip: the collision
#              model's structure (beta shares, constraint (22), F3 at the hip)
#   old-hip    the whole lump locked to the old stance leg, the new hip free
#   both-hips  the whole lump locked to both legs
LUMP_MODES = ("split", "old-hip", "both-hips")
# m: the swing sole's penetration at which the impact step starts (``locate_touchdown``). A
# contact found d deep after a physics step pushes the foot back out by ~ d dt / tc^2 (tc = the
# contact's solref time constant): 95 mm/s measured at d = 76 um, 1.5 m/s approach; at this depth
# ~6 mm/s. Above the convex collision tolerance (1e-6 m), so both sole edges are found.
TOUCH_DEPTH = 5e-6


class ContactSwing:
    """Real swing foot, real touchdown, real impact (contact mode of ``BallWalkerRun``)."""

    def __init__(self, run: BallWalkerRun) -> None:
        self.run = run
        self.ff = np.zeros((1, 2))  # the swing compensation's stance feed-forward table
        # the compiled single support's buffer length (noise values, trace rows); None: a
        # whole step's (a test sets a few, so the loop returns and resumes many times)
        self.block: int | None = None
        # called as hook(phase) after every mj_step1 of the support exchange (phase "touchdown",
        # "impact" or "rejoin"; ``analysis.ball_walker_rejoin``); None: nothing
        self.step_hook: Callable[[str], None] | None = None
        if run.opts.swing != "contact":
            return
        m = run.m
        self.lump = named_id(m.body, "body", LUMP_HALF)
        self.lump_q = int(m.jnt_qposadr[named_id(m.joint, "joint", LUMP_HINGE)])
        self.lock_lump = named_id(m.equality, "equality", LOCK_LUMP)
        self.lock_lump_leg = tuple(
            named_id(m.equality, "equality", f"{LOCK_LUMP}_{leg}") for leg in ("a", "b")
        )

    def hold_lump(self) -> None:
        """Single support: the lump halves one rigid lump (the hinge locked where it is)."""
        run = self.run
        run.m.eq_data[self.lock_lump, 0] = run.d.qpos[self.lump_q]
        run.d.eq_active[self.lock_lump] = 1

    def impact_locks(self, mode: str) -> None:
        """Switch the locks for the impact window (``LUMP_MODES``); the old hip stays locked."""
        run = self.run
        m, d = run.m, run.d
        new = 1 - run.stance
        hip_new = float(d.qpos[run.lay.legs[new].hip_q])
        if mode == "split":
            d.eq_active[self.lock_lump] = 0
            e = self.lock_lump_leg[new]
            m.eq_data[e, 0] = d.qpos[self.lump_q] - hip_new
            d.eq_active[e] = 1
        elif mode == "both-hips":
            e = run.act.lock_hip[new]
            m.eq_data[e, 0] = hip_new
            d.eq_active[e] = 1
        elif mode != "old-hip":
            raise ValueError(f"lump mode must be one of {LUMP_MODES}, not {mode!r}")

    def swing_joint_target(
        self, x_sf: np.ndarray, theta_c: np.ndarray, qc_minus: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Swing joints (hip, slide, ankle) and rates at touchdown from the touchdown pose and
        pre-impact velocity qc- = [xdot, ydot, alphadot, theta2dot, ldot], given the stance
        leg's (predicted) end state x_sf (the torso is locked to the stance leg)."""
        run = self.run
        L = run.lay.legs[1 - run.stance]
        b_s, bd_s = float(np.sum(x_sf[:3])), float(np.sum(x_sf[4:7]))
        b_c = float(np.sum(theta_c[:3]))
        bd_c = float(qc_minus[2] + qc_minus[3])
        q1 = np.array(
            [b_c - b_s + run.hip_lock, theta_c[3] * L.leg_sign, theta_c[2] / L.ankle_sign]
        )
        qd1 = np.array([bd_c - bd_s, qc_minus[4] * L.leg_sign, qc_minus[3] / L.ankle_sign])
        return q1, qd1

    def plan_swing(self, x_start: np.ndarray) -> SwingPlan:
        """Once per step: predict the stance end state x_sf = Phi(T) x_start (or the nonlinear
        step, plan_model nonlinear) with the nominal closed loop, run the reset (or take the
        plan's qc-) and plan the servo's path to that touchdown pose and velocity at T; with a
        swing compensation, its stance feed-forward along that path (``feedforward``)."""
        run = self.run
        x_sf = run.th.end_state(x_start)
        sp = run.swing_plan(x_start, 0.0, x_start)
        if sp.error is not None:
            return sp
        q1, qd1 = self.swing_joint_target(x_sf, sp.theta_c, sp.qc_minus)
        sw = 1 - run.stance
        L = run.lay.legs[sw]
        q0 = run.leg_q(sw)
        qd0 = run.d.qvel[[L.hip_v, L.leg_v, L.ankle_v]].copy()
        t0 = float(run.d.time)
        run.servo.plan(sw, t0, q0, qd0, run.t_step_start + run.opts.step_time, q1, qd1)
        mode = run.opts.swing_compensation
        if mode != "none":
            geo = SwingGeometry(run.hip_lock, L.leg_sign, L.ankle_sign)
            self.ff = feedforward_table(self.reaction, mode, x_start, run.servo, t0, geo)
        return sp

    @functools.cached_property
    def reaction(self) -> SwingReactionPredictor:
        """The swing foot's reaction predicted on the nominal model (swing_compensation)."""
        th = self.run.th
        return SwingReactionPredictor(th.p_nom, th.K, self.run.opts.step_time)

    def touchdown(self) -> bool:
        """True when the swing sole touches the cylinder (contacts of the current step1)."""
        run = self.run
        d, sw_sole, cyl = run.d, run.lay.legs[1 - run.stance].sole, run.lay.cylinder_geom
        for i in range(d.ncon):
            g = d.contact[i].geom
            if (g[0] == sw_sole and g[1] == cyl) or (g[1] == sw_sole and g[0] == cyl):
                return True
        return False

    def sole_contact(self) -> tuple[float, float]:
        """The swing sole's deepest contact with the cylinder (current ``mj_step1``): its
        penetration (m, > 0 inside) and approach speed (m/s, > 0 closing), or (0, 0)."""
        run = self.run
        m, d, lay = run.m, run.d, run.lay
        sole = lay.legs[1 - run.stance].sole
        depth, speed = 0.0, 0.0
        jac = [np.zeros((3, m.nv)), np.zeros((3, m.nv))]
        for i in range(d.ncon):
            c = d.contact[i]
            if sole not in (c.geom[0], c.geom[1]) or lay.cylinder_geom not in c.geom:
                continue
            if -c.dist <= depth:
                continue
            for k in range(2):
                mujoco.mj_jac(m, d, jac[k], None, c.pos, m.geom_bodyid[c.geom[k]])
            # the frame's normal points from geom1 to geom2: closing = -(v2 - v1) . n
            speed = -float(np.asarray(c.frame[:3]) @ ((jac[1] - jac[0]) @ d.qvel))
            depth = -float(c.dist)
        return depth, speed

    def locate_touchdown(self) -> float:
        """Move the state back along its velocities to the instant the swing sole is
        ``TOUCH_DEPTH`` deep (mj_integratePos over -tau, tau < one physics step, so the error is
        O(a tau^2) ~ 1e-7 m); kept only if the sole still touches. Returns tau (s)."""
        run = self.run
        m, d = run.m, run.d
        depth, speed = self.sole_contact()
        if speed <= 0.0 or depth <= TOUCH_DEPTH:
            return 0.0
        tau = min((depth - TOUCH_DEPTH) / speed, run.dt)
        mujoco.mj_integratePos(m, d.qpos, d.qvel, -tau)
        d.time -= tau
        mujoco.mj_step1(m, d)
        if self.touchdown():
            return tau
        mujoco.mj_integratePos(m, d.qpos, d.qvel, tau)
        d.time += tau
        mujoco.mj_step1(m, d)
        return 0.0

    def phase(self, step: int) -> tuple[str, str] | None:
        """Single support until the swing sole touches the cylinder (real MuJoCo contact).

        Coarse (one control period a pass) until ``FINE_WINDOW`` before T, then physics step
        by physics step so the touchdown is caught in the step it happens (control still
        ZOH): the compiled loop ``sim.ball_walker_contact_loop.single_support``, called again
        while its buffers fill; then ``locate_touchdown``."""
        run = self.run
        m, d, servo = run.m, run.d, run.servo
        if not servo.active:
            raise BallwalkError("contact swing phase without a swing plan")
        T = run.opts.step_time
        run.monitor.start(float(d.time))
        push = run.opts.push
        kick = push is not None and push[0] == step
        record = run.recorder is not None
        ints, floats = run.stance_params()
        sole = run.lay.legs[1 - run.stance].sole
        ff_on = run.opts.swing_compensation != "none"
        ints = np.array((*ints, run.nsub, kick, record, sole, ff_on), dtype=np.int64)
        t0 = run.t_step_start
        window = (t0 + T - FINE_WINDOW, t0 + 0.5 * T, t0 + 1.5 * T)
        ff_grid = (servo.t0, T / (SWING_SAMPLES - 1))
        floats = np.array((*floats, push[1] / run.dt if kick else 0.0, *window, *ff_grid))
        # buffers: the control periods up to the touchdown deadline 1.5 T (noise) and the
        # physics steps (trace rows), or ``block`` of each
        n = self.block or run.n_ctrl * 3 // 2 + 4
        uses = np.zeros((n // MONITOR_EVERY + 2, USE_FIELDS))
        rows = (self.block or round(1.5 * T / run.dt) + 4) if record else 0
        rec_t, rec_q = np.zeros(rows), np.zeros((rows, m.nq))
        views = (d.xpos, d.xipos, d.xmat, d.qpos, d.qvel, d.ctrl, d.xfrc_applied)
        views = (*views, d.warning.number, d.qfrc_bias)
        pos, out = np.zeros(6, dtype=np.int64), np.zeros(1)
        while True:
            noise, settle = run.noise_block(n)
            code = cloop.single_support(
                *native.addresses(m, d),
                ints,
                floats,
                views,
                run.lqr.K,
                noise,
                self.ff,
                (servo.coef, servo.spec, servo.gains, servo.ids),
                run.monitor.state,
                uses,
                rec_t,
                rec_q,
                pos,
                out,
            )
            settle(int(pos[cloop.NOISE_AT]))
            run.monitor.fold_uses(uses[: pos[cloop.USE_AT]])
            if record:
                run.record_rows(rec_t, rec_q, int(pos[cloop.REC_AT]), step)
            pos[cloop.NOISE_AT] = pos[cloop.USE_AT] = pos[cloop.REC_AT] = 0
            if code != cloop.BUFFERS:
                break
        if code == cloop.TOUCHDOWN:
            self.locate_touchdown()
            return None
        if code == cloop.SWING_LATE:
            return FALL, f"swing foot did not touch down by t = {d.time:.3f} s"
        return run.phase_failure(code, float(out[0]))

    def _contact_impulses(self, acc: dict[str, np.ndarray]) -> None:
        """Add this physics step's contact forces times dt (world x, z; on the cylinder's
        partner from the cylinder, F0 on the cylinder from the floor) to ``acc``."""
        run = self.run
        m, d, lay = run.m, run.d, run.lay
        f = np.zeros(6)
        new_sole = lay.legs[1 - run.stance].sole
        old_sole = lay.legs[run.stance].sole
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if lay.cylinder_geom not in (g1, g2):
                continue
            mujoco.mj_contactForce(m, d, i, f)
            fr = np.asarray(c.frame).reshape(3, 3)
            w = fr.T @ f[:3]  # force on geom2 from geom1 (world)
            other = g1 if g2 == lay.cylinder_geom else g2
            on_other = w if g2 == other else -w
            key = {lay.floor: "F0", new_sole: "F1", old_sole: "F2"}.get(other)
            if key is None:
                continue
            vec = -on_other if key == "F0" else on_other  # F0: floor -> cylinder
            acc[key] += np.array([vec[0], vec[2]]) * run.dt

    def impact_window(self, steps: int) -> dict[str, np.ndarray]:
        """``steps`` physics steps (the first one's ``mj_step1`` already done), ctrl held; the
        contact impulses F0, F1, F2 over them (``_contact_impulses``)."""
        m, d = self.run.m, self.run.d
        acc = {k: np.zeros(2) for k in ("F0", "F1", "F2")}
        for j in range(steps):
            if j:
                self._step1("impact")
            mujoco.mj_step2(m, d)
            self._contact_impulses(acc)
        self._step1("impact")
        return acc

    def _step1(self, phase: str) -> None:
        """``mj_step1`` of the support exchange, then ``step_hook`` (if any)."""
        mujoco.mj_step1(self.run.m, self.run.d)
        if self.step_hook is not None:
            self.step_hook(phase)

    def lump_rates(self) -> np.ndarray:
        """Angular rates (rad/s, about +y) of the torso and of the lump half."""
        run, v = self.run, np.zeros(6)
        out = np.zeros(2)
        for k, body in enumerate((run.lay.torso, self.lump)):
            mujoco.mj_objectVelocity(run.m, run.d, mujoco.mjtObj.mjOBJ_BODY, body, v, 0)
            out[k] = v[1]
        return out

    def exchange(
        self, x_minus: np.ndarray, sp: SwingPlan, window: int = 10, lump: str = "split"
    ) -> MujocoImpact:
        """Real MuJoCo impact: the new leg's hip servo, slide and ankle go free (zero ctrl), the
        lump is held as ``lump`` says (``LUMP_MODES``; default the collision model's split) and
        the contacts resolve for ``window`` physics steps (the stance leg's last command held);
        then the new leg takes the whole lump (hip lock at its current angle, so no jump; the
        part of the lump that rotated with the old leg re-joins: an impulse the lumped model
        does not have, measured as its I * change of angular rate) for ``window`` more steps
        under the LQR law.

        The collision model (``solve_impact``) is applied to the measured pre-impact state
        ``x_minus`` and the measured qc- (the new leg's coordinates at the touchdown step)."""
        run = self.run
        m, d, lay = run.m, run.d, run.lay
        old, new = run.stance, 1 - run.stance
        _, qd_c = leg_coordinates(m, d, lay, new, run.th.p_plant.L0)
        x_c = run.obs.leg_state(d, new)
        pred = solve_impact(run.th.p_plant, x_minus, qd_c, run.impact_options(x_c[:4]))
        run.servo.active = False
        run.servo.apply(d, float(d.time))
        self.impact_locks(lump)
        self._step1("touchdown")  # the impact step's constraints with the impact's locks
        acc = self.impact_window(window)
        x_impact = run.obs.leg_state(d, new)
        w_before = self.lump_rates()
        run.hip_lock = float(d.qpos[lay.legs[new].hip_q])
        run.swing_from = run.leg_q(old)
        run.set_stance(new)
        for j in range(window):
            if j:
                self._step1("rejoin")
            x = run.obs.leg_state(d, new)
            run.lqr.apply(d, new, run.lqr.command(x))
            mujoco.mj_step2(m, d)
        self._step1("rejoin")
        # the lump bodies that did not rotate with the new leg during the window re-join it
        rejoined = {"split": [0], "old-hip": [0, 1], "both-hips": []}[lump]
        inertia = [m.body_inertia[lay.torso][1], m.body_inertia[self.lump][1]]
        dw = self.lump_rates() - w_before
        rejoin = float(sum(inertia[k] * dw[k] for k in rejoined))
        return MujocoImpact(
            qc_minus_measured=qd_c,
            x_plus_collision=pred.x_plus,
            impact_status=pred.status,
            impulses_model={k: getattr(pred, k) for k in ("F0", "F1", "F2", "F3")},
            impulses=acc,
            rejoin_impulse=rejoin,
            reset_status=sp.reset_status,
            reset_wall_s=sp.reset_wall_s,
            qc_minus_planned=sp.qc_minus,
            x_plus_impact=x_impact,
            lump=lump,
        )
