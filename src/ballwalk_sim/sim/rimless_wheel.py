"""MuJoCo simulation of the rimless wheel with torso: impacts from contacts, per-step records.

Loop per physics step: ``mj_step1`` (kinematics and collision of the current state, so the
contacts read are those of this state), contact events, controller (probes), ``mj_step2``.

An impact is the touch-down of the spoke ahead of the stance spoke. Because MuJoCo reports a
contact only after penetration, the detected impact is up to one step late: the pre-impact
speed is corrected to the crossing instant, v- = v(t) - a tau with tau = depth / approach
speed and a the last acceleration of the wheel. The post-impact speed is measured once the
old stance foot has left the ground and at least ``settle`` seconds have passed, and
extrapolated back to the crossing instant with the current acceleration.

Speeds are the stance angular speed theta1_dot = phi_dot (rad/s, positive forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ballwalk_sim.control.rimless_wheel import ControllerState, OutputFollowingController
from ballwalk_sim.sim.events import active_contacts, contact_info, crossing_time_back
from ballwalk_sim.sim.result import DIVERGED, FALL, OK, SLIP, RolloutResult
from ballwalk_sim.sim.rimless_wheel_record import RimlessImpact, impact_from_pending, summarize
from ballwalk_sim.sim.scenario import Push

WALKER = "rimless-wheel"


@dataclass
class SimConfig:
    """Run limits. Lengths in m, times in s."""

    settle: float = 1e-3  # minimum time after the crossing before v+ is measured
    max_stance_time: float = 6.0  # no impact within this time: the wheel stopped (fall)
    min_hub_height: float = 0.5  # hub below this fraction of the leg length: fall
    max_slip: float = 0.01  # stance-foot slip (m) within one stance above this: slip


@dataclass
class SavedState:
    """A MuJoCo state right after an impact, with what is needed to re-run one stance."""

    physics: np.ndarray  # mj_getState(mjSTATE_INTEGRATION)
    controller: ControllerState
    vplus: float  # post-impact speed extrapolated to the crossing instant
    accel: float  # wheel acceleration at the saved instant (rad/s^2)
    elapsed: float  # time since the crossing at the saved instant (s)


@dataclass
class WheelSim:
    """A compiled plant plus controller, stepping with impact detection."""

    model: mujoco.MjModel
    controller: OutputFollowingController
    n_spokes: int
    leg_length: float
    foot_radius: float
    config: SimConfig = field(default_factory=SimConfig)

    def __post_init__(self) -> None:
        m = self.model
        self.data = mujoco.MjData(m)
        self.alpha = 2 * math.pi / self.n_spokes
        self.feet = np.array([m.geom(f"foot{k}").id for k in range(self.n_spokes)])
        self.floor = np.array([m.geom("floor").id])
        self.foot_index = {int(g): k for k, g in enumerate(self.feet)}
        self.hub = m.body("hub").id
        self.i_wheel = int(m.jnt_dofadr[m.joint("wheel").id])
        self.q_wheel = int(m.jnt_qposadr[m.joint("wheel").id])
        self.q_z = int(m.jnt_qposadr[m.joint("z").id])
        self.has_torso = m.njnt > 3
        self.spec_state = mujoco.mjtState.mjSTATE_INTEGRATION

    # --- initial state ----------------------------------------------------------------------

    def set_post_impact(self, vplus: float, stance: int = 0) -> None:
        """Just after an impact: theta1 = -alpha/2, theta2 = 0, rolling at speed ``vplus``.

        The stance foot (spoke ``stance``) touches the floor at x = 0; the torso moves with
        the wheel (y_dot = 0).
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        th1 = -self.alpha / 2
        r, dd = self.foot_radius, self.leg_length - self.foot_radius
        phi = th1 - stance * self.alpha
        d.qpos[:] = 0.0
        base = m.body_pos[self.hub]  # slide joints measure from the body's rest position
        d.qpos[0] = dd * math.sin(th1) - base[0]
        d.qpos[1] = r + dd * math.cos(th1) - base[2]
        d.qpos[2] = phi
        d.qvel[0] = vplus * (r + dd * math.cos(th1))
        d.qvel[1] = -vplus * dd * math.sin(th1)
        d.qvel[2] = vplus
        if self.has_torso:
            d.qpos[3] = -phi  # theta2 = phi + q_t = 0
            d.qvel[3] = 0.0
        mujoco.mj_forward(m, d)
        self.controller.reset(m, d, stance=stance, t_impact=0.0)

    def theta1(self, stance: int) -> float:
        th = self.data.qpos[self.q_wheel] + stance * self.alpha
        return th - 2 * math.pi * round(th / (2 * math.pi))

    def save(self, vplus: float, accel: float, elapsed: float) -> SavedState:
        st = np.zeros(mujoco.mj_stateSize(self.model, self.spec_state))
        mujoco.mj_getState(self.model, self.data, st, self.spec_state)
        c = self.controller.state
        return SavedState(
            st, ControllerState(c.stance, c.t_impact, c.u, c.countdown), vplus, accel, elapsed
        )

    def restore(self, saved: SavedState, dv: float = 0.0) -> None:
        """Restore a saved state; with ``dv`` the post-impact speed is changed by ``dv``.

        The wheel's rolling velocity (hub x, z and phi rates) is scaled; the torso's
        relative rate (the output's rate) is kept.
        """
        m, d = self.model, self.data
        mujoco.mj_setState(m, d, saved.physics, self.spec_state)
        if dv:
            v_now = d.qvel[self.i_wheel]
            scale = (v_now + dv) / v_now
            d.qvel[:3] *= scale
        c = saved.controller
        self.controller.state = ControllerState(c.stance, c.t_impact, c.u, c.countdown)
        mujoco.mj_forward(m, d)

    # --- main loop ------------------------------------------------------------------------------

    def run(
        self,
        steps: int,
        push: Push | None = None,
        trace=None,
        save_states: bool = False,
        stop_after_impacts: int | None = None,
    ) -> RolloutResult:
        """Simulate until ``steps`` impacts (each with its v+) or a failure status.

        Returns a RolloutResult whose ``steps`` hold one record per impact; with
        ``save_states`` each record's post-impact SavedState is kept in ``self.saved``.
        The hot loop reads foot heights (sphere-plane distance = centre height - r, MuJoCo's
        contact test with zero margin) instead of scanning contacts; full contact data
        (depth, normal speed) is read only at impact instants.
        """
        m, d, ctrl, cfg = self.model, self.data, self.controller, self.config
        dt = m.opt.timestep
        self.saved = []
        records: list[RimlessImpact] = []
        pending: dict | None = None  # impact waiting for its v+
        wheel_dof, hub, n = self.i_wheel, self.hub, self.n_spokes
        feet = [int(g) for g in self.feet]
        r = self.foot_radius
        xpos = d.geom_xpos
        prev_acc = float(d.qacc[wheel_dof])
        t_stance_start = float(d.time)
        k = ctrl.state.stance
        stance_foot, front, rear = feet[k], feet[(k - 1) % n], feet[(k + 1) % n]
        x_start, phi_start = float(xpos[stance_foot, 0]), float(d.qpos[self.q_wheel])
        max_pen, max_track = 0.0, 0.0
        push_armed = push is not None
        push_left = 0
        hub_min = cfg.min_hub_height * self.leg_length
        status, message = OK, ""
        rear_clear = False  # the rear spoke has left the floor since the last impact/start
        has_torso = self.has_torso
        front_arr = [np.array([feet[(j - 1) % n]]) for j in range(n)]
        counter = 0
        # hot-loop locals: MjData array views (each d.<array> access builds a new view) and
        # bound functions
        qvel, qacc = d.qvel, d.qacc
        step1, step2, act, isfinite = mujoco.mj_step1, mujoco.mj_step2, ctrl.act, math.isfinite
        while True:
            step1(m, d)
            counter += 1
            # -- failures -------------------------------------------------------------------
            # (sim/batch.py mirrors this loop bit for bit: keep the two in step)
            if not isfinite(qvel[wheel_dof]):
                status, message = DIVERGED, f"non-finite state at t = {d.time:.4f} s"
                break
            if counter % 64 == 0:
                if d.warning.number.any():
                    status, message = DIVERGED, f"MuJoCo warning at t = {d.time:.4f} s"
                    break
                if d.xpos[hub, 2] < hub_min:
                    status = FALL
                    message = f"hub below {hub_min:.3g} m at t = {d.time:.4f} s"
                    break
                if d.time - t_stance_start > cfg.max_stance_time:
                    status = FALL
                    message = f"no impact within {cfg.max_stance_time:g} s (stopped)"
                    break
            # -- contact events from foot heights ---------------------------------------------
            if xpos[rear, 2] < r:
                if rear_clear and pending is None:
                    status = FALL
                    message = f"rolled back onto the rear spoke at t = {d.time:.4f} s"
                    break
            else:
                rear_clear = True
            pen = r - xpos[stance_foot, 2]
            if pen > max_pen:
                max_pen = pen
            rows = None
            if pending is None and xpos[front, 2] < r:
                # candidate touch-down; the stance spoke is relabelled only once MuJoCo's
                # collision reports the front foot on the floor
                rows = active_contacts(m, d, front_arr[k], self.floor).get(front)
            if rows:
                info = contact_info(m, d, rows[0], front)
                tau = crossing_time_back(info.dist, info.normal_speed, dt)
                v_now = float(d.qvel[wheel_dof])
                vminus = v_now - prev_acc * tau
                t_cross = float(d.time) - tau
                slip = (float(xpos[stance_foot, 0]) - x_start) - r * (
                    float(d.qpos[self.q_wheel]) - phi_start
                )
                pending = {
                    "t_impact": t_cross,
                    "vminus": vminus,
                    "stance_angle": self.theta1(k) - vminus * tau,
                    "tracking_error": max_track,
                    "slip": slip,
                    "penetration_max": max_pen,
                    "energy": self._energy(),
                    "old_foot": stance_foot,
                }
                if abs(slip) > cfg.max_slip:
                    status = SLIP
                    message = f"stance foot slipped {slip:.4g} m in step {len(records)}"
                    break
                k = (k - 1) % n
                ctrl.on_impact(m, d, stance=k, t_impact=t_cross)
                stance_foot, front, rear = feet[k], feet[(k - 1) % n], feet[(k + 1) % n]
                x_start, phi_start = float(xpos[stance_foot, 0]), float(d.qpos[self.q_wheel])
                rear_clear = False
                max_pen, max_track = 0.0, 0.0
                t_stance_start = t_cross
            elif (
                pending is not None
                and xpos[pending["old_foot"], 2] >= r
                and (d.time - pending["t_impact"] >= cfg.settle)
            ):
                # post-impact speed, extrapolated back to the crossing instant
                elapsed = float(d.time) - pending["t_impact"]
                vplus = float(d.qvel[wheel_dof]) - prev_acc * elapsed
                records.append(impact_from_pending(pending, vplus))
                if save_states:
                    self.saved.append(self.save(vplus, prev_acc, elapsed))
                pending = None
                if push_armed and push is not None and len(records) == push.step:
                    push_left = 1
                    push_armed = False
                if len(records) >= steps or (
                    stop_after_impacts is not None and len(records) >= stop_after_impacts
                ):
                    break
            # -- control and integration ----------------------------------------------------
            act(m, d)
            if has_torso and ctrl.last_error > max_track:
                max_track = ctrl.last_error
            if push_left:
                d.xfrc_applied[hub, 0] = push.impulse / dt
            step2(m, d)
            if push_left:
                d.xfrc_applied[hub, 0] = 0.0
                push_left = 0
            prev_acc = float(qacc[wheel_dof])
            if trace is not None:
                trace.maybe_record(d.time, d.qpos, len(records))
        summary = {**summarize(records), "physics_steps": counter - 1}  # mj_step2 calls
        return RolloutResult(
            WALKER, status, message, records, summary, trace.trace() if trace is not None else None
        )

    def _energy(self) -> float:
        """Total mechanical energy (J): kinetic + gravitational potential (floor at z = 0)."""
        m, d = self.model, self.data
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        return float(d.energy[0] + d.energy[1])

    def stance_vminus(self, saved: SavedState, dv: float = 0.0) -> tuple[float, float]:
        """Re-run one stance from a saved post-impact state (speed changed by ``dv``).

        Returns (v+ at the crossing instant, v- at the next impact) in rad/s.
        """
        self.restore(saved, dv)
        vplus = saved.vplus + dv
        res = self.run(1, stop_after_impacts=1)
        if not res.steps:
            raise RuntimeError(f"one-stance re-run failed: {res.status} {res.message}")
        return vplus, float(res.steps[0].vminus)
