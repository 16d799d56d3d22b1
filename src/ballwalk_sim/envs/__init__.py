"""Every walker as a dm_control environment: ``load(walker, task)`` -> ``dm_env.Environment``.

Built on ``dm_control.rl.control.Environment`` with one ``dm_control.mujoco.Physics``
subclass per walker (compiled through the walker's own plant path) and the tasks of
``envs.common`` (``walk``, ``push``, ``torque_noise``, ``param_shift``). ``ALL`` lists the
(walker, task) pairs, in the style of ``dm_control.suite.ALL_TASKS``.

    env = envs.load("rimless-wheel", "push", seed=0)
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    env.task.status, env.physics.monitor.records   # 'ok' / 'fall' / ..., the step log
"""

from __future__ import annotations

from collections.abc import Mapping

import dm_env
from dm_control.rl import control

from ballwalk_sim.envs import ball_walker, biped, rimless_wheel
from ballwalk_sim.envs.common import TaskConfig, WalkerTask, task_configs
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.scenario import Scenario

KITS = {
    rimless_wheel.NAME: rimless_wheel.Kit,
    biped.NAME: biped.Kit,
    ball_walker.NAME: ball_walker.Kit,
}
TASKS = ("walk", "push", "torque_noise", "param_shift")
ALL: tuple[tuple[str, str], ...] = tuple((w, t) for w in KITS for t in TASKS)
DEFAULT_STEPS = 10


def load(
    walker: str,
    task: str = "walk",
    *,
    variant: str | None = None,
    params: Mapping[str, float] | None = None,
    seed: int | None = None,
    control_timestep: float | None = None,
    steps: int = DEFAULT_STEPS,
    options: Mapping[str, object] | None = None,
    config: TaskConfig | None = None,
    init_perturbation: Mapping[str, float] | None = None,
) -> dm_env.Environment:
    """The environment of ``walker`` under ``task``.

    variant: named model variant of the plant (where the walker has variants);
    params: plant-only parameter overrides (name -> SI value; the controller's nominal model
    is untouched); seed: the task's random state and torque-noise stream (same seed, same
    TimeSteps); control_timestep: seconds per action, a multiple of the physics timestep
    (default: the native controllers' own timing: one physics step for the Asano walkers,
    the LQR's control period for the ball walker); steps: finished steps
    per episode; options: the walker's run options (e.g. tset); config: the task's push,
    noise and parameter ranges instead of its defaults (``ballwalk rollout --policy``);
    init_perturbation: the walker's start perturbation (``dv_plus``, rad/s, added to the
    post-impact speed, as in the native rollouts).
    """
    if walker not in KITS:
        raise BallwalkError(f"no environment for walker '{walker}' (known: {', '.join(KITS)})")
    kit = KITS[walker]()
    configs = task_configs(kit, steps)
    if task not in configs:
        raise BallwalkError(f"unknown task '{task}' (known: {', '.join(configs)})")
    if steps < 1:
        raise BallwalkError(f"steps must be >= 1, got {steps}")
    scenario = _scenario(walker, variant, params, options)
    if init_perturbation:
        scenario = scenario.with_(init_perturbation=dict(init_perturbation))
    physics = kit.physics(scenario)
    if control_timestep is None and hasattr(kit, "control_timestep"):
        control_timestep = kit.control_timestep(scenario)  # the native controller's period
    env_task = WalkerTask(kit, scenario, config or configs[task], seed=seed)
    try:
        return control.Environment(physics, env_task, control_timestep=control_timestep)
    except ValueError as exc:
        raise BallwalkError(f"control_timestep: {exc}") from None


def _scenario(
    walker: str,
    variant: str | None,
    params: Mapping[str, float] | None,
    options: Mapping[str, object] | None,
) -> Scenario:
    fields: dict[str, object] = {
        "walker": walker,
        "params": dict(params or {}),
        "options": dict(options or {}),
    }
    if variant is not None:
        fields["variant"] = variant  # checked against the walker by Scenario
    return Scenario(**fields)  # type: ignore[arg-type]


__all__ = ["ALL", "TASKS", "TaskConfig", "WalkerTask", "load"]
