"""The parts every walker environment shares: a Physics that runs the walker's step monitor
after every physics step, the four tasks (walk, push, torque_noise, param_shift) and the
reward.

A walker module (``envs/rimless_wheel.py`` ...) supplies a ``WalkerKit``: how to compile its
plant (through the walker's own ``make_plant``, so ``--param``-style overrides and variants
apply to the plant only), how to put it on its nominal gait, its step monitor (the same event
logic and status words as the native rollout) and its observations.

Physics stepping: dm_control's legacy step is ``mj_step2`` then ``mj_step1``, so after every
step positions, velocities and contacts are those of the current state, as in the native
loops (``mj_step1``, events, controller, ``mj_step2``). ``WalkerPhysics.step`` does that one
physics step at a time and runs the monitor after each ``mj_step1``; the action is held over
the control step (zero-order hold). It stops early once the monitor reports an end.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from ballwalk_sim import glselect

# dm_control binds its rendering backend from MUJOCO_GL when it is first imported: choose a
# headless one (EGL, then OSMesa; glselect probes them in subprocesses) before that import.
if "dm_control.mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL"):
    _backend = glselect.chosen_backend()
    if _backend:
        os.environ["MUJOCO_GL"] = _backend

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.suite import base
from dm_control.utils import rewards

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.result import ERROR, OK
from ballwalk_sim.sim.scenario import Push, Scenario


class StepMonitor(Protocol):
    """A walker's event logic on the current (``mj_step1``) state, one physics step at a time.

    ``observe`` runs after ``mj_step1`` (contacts current), ``before_step2`` / ``after_step2``
    around ``mj_step2`` (pushes, checks). ``status`` is ``'ok'`` until a fall, slip or
    divergence (the rollouts' words); ``records`` are the finished steps (the native step
    records); ``done`` is True once ``target_steps`` steps are finished.
    """

    status: str
    message: str
    records: list[dict[str, Any]]
    done: bool

    def observe(self) -> None: ...

    def before_step2(self) -> None: ...

    def after_step2(self) -> None: ...


class WalkerPhysics(dm_mujoco.Physics):
    """A walker's MuJoCo physics with its step monitor run after every physics step."""

    monitor: StepMonitor | None = None

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps (``mj_step2``, ``mj_step1``, monitor), stopping at an end.

        MuJoCo warnings do not raise here: the monitor turns them into 'diverged'."""
        m, d, mon = self.model.ptr, self.data.ptr, self.monitor
        for _ in range(nstep):
            if mon is not None:
                if mon.status != OK or mon.done:
                    return
                mon.before_step2()
            mujoco.mj_step2(m, d)
            if mon is not None:
                mon.after_step2()
                if mon.status != OK:
                    return
            mujoco.mj_step1(m, d)
            if mon is not None:
                mon.observe()

    @property
    def mj_model(self) -> mujoco.MjModel:
        return self.model.ptr

    @property
    def mj_data(self) -> mujoco.MjData:
        return self.data.ptr


@dataclass(frozen=True)
class TaskConfig:
    """What a task changes on top of ``walk``.

    push: impulse (N s, +x) on the main body after a finished step (``--push STEP:IMPULSE``);
    noise_sigma: Gaussian torque noise (N m) added to every actuator each control step;
    param_ranges: plant parameter name -> (low, high), resampled each episode (uniform).
    steps: the episode ends (discount 1) after this many finished steps.
    """

    steps: int = 10
    push: Push | None = None
    noise_sigma: float = 0.0
    param_ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)


class WalkerKit(Protocol):
    """What a walker module gives the shared tasks."""

    NAME: str
    PUSH: Push  # the push task's default
    NOISE_SIGMA: float  # N m, the torque_noise task's default
    PARAM_RANGES: Mapping[str, tuple[float, float]]  # the param_shift task's ranges

    def physics(self, scenario: Scenario) -> WalkerPhysics: ...

    def start(self, physics: WalkerPhysics, scenario: Scenario, config: TaskConfig) -> None:
        """Put the walker on its nominal gait and attach a fresh monitor to ``physics``."""
        ...

    def observation(self, physics: WalkerPhysics) -> dict[str, np.ndarray]: ...

    def speed(self, physics: WalkerPhysics) -> float:
        """Forward speed of the main body (m/s, +x)."""
        ...

    def target_speed(self, physics: WalkerPhysics) -> float:
        """The nominal gait's forward speed the reward tracks (m/s)."""
        ...

    def height_ratio(self, physics: WalkerPhysics) -> float:
        """Main body height over its nominal height (1 = upright)."""
        ...


def physics_from_plant(cls: type[WalkerPhysics], plant: Plant) -> WalkerPhysics:
    """A Physics of class ``cls`` on the compiled plant model (shared, not copied)."""
    return physics_from_model(cls, plant.model)


def physics_from_model(cls: type[WalkerPhysics], model: mujoco.MjModel) -> WalkerPhysics:
    """A Physics of class ``cls`` on a compiled model (shared, not copied)."""
    return cls.from_model(wrapper.MjModel(model))


class WalkerTask(base.Task):
    """``walk``: the walker's nominal gait from its own fixed point; the other tasks are this
    task with a push, torque noise or resampled plant parameters (``TaskConfig``).

    Reward (in [0, 1]): ``tolerance`` of the forward speed within +-25 % of the nominal gait's
    speed (Gaussian margin of the nominal speed) times ``tolerance`` of the main body's
    height ratio above 0.9 (margin 0.3). A fall, slip or divergence ends the episode with
    discount 0; ``status`` / ``message`` hold the rollout's words.
    """

    def __init__(
        self,
        kit: WalkerKit,
        scenario: Scenario,
        config: TaskConfig,
        seed: int | None = None,
    ) -> None:
        super().__init__(random=seed)
        self.kit = kit
        self.scenario = scenario
        self.config = config
        self.noise_rng = np.random.default_rng(seed)
        self.status = OK
        self.message = ""

    # -- episode ------------------------------------------------------------------------
    def initialize_episode(self, physics: WalkerPhysics) -> None:
        scenario = self.scenario
        if self.config.param_ranges:
            params = dict(scenario.params)
            for name, (lo, hi) in sorted(self.config.param_ranges.items()):
                params[name] = float(self.random.uniform(lo, hi))
            scenario = scenario.with_(params=params)
            # the plant recompiled through MjSpec with the drawn values; the data is fresh
            physics._reload_from_model(self.kit.physics(scenario).model)
        self.episode_scenario = scenario
        self.status, self.message = OK, ""
        self.kit.start(physics, scenario, self.config)
        super().initialize_episode(physics)

    def action_spec(self, physics: WalkerPhysics):
        """The kit's action spec where it has one (the ball walker's touchdown), else the
        actuators with their ctrlranges."""
        spec = getattr(self.kit, "action_spec", None)
        return super().action_spec(physics) if spec is None else spec(physics)

    def before_step(self, action, physics: WalkerPhysics) -> None:
        action = np.asarray(action, dtype=float)
        shape = self.action_spec(physics).shape
        if action.shape != shape:
            raise BallwalkError(f"action must have shape {shape}, got {action.shape}")
        apply = getattr(self.kit, "apply_action", None)
        if apply is not None:
            apply(physics, action, self.config.noise_sigma, self.noise_rng)
            return
        nu = physics.model.nu
        if not np.all(np.isfinite(action)):
            physics.monitor.status = ERROR
            physics.monitor.message = f"non-finite action {action.tolist()}"
            return
        if self.config.noise_sigma > 0:
            action = action + self.config.noise_sigma * self.noise_rng.standard_normal(nu)
        physics.set_control(action)

    def after_step(self, physics: WalkerPhysics) -> None:
        mon = physics.monitor
        self.status, self.message = mon.status, mon.message
        super().after_step(physics)

    # -- signals ------------------------------------------------------------------------
    def get_observation(self, physics: WalkerPhysics) -> dict[str, np.ndarray]:
        return self.kit.observation(physics)

    def get_reward(self, physics: WalkerPhysics) -> float:
        v, target = self.kit.speed(physics), self.kit.target_speed(physics)
        if not (math.isfinite(v) and physics.monitor.status == OK):
            return 0.0
        speed = rewards.tolerance(
            v, bounds=(0.75 * target, 1.25 * target), margin=abs(target), sigmoid="gaussian"
        )
        upright = rewards.tolerance(
            self.kit.height_ratio(physics), bounds=(0.9, math.inf), margin=0.3
        )
        return float(speed * upright)

    def get_termination(self, physics: WalkerPhysics) -> float | None:
        mon = physics.monitor
        if mon.status != OK:
            return 0.0
        if mon.done:
            return 1.0
        return None


TaskFactory = Callable[[WalkerKit], TaskConfig]


def task_configs(kit: WalkerKit, steps: int) -> dict[str, TaskConfig]:
    """The four tasks of a walker (name -> config), in the order of ``envs.ALL``."""
    return {
        "walk": TaskConfig(steps=steps),
        "push": TaskConfig(steps=steps, push=kit.PUSH),
        "torque_noise": TaskConfig(steps=steps, noise_sigma=kit.NOISE_SIGMA),
        "param_shift": TaskConfig(steps=steps, param_ranges=dict(kit.PARAM_RANGES)),
    }


def phase_observation(
    physics: WalkerPhysics, stance: int, t_impact: float
) -> dict[str, np.ndarray]:
    """The observations every walker has: stance index, finished steps, time, time of the
    last impact (crossing instant) and time since it (s), qpos, qvel and the constraint
    solver's warm start (the last step's accelerations; model-based controllers need it to
    reproduce MuJoCo's contact forces)."""
    d, mon = physics.mj_data, physics.monitor
    return {
        "stance": np.array([stance], dtype=np.int64),
        "step_index": np.array([0 if mon is None else len(mon.records)], dtype=np.int64),
        "time": scalar(d.time),
        "t_impact": scalar(t_impact),
        "time_since_impact": scalar(d.time - t_impact),
        "qpos": d.qpos.copy(),
        "qvel": d.qvel.copy(),
        "qacc_warmstart": d.qacc_warmstart.copy(),
    }


def scalar(value: float) -> np.ndarray:
    """A float observation of shape (1,)."""
    return np.array([value], dtype=float)
