"""The testbed's controllers as policies: an environment rollout equals the native rollout.

With the control timestep equal to the physics timestep (the native controllers' own timing)
the step logs are bit-identical for walk and push on both Asano walkers, and for torque noise
on the biped (the native biped adds one noise draw per physics step, as the task does). The
ball walker's (LQR + Section V reset, default control timestep = its 1 ms control period) are
bit-identical for walk, push, torque noise (one draw per control period on the stance ankle,
as native) and param_shift (the native run given the episode's drawn plant parameters). The
rimless wheel's native noise is drawn inside the controller once per control period, the
task's once per control step, so those two realisations differ by design (not compared).
"""

from __future__ import annotations

import numpy as np
import pytest

from ballwalk_sim import envs, policies
from ballwalk_sim.envs.ball_walker import CONTROLLER_KEYS
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.walkers import get


def _env_log(walker: str, task: str, steps: int) -> tuple[str, list[dict], dict]:
    env = envs.load(walker, task, seed=3, steps=steps)
    policy = policies.native_policy(walker)
    spec = env.action_spec()
    ts = env.reset()
    while not ts.last():
        action = policy(ts)
        spec.validate(action)  # the testbed's own commands lie inside the bounded spec
        ts = env.step(action)
    details = [r.details() for r in env.physics.monitor.records]
    return env.task.status, details, dict(env.task.episode_scenario.params)


def _native_log(
    walker: str, task: str, steps: int, params: dict | None = None
) -> tuple[str, list[dict]]:
    cfg = envs.load(walker, task, seed=3, steps=steps).task.config
    scenario = Scenario(
        walker, steps=steps, seed=3, push=cfg.push, noise_sigma=cfg.noise_sigma, params=params or {}
    )
    res = get(walker).run_scenario(scenario)
    steps = [r.to_json() for r in res.steps]
    return res.status, res.summary["details"] if walker == "rimless-wheel" else steps


def _same(a, b) -> bool:
    """Bit-for-bit equality of step-record values (numbers, arrays, dicts of arrays)."""
    if isinstance(a, dict) or isinstance(b, dict):
        return isinstance(a, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    return a == b


def _assert_same_log(walker: str, task: str, steps: int) -> None:
    status, env_log, params = _env_log(walker, task, steps)
    native_status, native_log = _native_log(walker, task, steps, params)
    assert status == native_status == "ok"
    assert len(env_log) == len(native_log) == steps
    for mine, theirs in zip(env_log, native_log):
        shared = set(mine) & set(theirs)
        if walker == "ball-walker":  # every plant-side key; the reset's own are the policy's
            assert shared == set(theirs) - set(CONTROLLER_KEYS)
        else:
            assert {"t_impact", "vplus"} <= shared or {"t_impact", "thetadot_plus"} <= shared
        for key in shared:
            assert _same(mine[key], theirs[key]), key  # bit for bit


def test_rimless_wheel_walk_equals_native():
    _assert_same_log("rimless-wheel", "walk", 1)


def test_ball_walker_walk_equals_native():
    """LQR + Section V reset through the environment at the native 1 ms control period: the
    step log (states, impacts, impulses, monitor figures) equals the native rollout's."""
    _assert_same_log("ball-walker", "walk", 2)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("walker", "task"),
    [
        ("rimless-wheel", "push"),
        ("biped", "walk"),
        ("biped", "push"),
        ("biped", "torque_noise"),
        ("ball-walker", "push"),
        ("ball-walker", "torque_noise"),
        ("ball-walker", "param_shift"),
    ],
)
def test_env_rollout_equals_native(walker, task):
    _assert_same_log(walker, task, 3)


@pytest.mark.slow
def test_coarser_control_timestep_breaks_the_impact_lock():
    """Measured negative: at a 1 ms control timestep (the torque held over 5 physics steps,
    the native controller's own period outside impacts) the policy cannot re-evaluate the
    torso-locking torque within the impact's physics step, and the first post-impact speed
    comes out ~0.10 rad/s (12 %) below the native rollout's (biped: ~0.017 rad/s, 2 %). So
    the step logs agree only at the physics-step control timestep (the default)."""
    env = envs.load("rimless-wheel", seed=3, steps=1, control_timestep=0.001)
    policy = policies.native_policy("rimless-wheel")
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    _, native = _native_log("rimless-wheel", "walk", 1)
    mine = env.physics.monitor.records[0]
    assert abs(mine.t_impact - native[0]["t_impact"]) < 1e-4  # the stance itself agrees
    assert -0.12 < mine.vplus - native[0]["vplus"] < -0.08


@pytest.mark.slow
@pytest.mark.parametrize("control_timestep", [0.0002, 0.002])
def test_ball_walker_other_control_timestep_differs_by_the_hold(control_timestep):
    """Measured: at a control timestep other than the LQR's 1 ms period the command is held
    for another time (a different zero-order hold of u = -K x), so the logs part, by little:
    over two steps the pre-impact state within 1.3e-3 and the post-impact state within
    3.2e-4 (rad, m, rad/s, m/s; max over the 8 coordinates) of the native rollout's, the
    roll within 1e-5 rad. Bounds asserted with ~1.5x margin."""
    env = envs.load("ball-walker", seed=3, steps=2, control_timestep=control_timestep)
    policy = policies.native_policy("ball-walker")
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    native = get("ball-walker").run_scenario(Scenario("ball-walker", steps=2, seed=3))
    assert env.task.status == native.status == "ok"
    for step, theirs in zip(env.physics.monitor.records, native.steps):
        mine = step.record
        dx_minus = np.max(np.abs(mine.x_minus - theirs.x_minus))
        assert 1e-5 < dx_minus < 2e-3
        assert np.max(np.abs(mine.x_plus - theirs.x_plus)) < 5e-4
        assert abs(mine.roll - theirs.roll) < 1.5e-5
