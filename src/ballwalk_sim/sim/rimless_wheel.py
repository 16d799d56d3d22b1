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
import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.control.rimless_wheel import (
    CS_LAST_ERROR,
    CS_NOISE_POS,
    LAW_SIGMA,
    ControllerState,
    OutputFollowingController,
    act_kernel,
)
from ballwalk_sim.sim.events import active_contacts, contact_info, crossing_time_back
from ballwalk_sim.sim.result import DIVERGED, FALL, OK, SLIP, RolloutResult, TraceRecorder
from ballwalk_sim.sim.rimless_wheel_record import RimlessImpact, impact_from_pending, summarize
from ballwalk_sim.sim.scenario import Push

WALKER = "rimless-wheel"

# _loop_kernel's events (returned to WheelSim.run)
_EV_NOISE, _EV_TRACE, _EV_LIMIT, _EV_NONFINITE, _EV_WARNING, _EV_LOW = range(6)
_EV_STALLED, _EV_ROLLBACK, _EV_TOUCHDOWN, _EV_VPLUS = range(6, 10)
# loop state slots: ints (li) and floats (lf)
_COUNTER, _PENDING, _OLD_FOOT, _REAR_CLEAR, _STANCE_FOOT, _FRONT, _REAR = range(7)
_LI_SIZE = 7
_PREV_ACC, _T_STANCE_START, _MAX_PEN, _MAX_TRACK, _PENDING_T = range(5)
_LF_SIZE = 5
_step1, _step2 = native.mj_step1, native.mj_step2


@numba.njit(cache=True)
def _loop_kernel(
    m, d, qvel, qacc, xpos, geom_xpos, warnings, xfrc, law_args, cs, law, ix, noise,
    li, lf, cf, ci, phase, trace_next, push_force,
):  # fmt: skip
    """WheelSim.run's physics steps until an event (its code is returned).

    Per step: ``mj_step1``, the failure checks (every 64th step the costlier ones), the foot
    heights (a sphere foot touches the plane when its centre height is below its radius, the
    contact test with zero margin), the controller (``act_kernel``), ``mj_step2``. With
    ``phase`` 1 the first step resumes after its events (at the controller). cf: foot radius,
    minimum hub height (m), maximum stance time, settle time (s); ci: the wheel dof, the hub
    body, has torso, actuated, the physics-step limit. ``push_force`` (N along +x on the hub)
    acts during the first ``mj_step2``.
    """
    wheel, hub, has_torso, actuated, limit = ci[0], ci[1], ci[2], ci[3], ci[4]
    r, hub_min, max_stance, settle = cf[0], cf[1], cf[2], cf[3]
    time = law_args[3]
    while True:
        if phase == 0:
            if actuated and law[LAW_SIGMA] > 0 and cs[CS_NOISE_POS] >= noise.shape[0]:
                return _EV_NOISE
            if li[_COUNTER] >= limit:
                return _EV_LIMIT
            _step1(m, d)
            li[_COUNTER] += 1
            # -- failures
            if not math.isfinite(qvel[wheel]):
                return _EV_NONFINITE
            if li[_COUNTER] % 64 == 0:
                for w in range(warnings.shape[0]):
                    if warnings[w] != 0:
                        return _EV_WARNING
                if xpos[hub, 2] < hub_min:
                    return _EV_LOW
                if time[0] - lf[_T_STANCE_START] > max_stance:
                    return _EV_STALLED
            # -- contact events from foot heights
            if geom_xpos[li[_REAR], 2] < r:
                if li[_REAR_CLEAR] and not li[_PENDING]:
                    return _EV_ROLLBACK
            else:
                li[_REAR_CLEAR] = 1
            pen = r - geom_xpos[li[_STANCE_FOOT], 2]
            if pen > lf[_MAX_PEN]:
                lf[_MAX_PEN] = pen
            if not li[_PENDING]:
                if geom_xpos[li[_FRONT], 2] < r:
                    return _EV_TOUCHDOWN
            elif geom_xpos[li[_OLD_FOOT], 2] >= r and time[0] - lf[_PENDING_T] >= settle:
                return _EV_VPLUS
        phase = 0
        # -- control and integration
        if actuated:
            act_kernel(*law_args, cs, law, ix, noise)
            if has_torso and cs[CS_LAST_ERROR] > lf[_MAX_TRACK]:
                lf[_MAX_TRACK] = cs[CS_LAST_ERROR]
        if push_force != 0.0:
            xfrc[hub, 0] = push_force
        _step2(m, d)
        if push_force != 0.0:
            xfrc[hub, 0] = 0.0
            push_force = 0.0
        lf[_PREV_ACC] = qacc[wheel]
        if time[0] + 1e-12 >= trace_next:
            return _EV_TRACE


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
        max_physics_steps: int | None = None,
    ) -> RolloutResult:
        """Simulate until ``steps`` impacts (each with its v+) or a failure status.

        Returns a RolloutResult whose ``steps`` hold one record per impact; with
        ``save_states`` each record's post-impact SavedState is kept in ``self.saved``.
        ``max_physics_steps``: stop (status ok) after this many physics steps (benchmarks).
        The per-step work (failure checks, foot heights, the controller, the step) runs in
        ``_loop_kernel``; it returns here at events only: a candidate touch-down (full contact
        data, depth and normal speed, is read only then), a v+ measurement, a failure, a trace
        sample, a new noise block.
        """
        m, d, ctrl, cfg = self.model, self.data, self.controller, self.config
        dt = m.opt.timestep
        self.saved = []
        records: list[RimlessImpact] = []
        pending: dict | None = None  # impact waiting for its v+
        n, r = self.n_spokes, self.foot_radius
        feet = [int(g) for g in self.feet]
        xpos = d.geom_xpos
        k = ctrl.state.stance
        li = np.zeros(_LI_SIZE, dtype=np.int64)
        lf = np.zeros(_LF_SIZE)
        lf[_PREV_ACC] = float(d.qacc[self.i_wheel])
        lf[_T_STANCE_START] = float(d.time)

        def relabel(k: int) -> None:
            li[_STANCE_FOOT], li[_FRONT], li[_REAR] = feet[k], feet[(k - 1) % n], feet[(k + 1) % n]

        relabel(k)
        x_start, phi_start = float(xpos[feet[k], 0]), float(d.qpos[self.q_wheel])
        hub_min = cfg.min_hub_height * self.leg_length
        cf = np.array([r, hub_min, cfg.max_stance_time, cfg.settle])
        passive = ctrl.passive
        limit = np.iinfo(np.int64).max if max_physics_steps is None else int(max_physics_steps)
        ci = np.array([self.i_wheel, self.hub, self.has_torso, not passive, limit], dtype=np.int64)
        status, message = OK, ""
        front_arr = [np.array([feet[(j - 1) % n]]) for j in range(n)]
        law_args = ctrl.views(m, d)
        plant = (*native.addresses(m, d), d.qvel, d.qacc, d.xpos, d.geom_xpos)
        plant += (d.warning.number, d.xfrc_applied)
        is_recorder = isinstance(trace, TraceRecorder)
        phase, push_force = 0, 0.0
        while True:
            if trace is None:
                trace_next = math.inf
            else:  # a TraceRecorder's next sample time; any other trace sees every step
                trace_next = trace.next_t if is_recorder else -math.inf
            ctrl.refill_noise()
            event = _loop_kernel(
                *plant, law_args, ctrl.cs, ctrl.law, ctrl.ix, ctrl.noise,
                li, lf, cf, ci, phase, trace_next, push_force,
            )  # fmt: skip
            phase, push_force = 1, 0.0  # resume after the events (at the controller)
            if event == _EV_NOISE:
                phase = 0
            elif event == _EV_TRACE:
                trace.maybe_record(d.time, d.qpos, len(records))
                phase = 0
            elif event == _EV_LIMIT:
                break
            elif event == _EV_NONFINITE:
                status, message = DIVERGED, f"non-finite state at t = {d.time:.4f} s"
                break
            elif event == _EV_WARNING:
                status, message = DIVERGED, f"MuJoCo warning at t = {d.time:.4f} s"
                break
            elif event == _EV_LOW:
                status = FALL
                message = f"hub below {hub_min:.3g} m at t = {d.time:.4f} s"
                break
            elif event == _EV_STALLED:
                status = FALL
                message = f"no impact within {cfg.max_stance_time:g} s (stopped)"
                break
            elif event == _EV_ROLLBACK:
                status = FALL
                message = f"rolled back onto the rear spoke at t = {d.time:.4f} s"
                break
            elif event == _EV_TOUCHDOWN:
                # candidate touch-down; the stance spoke is relabelled only once MuJoCo's
                # collision reports the front foot on the floor
                front = int(li[_FRONT])
                rows = active_contacts(m, d, front_arr[k], self.floor).get(front)
                if not rows:
                    continue
                stance_foot = int(li[_STANCE_FOOT])
                info = contact_info(m, d, rows[0], front)
                tau = crossing_time_back(info.dist, info.normal_speed, dt)
                v_now = float(d.qvel[self.i_wheel])
                vminus = v_now - float(lf[_PREV_ACC]) * tau
                t_cross = float(d.time) - tau
                slip = (float(xpos[stance_foot, 0]) - x_start) - r * (
                    float(d.qpos[self.q_wheel]) - phi_start
                )
                pending = {
                    "t_impact": t_cross,
                    "vminus": vminus,
                    "stance_angle": self.theta1(k) - vminus * tau,
                    "tracking_error": float(lf[_MAX_TRACK]),
                    "slip": slip,
                    "penetration_max": float(lf[_MAX_PEN]),
                    "energy": self._energy(),
                    "old_foot": stance_foot,
                }
                if abs(slip) > cfg.max_slip:
                    status = SLIP
                    message = f"stance foot slipped {slip:.4g} m in step {len(records)}"
                    break
                k = (k - 1) % n
                ctrl.on_impact(m, d, stance=k, t_impact=t_cross)
                relabel(k)
                x_start, phi_start = float(xpos[feet[k], 0]), float(d.qpos[self.q_wheel])
                li[_PENDING], li[_OLD_FOOT], li[_REAR_CLEAR] = 1, stance_foot, 0
                lf[_MAX_PEN] = lf[_MAX_TRACK] = 0.0
                lf[_T_STANCE_START] = lf[_PENDING_T] = t_cross
            elif event == _EV_VPLUS:
                # post-impact speed, extrapolated back to the crossing instant
                assert pending is not None
                prev_acc = float(lf[_PREV_ACC])
                elapsed = float(d.time) - pending["t_impact"]
                vplus = float(d.qvel[self.i_wheel]) - prev_acc * elapsed
                records.append(impact_from_pending(pending, vplus))
                if save_states:
                    self.saved.append(self.save(vplus, prev_acc, elapsed))
                pending = None
                li[_PENDING] = 0
                if push is not None and len(records) == push.step:
                    push_force = push.impulse / dt  # during this step's mj_step2
                if len(records) >= steps or (
                    stop_after_impacts is not None and len(records) >= stop_after_impacts
                ):
                    break
        # mj_step2 calls: every mj_step1 but an ending one (events) had its mj_step2
        physics_steps = int(li[_COUNTER]) - (event != _EV_LIMIT)
        summary = {**summarize(records), "physics_steps": physics_steps}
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
