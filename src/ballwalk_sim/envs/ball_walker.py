"""The ball walker (Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped
Locomotion on a Rolling Ball") as a dm_control environment, kinematic swing (the testbed's
default MuJoCo mode: a massless swing leg, the impact from the collision model).

The plant half of ``sim.ball_walker.BallWalkerRun`` runs on this physics' data: the per-stance
model copies (the swing foot massless and non-colliding), the step monitor (contact point on
the sole, friction use, loss of the stance contact, divergence, a fallen lump mass), the push,
the massless leg's path and, at the step time T, the collision model's impact with the
plant's parameters and the placement of the new stance leg. Only the controller is the
action: the stance actuators every control step and, on the impact step, the touchdown.

Action (``ACTION``, one bounded array): ``ctrl`` (the six MJCF actuators, their ctrlranges),
then the touchdown read only on the impact step: the swing leg's pose theta_c = [theta0,
theta1, theta2, l] at touchdown (its own linear coordinates) and the pre-impact swing
velocity qc- = [xdot, ydot, alphadot, theta2dot, ldot] (m/s, rad/s). At T the episode takes
one step of zero duration (observation ``impact_due`` = 1) whose action's touchdown the
plant applies; its ``ctrl`` is not used. Torque noise (task ``torque_noise``) is the native
rollout's: one draw per control step on the stance ankle torque tau2.

Default control timestep: the controller's period (1 ms, ``walk.control_period``), the native
loop's timing, where the environment rollout of ``policies.BallWalkerLQR`` equals the native
step log bit for bit. The monitor's checks run once per control step.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from dm_env import specs

from ballwalk_sim.control.ball_walker import LEGS
from ballwalk_sim.envs.common import (
    TaskConfig,
    WalkerPhysics,
    phase_observation,
    physics_from_model,
    scalar,
)
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import compile_spec
from ballwalk_sim.sim.ball_walker import WALKER, BallWalkerRun, collision_record
from ballwalk_sim.sim.ball_walker_mjcf import prepare_spec
from ballwalk_sim.sim.ball_walker_monitor import DIVERGE_LEG, DIVERGE_STATE
from ballwalk_sim.sim.ball_walker_record import StepRecord
from ballwalk_sim.sim.ball_walker_setup import Setup, plant_for, setup_for
from ballwalk_sim.sim.result import ERROR, OK
from ballwalk_sim.sim.scenario import Push, Scenario

NAME = WALKER
PUSH = Push(1, 1.0)  # the golden rollout's push (N s on the torso, +x, at step 1)
NOISE_SIGMA = 0.2  # N m on the stance ankle, the golden rollout's
PARAM_RANGES = {"m0": (149.15, 164.85), "m2": (57.95, 64.05)}  # kg, +-5 % of the MJCF
CTRL = 6  # actuators: ankle_a, leg_a, ankle_b, leg_b, hip_a, hip_b
THETA_C = slice(CTRL, CTRL + 4)
QC_MINUS = slice(CTRL + 4, CTRL + 9)
ACTION_SIZE = CTRL + 9
# |qc-| bound of the action spec (m/s, rad/s): the paper-literal plan's massless swing leg
# arrives fast (golden rollout: qc- = [0.86, -96, 494, -494, 96]; the impact is the
# collision model's, so these rates cost nothing)
QC_BOUND = 1000.0
# controller-side keys of the native step record (the reset's status, time and prediction)
CONTROLLER_KEYS = ("reset_status", "reset_wall_s", "x_plus_reset_prediction")


@dataclass(frozen=True)
class PlantStep:
    """One step of a ball-walker episode: the native run's record of it (the touchdown the
    policy commanded in its impact). ``details`` is its JSON step less the touchdown
    planner's keys (``CONTROLLER_KEYS``: the policy's, not the plant's)."""

    record: StepRecord

    ratio = math.nan  # the ball walker has no scalar impact ratio

    def details(self) -> dict[str, Any]:
        out = self.record.to_json()
        for key in CONTROLLER_KEYS:
            out.pop(key, None)
        return out


class BallWalkerPhysics(WalkerPhysics):
    """The ball walker's physics: one control step (or the impact) per ``step`` call."""

    monitor: BallWalkerMonitor | None = None

    def step(self, nstep: int = 1) -> None:
        mon = self.monitor
        if mon is None:
            return super().step(nstep)
        if mon.status != OK or mon.done:
            return None
        if mon.impact_due:
            return mon.exchange()
        return mon.control_step(nstep)

    def stance(self) -> int:
        return 0 if self.monitor is None else self.monitor.run.stance

    def leg_state(self) -> np.ndarray:
        """The stance leg's linear state x = [theta0, theta1, theta2, l, rates] (rad, m)."""
        if self.monitor is None:
            return np.zeros(8)
        run = self.monitor.run
        return run.obs.leg_state(run.d, run.stance)

    def cylinder(self) -> np.ndarray:
        """Cylinder centre (x, z; m) and rotation (rad, clockwise positive)."""
        if self.monitor is None:
            return np.zeros(3)
        c, phi = self.monitor.run.cylinder_state()
        return np.array([c[0], c[1], phi])


class BallWalkerMonitor:
    """The native run's plant half on the environment's physics, one control step at a
    time (the order of ``BallWalkerRun.control_period`` / ``stance_phase`` / ``run``)."""

    def __init__(self, run: BallWalkerRun, target_steps: int) -> None:
        self.run = run
        self.target_steps = target_steps
        self.records: list[PlantStep] = []
        self.status, self.message = OK, ""
        self.done = False
        self.impact_due = False
        self.n_T = round(run.opts.step_time / run.dt)  # physics steps per single support
        self.tau2 = 0.0  # ankle torque of the current control step (energy)
        self.touchdown = np.zeros(9)
        self._pending: StepRecord | None = None
        self.begin_step(run.begin())

    @property
    def step_index(self) -> int:
        return len(self.records)

    def _fail(self, end: tuple[str, str] | None) -> bool:
        if end is not None:
            self.status, self.message = end
        return end is not None

    def begin_step(self, x_start: np.ndarray) -> None:
        """A single support starts (after the start placement or an impact)."""
        run = self.run
        self.x_start = x_start
        self.c0, self.phi0 = run.cylinder_state()
        self.t0 = float(run.d.time)
        run.t_step_start = self.t0
        run.monitor.start(self.t0)
        self.k = 0
        self.n_in_stance = 0
        self._fail(run.state_checks(0, x_start, 0.0))

    def control_step(self, nstep: int) -> None:
        """Control period k: the held ctrl over ``nstep`` physics steps (cut at T), then
        period k + 1's checks, or the end of the single support."""
        run = self.run
        n = min(nstep, self.n_T - self.n_in_stance)
        period = run.period if n == run.nsub else n * run.dt
        run.monitor.energy += self.tau2 * self.tau2 * period
        run.advance(self.step_index, self.k, (self.n_in_stance + n) / self.n_T, n)
        self.n_in_stance += n
        self.k += 1
        ended = self.n_in_stance >= self.n_T
        if not ended and self._fail(run.contacts_check(self.k)):
            return
        mujoco.mj_step1(run.m, run.d)
        if ended:
            self._pending, _ = run.stance_record(
                self.step_index, run.stance, self.x_start, self.c0, self.phi0
            )
            self.impact_due = True
            return
        x = run.obs.leg_state(run.d, run.stance)
        self._fail(run.state_checks(self.k, x, 0.0))

    def exchange(self) -> None:
        """The impact step: the collision model for the commanded touchdown, then the next
        single support (or the episode's end)."""
        run, rec = self.run, self._pending
        self.impact_due, self._pending = False, None
        imp, err = run.impact(rec.x_minus, self.touchdown[:4], self.touchdown[4:])
        rec.impact = collision_record(imp, "policy", 0.0)
        end = run.close_step(rec, err, self.phi0, self.t0)
        self.records.append(PlantStep(rec))
        if self._fail(end):
            return
        if len(self.records) >= self.target_steps:
            self.done = True
            return
        self.begin_step(rec.x_plus)


class Kit:
    """The ball walker's part of the shared tasks (envs.common.WalkerKit)."""

    NAME = NAME
    PUSH = PUSH
    NOISE_SIGMA = NOISE_SIGMA
    PARAM_RANGES = PARAM_RANGES

    def __init__(self) -> None:
        self._setup: Setup | None = None

    @staticmethod
    def check(scenario: Scenario) -> None:
        """The environment runs the kinematic swing of a MuJoCo run (one-line errors)."""
        o = scenario.options
        if o.get("linear"):
            raise BallwalkError("the ball-walker environment is the MuJoCo run: drop --linear")
        if (o.get("swing") or "kinematic") != "kinematic":
            raise BallwalkError(
                "the ball-walker environment runs the kinematic swing (the default); "
                "--swing contact has no environment"
            )

    def setup(self, scenario: Scenario) -> Setup:
        """The scenario's plant, theory and plan (the last one reused)."""
        if self._setup is None or self._setup.scenario != scenario:
            setup = setup_for(scenario)
            if setup.theory.x0 is None:
                msg = getattr(setup.theory.plan, "message", "") or "no exact cyclic gait"
                raise BallwalkError(f"ball walker: no gait to walk ({msg})")
            self._setup = setup
        return self._setup

    def control_timestep(self, scenario: Scenario) -> float:
        """The controller's period (s): the native loop's control timing."""
        return float(self.setup(scenario).theory.period)

    def physics(self, scenario: Scenario) -> BallWalkerPhysics:
        """The run-ready model for stance leg a (swing foot b massless, non-colliding)."""
        self.check(scenario)
        model = _stance_model(scenario, 0)
        return physics_from_model(BallWalkerPhysics, model)

    def start(self, physics: BallWalkerPhysics, scenario: Scenario, config: TaskConfig) -> None:
        """At the plan's x0 (plus ``init_perturbation``) on stance leg a, as the native run."""
        setup = self.setup(scenario)
        push = None if config.push is None else (int(config.push.step), float(config.push.impulse))
        opts = dataclasses.replace(setup.options, steps=config.steps, push=push, noise_sigma=0.0)
        models = [physics.mj_model, _stance_model(scenario, 1)]
        run = BallWalkerRun(setup.plant, setup.theory, opts, models=models, data=physics.mj_data)
        physics.monitor = BallWalkerMonitor(run, config.steps)
        p = setup.theory.p_plant
        self._target = setup.theory.plan.speed * p.r0
        self._upright = p.r0 + p.L0

    # -- actions --------------------------------------------------------------------------------
    def action_spec(self, physics: BallWalkerPhysics) -> specs.BoundedArray:
        m = physics.mj_model
        lo = [*m.actuator_ctrlrange[:, 0], -DIVERGE_STATE, -DIVERGE_STATE, -DIVERGE_STATE]
        hi = [*m.actuator_ctrlrange[:, 1], DIVERGE_STATE, DIVERGE_STATE, DIVERGE_STATE]
        lo += [-DIVERGE_LEG, *[-QC_BOUND] * 5]
        hi += [DIVERGE_LEG, *[QC_BOUND] * 5]
        return specs.BoundedArray(
            (ACTION_SIZE,),
            float,
            np.array(lo),
            np.array(hi),
            name="ctrl[6] theta_c[4] qc_minus[5]",
        )

    def apply_action(
        self,
        physics: BallWalkerPhysics,
        action: np.ndarray,
        noise_sigma: float,
        rng: np.random.Generator,
    ) -> None:
        """ctrl (and the stance ankle's torque noise) on a control step; the touchdown on the
        impact step. A non-finite part that is used ends the episode with 'error'."""
        mon = physics.monitor
        if mon.impact_due:
            touchdown = action[CTRL:]
            if not np.all(np.isfinite(touchdown)):
                mon.status, mon.message = ERROR, f"non-finite touchdown {touchdown.tolist()}"
                return
            mon.touchdown = touchdown.copy()
            return
        ctrl = action[:CTRL]
        if not np.all(np.isfinite(ctrl)):
            mon.status, mon.message = ERROR, f"non-finite action {ctrl.tolist()}"
            return
        run = mon.run
        st = run.stance
        ia, sa = run.act.ankle[st], run.lay.legs[st].ankle_sign / run.act.gear_ankle[st]
        d = physics.mj_data
        d.ctrl[:] = ctrl
        if noise_sigma > 0:
            d.ctrl[ia] += noise_sigma * rng.standard_normal() * sa
        mon.tau2 = float(d.ctrl[ia]) / sa

    # -- signals --------------------------------------------------------------------------------
    def observation(self, physics: BallWalkerPhysics) -> dict[str, np.ndarray]:
        """The stance leg's linear state x (the paper's coordinates and rates), the cylinder,
        the rolling contact (world x, z and r0 theta1 along the sole from the ankle, m), the
        phase in the step (time since the step start / T), whether the impact is due, the
        shared step index and phase, qpos/qvel and the solver's warm start."""
        mon = physics.monitor
        x = physics.leg_state()
        cyl = physics.cylinder()
        r0 = 0.0 if mon is None else mon.run.th.p_plant.r0
        a = x[0] + x[1]  # contact angle from the cylinder top
        t0 = 0.0 if mon is None else mon.t0
        T = 1.0 if mon is None else mon.run.opts.step_time
        return {
            "x": x,
            "cylinder": cyl,
            "contact_point": np.array([cyl[0] + r0 * math.sin(a), cyl[1] + r0 * math.cos(a)]),
            "sole_position": scalar(r0 * x[1]),
            "phase": scalar((physics.mj_data.time - t0) / T),
            "impact_due": np.array([int(mon is not None and mon.impact_due)], dtype=np.int64),
            **phase_observation(physics, physics.stance(), t0),
        }

    def speed(self, physics: BallWalkerPhysics) -> float:
        """Cylinder centre's forward speed (m/s)."""
        return float(physics.mj_data.qvel[0])

    def target_speed(self, physics: BallWalkerPhysics) -> float:
        """The plan's mean rolling speed times r0 (m/s)."""
        return getattr(self, "_target", 1.0)

    def height_ratio(self, physics: BallWalkerPhysics) -> float:
        """Lump mass height above the cylinder centre over r0 + L0 (a fall: below
        (r0 + FALL_LUMP_HEIGHT L0) / (r0 + L0))."""
        if physics.monitor is None:
            return 1.0
        run = physics.monitor.run
        d, lay = run.d, run.lay
        h = float(d.xipos[lay.torso][2] - d.xpos[lay.cylinder][2])
        return h / getattr(self, "_upright", 1.0)

    def episode_summary(self, records: list[PlantStep]) -> dict[str, Any]:
        """Mean rolling speed (rad/s, over the finished steps) and post-impact errors."""
        roll = sum(r.record.roll for r in records)
        duration = sum(r.record.duration for r in records)
        errs = [r.record.x_plus_error for r in records if r.record.x_plus_error is not None]
        return {
            "mean_speed": roll / duration if duration > 0 else None,
            "post_impact_error_max": max(errs) if errs else None,
            "post_impact_error_median": float(np.median(errs)) if errs else None,
        }


def _stance_model(scenario: Scenario, stance: int) -> mujoco.MjModel:
    """The run-ready copy of the scenario's plant for stance leg ``stance`` (as
    ``sim.ball_walker_mjcf.build_models``)."""
    plant = plant_for(scenario)
    return compile_spec(prepare_spec(plant.spec, "kinematic", 1 - stance), plant.source)


__all__ = ["ACTION_SIZE", "CONTROLLER_KEYS", "LEGS", "QC_MINUS", "THETA_C", "Kit"]
