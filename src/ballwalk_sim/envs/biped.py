"""The semicircular-foot biped (Asano, section V) as a dm_control environment.

The step monitor is ``sim.semicircular_biped.BipedSim`` itself, bound to this physics' data:
its ``events`` (swing-foot collision enabled after T_set, touch-down from contacts with
the crossing-instant correction, the old stance foot's contact dropped, the post-impact
quadratic fit, slip and penetration samples, the push 0.1 s after a finished step, the
checks every 50 physics steps) run in the same order on the same physics steps as
``BipedSim.step_physics``; only the controller call is the environment's action. The phase
clock (stance leg, time of the last impact) is a ``BipedOutputFollowing`` that is never asked
for a torque.

Leg angles (paper convention, from the floor normal): theta_leg1 = qpos[2],
theta_leg2 = qpos[2] - qpos[3]; ``theta`` observations are [stance, swing].
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ballwalk_sim.control.semicircular_biped import BipedOutputFollowing, load_controller_spec
from ballwalk_sim.envs.common import (
    TaskConfig,
    WalkerPhysics,
    phase_observation,
    physics_from_plant,
)
from ballwalk_sim.params.semicircular_biped import load, params_from_model
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.sim.semicircular_biped import BipedSim
from ballwalk_sim.sim.semicircular_biped_record import ImpactRecord
from ballwalk_sim.theory.semicircular_biped import xi1_impulse
from ballwalk_sim.theory.semicircular_biped_reference import start_vminus
from ballwalk_sim.walkers import semicircular_biped as walker

NAME = walker.NAME
PUSH = Push(2, 0.3)  # the golden rollout's push (N s on the hip)
NOISE_SIGMA = 0.05  # N m
PARAM_RANGES = {"hip_mass": (9.0, 11.0), "leg_mass": (4.5, 5.5)}  # +-10 % of the MJCF


class BipedPhysics(WalkerPhysics):
    """Named accessors for the theory's quantities (rad, rad/s, m)."""

    monitor: BipedMonitor | None = None

    def stance(self) -> int:
        return 0 if self.monitor is None else self.monitor.sim.ctrl.stance

    def leg_angles(self) -> np.ndarray:
        """[stance, swing] absolute leg angles."""
        q = self.mj_data.qpos
        t1, t2 = float(q[2]), float(q[2] - q[3])
        return np.array([t1, t2] if self.stance() == 0 else [t2, t1])

    def leg_rates(self) -> np.ndarray:
        v = self.mj_data.qvel
        w1, w2 = float(v[2]), float(v[2] - v[3])
        return np.array([w1, w2] if self.stance() == 0 else [w2, w1])

    def hip_height(self) -> float:
        return float(self.mj_data.qpos[1])

    def contact_point(self) -> np.ndarray:
        """Lowest point of the stance foot's arc (world x, z; m): the rolling contact."""
        g = self.mj_model.geom(f"foot{self.stance() + 1}")
        p = self.mj_data.geom_xpos[g.id]
        return np.array([p[0], p[2] - g.size[0]])


class BipedMonitor:
    """BipedSim's event logic on the environment's physics (see the module doc)."""

    def __init__(self, sim: BipedSim, target_steps: int) -> None:
        self.sim = sim
        self.target_steps = target_steps
        self.records: list[ImpactRecord] = []
        self.done = False
        self.message = ""
        self._finished_this_step = False

    @property
    def status(self) -> str:
        return self.sim.status

    @status.setter
    def status(self, value: str) -> None:
        self.sim.status = value

    @property
    def message(self) -> str:
        return self.sim.message

    @message.setter
    def message(self, value: str) -> None:
        self.sim.message = value

    def observe(self) -> None:
        """``BipedSim.events`` (after ``mj_step1``, before the controller would act)."""
        done = self.sim.events()
        self._finished_this_step = done is not None
        if done is not None:
            self.records.append(done)
            if len(self.records) >= self.target_steps:
                self.done = True

    def before_step2(self) -> None:
        sim = self.sim
        if sim.push_countdown == 0:
            sim._xfrc[sim.hip_body, 0] = sim.push.impulse / sim.dt

    def after_step2(self) -> None:
        sim = self.sim
        countdown = sim.push_countdown
        if countdown >= 0:
            if countdown == 0:
                sim._xfrc[sim.hip_body, :] = 0.0
            sim.push_countdown = countdown - 1
        sim.k += 1
        if sim.k % 50 == 0 and not self._finished_this_step:
            sim._check()


class Kit:
    """The biped's part of the shared tasks (envs.common.WalkerKit)."""

    NAME = NAME
    PUSH = PUSH
    NOISE_SIGMA = NOISE_SIGMA
    PARAM_RANGES = PARAM_RANGES

    def physics(self, scenario: Scenario) -> BipedPhysics:
        return physics_from_plant(BipedPhysics, walker.make_plant(scenario))

    def start(self, physics: BipedPhysics, scenario: Scenario, config: TaskConfig) -> None:
        """Just after an impact at the nonlinear reference's fixed point of the nominal model
        (``walkers.semicircular_biped.run_scenario``'s start)."""
        overrides = dict(scenario.controller_overrides)
        opts = AsanoOptions.of(scenario)
        if opts.tset is not None:
            overrides["tset"] = opts.tset
        spec = load_controller_spec(scenario.controller, overrides)
        p_nom = params_from_model(load(None, opts.model).model)
        p_true = params_from_model(physics.mj_model)
        v0 = start_vminus(p_nom, spec.tset)
        clock = BipedOutputFollowing(spec, p_nom.alpha)
        sim = BipedSim(physics.mj_model, p_true, clock, push=config.push)
        bind_data(sim, physics.mj_data)
        vplus = xi1_impulse(p_true) * v0 + float(scenario.init_perturbation.get("dv_plus", 0.0))
        sim.start(vplus)
        physics.monitor = BipedMonitor(sim, config.steps)
        self.tset = spec.tset
        self._target = vplus * (p_true.r + (p_true.l - p_true.r) * math.cos(p_true.alpha))

    def observation(self, physics: BipedPhysics) -> dict[str, np.ndarray]:
        """Paper coordinates [stance, swing] and rates, the output y = theta_st - theta_sw,
        the rolling contact point, step index and phase, which foot may touch the floor,
        qpos/qvel and the constraint solver's warm start."""
        mon = physics.monitor
        th, w = physics.leg_angles(), physics.leg_rates()
        t_impact = 0.0 if mon is None else mon.sim.ctrl.t0
        swing_on = False if mon is None else mon.sim.swing_enabled
        return {
            "theta": th,
            "theta_dot": w,
            "y": np.array([th[0] - th[1], w[0] - w[1]]),
            "contact_point": physics.contact_point(),
            "swing_contact": np.array([int(swing_on)], dtype=np.int64),
            **phase_observation(physics, physics.stance(), t_impact),
        }

    def speed(self, physics: BipedPhysics) -> float:
        return float(physics.mj_data.qvel[0])

    def target_speed(self, physics: BipedPhysics) -> float:
        """Hip speed of the nominal gait's post-impact state (m/s)."""
        return getattr(self, "_target", 1.0)

    def height_ratio(self, physics: BipedPhysics) -> float:
        p = params_from_model(physics.mj_model)
        return physics.hip_height() / p.l


def bind_data(sim: BipedSim, data: mujoco.MjData) -> None:
    """Point a BipedSim (and its cached views) at another MjData of the same model."""
    sim.bind_data(data)
