"""The rimless wheel with torso (Asano, 'Output following control of underactuated rimless
wheel', sections II-IV) as a dm_control environment: its Physics, step monitor and
observations.

The monitor is the impact logic of ``sim.rimless_wheel.WheelSim.run`` one physics step at a
time: touch-down of the spoke ahead from foot heights, confirmed by MuJoCo's contact list;
v- corrected back to the crossing instant (penetration / approach speed, eq. of
``sim.events.crossing_time_back``); v+ once the old foot has lifted and ``settle`` s passed,
extrapolated back; the same fall / slip / divergence checks and status words, on the same
physics steps. A step record is the native detailed record less the controller's tracking
error (the environment does not know the controller).

Coordinates (models/rimless_wheel_torso.xml): qpos = [x, z, phi, q_t]; theta1 = phi + k alpha
(stance spoke k, wrapped to (-pi, pi]), theta2 = phi + q_t; y = theta1 - theta2.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from ballwalk_sim.control.rimless_wheel import load_controller_spec
from ballwalk_sim.envs.common import (
    TaskConfig,
    WalkerPhysics,
    phase_observation,
    physics_from_plant,
)
from ballwalk_sim.params import rimless_wheel as rwp
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.events import active_contacts, contact_info, crossing_time_back
from ballwalk_sim.sim.result import DIVERGED, FALL, OK, SLIP
from ballwalk_sim.sim.rimless_wheel import SimConfig, WheelSim
from ballwalk_sim.sim.rimless_wheel_record import RimlessImpact, impact_from_pending
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.theory.rimless_wheel_reference import start_speed
from ballwalk_sim.walkers import rimless_wheel as walker

NAME = walker.NAME
PUSH = Push(2, 0.5)  # the golden rollout's push (N s on the hub)
NOISE_SIGMA = 0.05  # N m
PARAM_RANGES = {"hub_mass": (1.8, 2.2), "torso_inertia": (0.9, 1.1)}  # +-10 % of the MJCF


class RimlessPhysics(WalkerPhysics):
    """Named accessors for the theory's quantities (rad, rad/s, m)."""

    monitor: RimlessMonitor | None = None

    def phi(self) -> float:
        return float(self.mj_data.qpos[2])

    def stance(self) -> int:
        return 0 if self.monitor is None else self.monitor.k

    def theta1(self) -> float:
        """Stance spoke angle from the floor normal (positive: hub ahead of its foot)."""
        alpha = 2 * math.pi / rwp.N_SPOKES
        th = self.phi() + self.stance() * alpha
        return th - 2 * math.pi * round(th / (2 * math.pi))

    def theta2(self) -> float:
        """Absolute torso angle."""
        qpos = self.mj_data.qpos
        return float(qpos[2] + qpos[3]) if self.mj_model.nq > 3 else self.phi()

    def theta1_dot(self) -> float:
        return float(self.mj_data.qvel[2])

    def theta2_dot(self) -> float:
        qvel = self.mj_data.qvel
        return float(qvel[2] + qvel[3]) if self.mj_model.nv > 3 else float(qvel[2])

    def hub_height(self) -> float:
        return float(self.mj_data.xpos[self.mj_model.body("hub").id, 2])

    def stance_foot(self) -> np.ndarray:
        """Centre of the stance foot sphere (world x, z; m)."""
        p = self.mj_data.geom_xpos[self.mj_model.geom(f"foot{self.stance()}").id]
        return np.array([p[0], p[2]])


class RimlessMonitor:
    """WheelSim.run's event logic for one physics step at a time (see the module doc)."""

    def __init__(self, physics: RimlessPhysics, target_steps: int, push: Push | None) -> None:
        m, d = physics.mj_model, physics.mj_data
        self.m, self.d = m, d
        self.cfg = SimConfig()
        params = rwp.wheel_params(m)
        self.n = params.n_spokes
        self.alpha = 2 * math.pi / self.n
        self.r = params.foot_radius
        self.hub_min = self.cfg.min_hub_height * params.l
        self.feet = [int(m.geom(f"foot{k}").id) for k in range(self.n)]
        self.floor = np.array([m.geom("floor").id])
        self.hub = m.body("hub").id
        self.wheel_dof = int(m.jnt_dofadr[m.joint("wheel").id])
        self.q_wheel = int(m.jnt_qposadr[m.joint("wheel").id])
        self.target_steps = target_steps
        self.push = push
        self.status, self.message = OK, ""
        self.records: list[RimlessImpact] = []
        self.done = False
        self.pending: dict[str, Any] | None = None
        self.counter = 0
        self.k = 0
        self.t_impact = 0.0
        self.prev_acc = float(d.qacc[self.wheel_dof])
        self.t_stance_start = float(d.time)
        self._relabel()
        self.push_armed = push is not None
        self.push_left = 0

    def _relabel(self) -> None:
        k, n, feet, d = self.k, self.n, self.feet, self.d
        self.stance_foot, self.front, self.rear = feet[k], feet[(k - 1) % n], feet[(k + 1) % n]
        self.x_start = float(d.geom_xpos[self.stance_foot, 0])
        self.phi_start = float(d.qpos[self.q_wheel])
        self.rear_clear = False
        self.max_pen = 0.0

    def _fail(self, status: str, message: str) -> None:
        self.status, self.message = status, message

    def _theta1(self) -> float:
        th = self.d.qpos[self.q_wheel] + self.k * self.alpha
        return th - 2 * math.pi * round(th / (2 * math.pi))

    def _energy(self) -> float:
        mujoco.mj_energyPos(self.m, self.d)
        mujoco.mj_energyVel(self.m, self.d)
        return float(self.d.energy[0] + self.d.energy[1])

    def observe(self) -> None:
        m, d, cfg, r = self.m, self.d, self.cfg, self.r
        xpos = d.geom_xpos
        self.counter += 1
        if not math.isfinite(d.qvel[self.wheel_dof]):
            return self._fail(DIVERGED, f"non-finite state at t = {d.time:.4f} s")
        if self.counter % 64 == 0:
            if d.warning.number.any():
                return self._fail(DIVERGED, f"MuJoCo warning at t = {d.time:.4f} s")
            if d.xpos[self.hub, 2] < self.hub_min:
                return self._fail(FALL, f"hub below {self.hub_min:.3g} m at t = {d.time:.4f} s")
            if d.time - self.t_stance_start > cfg.max_stance_time:
                return self._fail(FALL, f"no impact within {cfg.max_stance_time:g} s (stopped)")
        if xpos[self.rear, 2] < r:
            if self.rear_clear and self.pending is None:
                return self._fail(FALL, f"rolled back onto the rear spoke at t = {d.time:.4f} s")
        else:
            self.rear_clear = True
        pen = r - xpos[self.stance_foot, 2]
        if pen > self.max_pen:
            self.max_pen = pen
        rows = None
        if self.pending is None and xpos[self.front, 2] < r:
            rows = active_contacts(m, d, np.array([self.front]), self.floor).get(self.front)
        if rows:
            self._touchdown(rows[0])
        elif (
            self.pending is not None
            and xpos[self.pending["old_foot"], 2] >= r
            and (d.time - self.pending["t_impact"] >= cfg.settle)
        ):
            self._finish()

    def _touchdown(self, row: int) -> None:
        m, d, r = self.m, self.d, self.r
        info = contact_info(m, d, row, self.front)
        tau = crossing_time_back(info.dist, info.normal_speed, m.opt.timestep)
        vminus = float(d.qvel[self.wheel_dof]) - self.prev_acc * tau
        t_cross = float(d.time) - tau
        slip = (float(d.geom_xpos[self.stance_foot, 0]) - self.x_start) - r * (
            float(d.qpos[self.q_wheel]) - self.phi_start
        )
        self.pending = {
            "t_impact": t_cross,
            "vminus": vminus,
            "stance_angle": self._theta1() - vminus * tau,
            "slip": slip,
            "penetration_max": self.max_pen,
            "energy": self._energy(),
            "old_foot": self.stance_foot,
        }
        if abs(slip) > self.cfg.max_slip:
            return self._fail(SLIP, f"stance foot slipped {slip:.4g} m in step {len(self.records)}")
        self.k = (self.k - 1) % self.n
        self.t_impact = t_cross
        self._relabel()
        self.t_stance_start = t_cross

    def _finish(self) -> None:
        pending, d = self.pending, self.d
        elapsed = float(d.time) - pending["t_impact"]
        vplus = float(d.qvel[self.wheel_dof]) - self.prev_acc * elapsed
        self.records.append(impact_from_pending(pending, vplus))
        self.pending = None
        if self.push_armed and len(self.records) == self.push.step:
            self.push_left = 1
            self.push_armed = False
        if len(self.records) >= self.target_steps:
            self.done = True

    def before_step2(self) -> None:
        if self.push_left:
            self.d.xfrc_applied[self.hub, 0] = self.push.impulse / self.m.opt.timestep

    def after_step2(self) -> None:
        if self.push_left:
            self.d.xfrc_applied[self.hub, 0] = 0.0
            self.push_left = 0
        self.prev_acc = float(self.d.qacc[self.wheel_dof])


class Kit:
    """The rimless wheel's part of the shared tasks (envs.common.WalkerKit)."""

    NAME = NAME
    PUSH = PUSH
    NOISE_SIGMA = NOISE_SIGMA
    PARAM_RANGES = PARAM_RANGES

    def physics(self, scenario: Scenario) -> RimlessPhysics:
        return physics_from_plant(RimlessPhysics, walker.make_plant(scenario))

    def start(self, physics: RimlessPhysics, scenario: Scenario, config: TaskConfig) -> None:
        """Post-impact state at the nonlinear reference's fixed point of the nominal model on
        the plant's ground (as ``walkers.rimless_wheel.run_scenario``)."""
        from dataclasses import replace

        spec = load_controller_spec(
            scenario.controller, scenario.controller_overrides, AsanoOptions.of(scenario).tset
        )
        nominal = rwp.load(None, AsanoOptions.of(scenario).model)
        p_start = replace(rwp.wheel_params(nominal), slope=rwp.wheel_params(physics.mj_model).slope)
        vplus = start_speed(p_start, spec.tset)
        vplus += float(scenario.init_perturbation.get("dv_plus", 0.0))
        self.vplus_start = vplus
        self.tset = spec.tset
        set_post_impact(physics, vplus)
        physics.monitor = RimlessMonitor(physics, config.steps, config.push)
        self._target = vplus * rwp.wheel_params(physics.mj_model).l

    def observation(self, physics: RimlessPhysics) -> dict[str, np.ndarray]:
        """Paper coordinates and rates, output y, stance foot, step index and phase, qpos/qvel
        and the constraint solver's warm start (what MuJoCo-model-based controllers need)."""
        mon = physics.monitor
        th1, th2 = physics.theta1(), physics.theta2()
        t_impact = 0.0 if mon is None else mon.t_impact
        return {
            "theta": np.array([th1, th2]),
            "theta_dot": np.array([physics.theta1_dot(), physics.theta2_dot()]),
            "y": np.array([th1 - th2, physics.theta1_dot() - physics.theta2_dot()]),
            "stance_foot": physics.stance_foot(),
            **phase_observation(physics, physics.stance(), t_impact),
        }

    def speed(self, physics: RimlessPhysics) -> float:
        return float(physics.mj_data.qvel[0])

    def target_speed(self, physics: RimlessPhysics) -> float:
        """Hub speed l v+ of the nominal gait's post-impact state (m/s)."""
        return getattr(self, "_target", 1.0)

    def height_ratio(self, physics: RimlessPhysics) -> float:
        return physics.hub_height() / rwp.wheel_params(physics.mj_model).l


def set_post_impact(physics: RimlessPhysics, vplus: float) -> None:
    """Just after an impact: theta1 = -alpha/2, theta2 = 0, rolling at ``vplus`` (rad/s) on
    spoke 0 (``WheelSim.set_post_impact`` run on this physics' data)."""
    m = physics.mj_model
    p = rwp.wheel_params(m)
    sim = WheelSim(m, _NoController(), p.n_spokes, p.l, p.foot_radius)
    sim.data = physics.mj_data
    sim.set_post_impact(vplus)


class _NoController:
    """The state setter's controller hook (the environment has no controller)."""

    def reset(self, *args: Any, **kwargs: Any) -> None:
        pass
