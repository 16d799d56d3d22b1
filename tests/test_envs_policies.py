"""The testbed's controllers as policies: an environment rollout equals the native rollout.

With the control timestep equal to the physics timestep (the native controllers' own timing)
the step logs are bit-identical for walk and push on both Asano walkers, and for torque noise
on the biped (the native biped adds one noise draw per physics step, as the task does). The
rimless wheel's native noise is drawn inside the controller once per control period, the
task's once per control step, so those two realisations differ by design (not compared).
"""

from __future__ import annotations

import pytest

from ballwalk_sim import envs, policies
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.walkers import get


def _env_log(walker: str, task: str, steps: int) -> tuple[str, list[dict]]:
    env = envs.load(walker, task, seed=3, steps=steps)
    policy = policies.native_policy(walker)
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    return env.task.status, env.physics.monitor.records


def _native_log(walker: str, task: str, steps: int) -> tuple[str, list[dict]]:
    cfg = envs.load(walker, task, seed=3, steps=steps).task.config
    scenario = Scenario(walker, steps=steps, seed=3, push=cfg.push, noise_sigma=cfg.noise_sigma)
    res = get(walker).run_scenario(scenario)
    return res.status, res.summary["details"] if walker == "rimless-wheel" else res.steps


def _assert_same_log(walker: str, task: str, steps: int) -> None:
    status, env_log = _env_log(walker, task, steps)
    native_status, native_log = _native_log(walker, task, steps)
    assert status == native_status == "ok"
    assert len(env_log) == len(native_log) == steps
    for mine, theirs in zip(env_log, native_log):
        shared = set(mine) & set(theirs)
        assert {"t_impact", "vplus"} <= shared or {"t_impact", "thetadot_plus"} <= shared
        for key in shared:
            assert mine[key] == theirs[key], key  # bit for bit


def test_rimless_wheel_walk_equals_native():
    _assert_same_log("rimless-wheel", "walk", 1)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("walker", "task"),
    [("rimless-wheel", "push"), ("biped", "walk"), ("biped", "push"), ("biped", "torque_noise")],
)
def test_env_rollout_equals_native(walker, task):
    _assert_same_log(walker, task, 3)
