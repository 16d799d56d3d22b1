"""The dm_control environments: the dm_env contract for every (walker, task) of ``envs.ALL``,
determinism, reward range, failure endings, headless rendering and the actuator ranges."""

from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path

import dm_env
import mujoco
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from ballwalk_sim import envs
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.result import ERROR, FALL

# --- dm_env's own contract test, one class per (walker, task) ----------------------------------


def _contract_case(walker: str, task: str) -> type:
    class Contract(test_utils.EnvironmentTestMixin, absltest.TestCase):
        def make_object_under_test(self):
            return envs.load(walker, task, seed=0, steps=1)

        def make_action_sequence(self):
            # zero torque for 30 control steps, then the episode is cut short by a non-finite
            # action (recorded status 'error', discount 0): a LAST step is reached
            shape = self.environment.action_spec().shape
            for _ in range(30):
                yield np.zeros(shape)
            yield np.full(shape, np.nan)

    Contract.__name__ = Contract.__qualname__ = f"TestContract_{walker}_{task}".replace("-", "_")
    return Contract


for _walker, _task in envs.ALL:
    _cls = _contract_case(_walker, _task)
    globals()[_cls.__name__] = _cls
del _cls


def test_all_lists_every_walker_task_pair():
    assert set(envs.ALL) == {(w, t) for w in envs.KITS for t in envs.TASKS}
    assert len(envs.ALL) == len(set(envs.ALL)) == 12


# --- determinism, rewards, endings ----------------------------------------------------------------


def _roll(env: dm_env.Environment, action: np.ndarray, n: int) -> list[dm_env.TimeStep]:
    out = [env.reset()]
    for _ in range(n):
        out.append(env.step(action))
        if out[-1].last():
            break
    return out


@pytest.mark.parametrize(
    ("walker", "task"),
    [
        ("biped", "torque_noise"),
        ("biped", "param_shift"),
        ("ball-walker", "torque_noise"),
        ("ball-walker", "param_shift"),
    ],
)
def test_same_seed_same_timesteps(walker, task):
    """Two environments with the same seed give identical TimeStep sequences (noise and
    resampled parameters included); another seed differs. The ball walker under its own
    LQR policy (zero ctrl lets its lump mass drop: the episode would end at once)."""
    from ballwalk_sim.policies import native_policy

    n = 300 if walker == "biped" else 120

    def roll(seed):
        env = envs.load(walker, task, seed=seed)
        if walker == "biped":
            return _roll(env, np.zeros(1), n)
        policy = native_policy(walker)
        out = [env.reset()]
        for _ in range(n):
            out.append(env.step(policy(out[-1])))
        return out

    a, b, c = roll(7), roll(7), roll(8)
    assert len(a) == len(b) == n + 1 and not a[-1].last()
    for x, y in zip(a, b):
        assert x.step_type == y.step_type and x.reward == y.reward and x.discount == y.discount
        for key in x.observation:
            np.testing.assert_array_equal(x.observation[key], y.observation[key])
    assert not np.array_equal(a[-1].observation["qpos"], c[-1].observation["qpos"])


def test_zero_torque_rimless_wheel_falls_with_the_fall_status():
    """Without the torso torque the wheel rolls back onto its rear spoke: the episode ends with
    the rollouts' 'fall' status and discount 0; every reward lies in [0, 1]."""
    env = envs.load("rimless-wheel", seed=0, control_timestep=0.002)
    steps = _roll(env, np.zeros(1), 2000)
    last = steps[-1]
    assert last.last() and last.discount == 0.0
    assert env.task.status == FALL and "rear spoke" in env.task.message
    rewards = [s.reward for s in steps[1:]]
    assert all(0.0 <= r <= 1.0 for r in rewards)
    assert max(rewards) == 1.0 and rewards[-1] == 0.0  # upright at speed at first, not at the end


def test_pushed_ball_walker_falls_with_the_fall_status():
    """The ball walker under its own LQR + reset policy, pushed 5 N s on the torso at step
    0: the rolling contact leaves the heel of the sole, the episode ends with the rollouts'
    'fall' status and discount 0, and every reward lies in [0, 1]."""
    from ballwalk_sim.envs.common import TaskConfig
    from ballwalk_sim.policies import native_policy
    from ballwalk_sim.sim.scenario import Push

    env = envs.load("ball-walker", config=TaskConfig(steps=3, push=Push(0, 5.0)))
    policy = native_policy("ball-walker")
    steps = [env.reset()]
    while not steps[-1].last():
        steps.append(env.step(policy(steps[-1])))
    assert steps[-1].discount == 0.0 and env.task.status == FALL
    assert "contact point off the sole" in env.task.message
    assert env.physics.monitor.records == []  # fell inside step 0
    rewards = [s.reward for s in steps[1:]]
    assert all(0.0 <= r <= 1.0 for r in rewards) and rewards[-1] == 0.0 and max(rewards) > 0.5


def test_ball_walker_environment_refuses_what_it_does_not_run():
    with pytest.raises(BallwalkError, match="kinematic swing"):
        envs.load("ball-walker", options={"swing": "contact"})
    with pytest.raises(BallwalkError, match="drop --linear"):
        envs.load("ball-walker", options={"linear": True})
    with pytest.raises(BallwalkError, match="unknown init perturbation"):
        envs.load("ball-walker", init_perturbation={"dv_plus": 0.1})


def test_nan_action_is_a_recorded_status_and_wrong_shape_a_one_line_error():
    env = envs.load("rimless-wheel", seed=0)
    env.reset()
    ts = env.step(np.array([np.nan]))
    assert ts.last() and ts.discount == 0.0 and env.task.status == ERROR
    env.reset()
    with pytest.raises(BallwalkError, match=r"action must have shape \(1,\)"):
        env.step(np.zeros(3))


def test_bad_arguments_are_one_line_errors():
    with pytest.raises(BallwalkError, match="no environment for walker"):
        envs.load("unicycle")
    with pytest.raises(BallwalkError, match="unknown task"):
        envs.load("biped", "run")
    with pytest.raises(BallwalkError, match="unknown parameter"):
        envs.load("biped", params={"nope": 1.0})
    with pytest.raises(BallwalkError, match="long-sole"):
        envs.load("biped", variant="long-sole")  # a ball-walker variant
    with pytest.raises(BallwalkError, match="control_timestep"):
        envs.load("biped", control_timestep=0.00033)


def test_params_reach_the_plant_only():
    """A parameter override changes the environment's plant; the policy's nominal model is
    compiled from the unmodified MJCF."""
    from ballwalk_sim.policies import RimlessOutputFollowing

    env = envs.load("rimless-wheel", params={"hub_mass": 2.5})
    assert env.physics.mj_model.body("hub").mass[0] == 2.5
    assert RimlessOutputFollowing().model.body("hub").mass[0] == 2.0


def test_param_shift_resamples_within_its_ranges():
    env = envs.load("biped", "param_shift", seed=1)
    seen = []
    for _ in range(3):
        env.reset()
        seen.append(env.physics.mj_model.body("hip").mass[0])
    lo, hi = env.task.kit.PARAM_RANGES["hip_mass"]
    assert all(lo <= m <= hi for m in seen) and len(set(seen)) == 3


@pytest.mark.parametrize("walker", ["biped", "ball-walker"])
def test_a_frame_renders_headless(walker):
    """physics.render through the backend glselect chose (EGL or OSMesa)."""
    from ballwalk_sim import glselect

    if glselect.chosen_backend() is None:
        pytest.skip(glselect.HOW_TO_GET_ONE)
    env = envs.load(walker)
    env.reset()
    image = env.physics.render(height=60, width=80)
    assert image.shape == (60, 80, 3) and image.dtype == np.uint8
    assert image.std() > 1.0  # not a blank frame


# --- actuator ranges against the testbed's own controllers ---------------------------------------


def _largest_commands(argv: list[str]) -> dict[str, float]:
    """The largest |ctrl| per actuator over one `ballwalk` rollout (every mj_step2 / mj_step)."""
    from ballwalk_sim.cli import main

    largest: dict[str, float] = {}
    step2, step = mujoco.mj_step2, mujoco.mj_step

    def record(m, d):
        for i in range(m.nu):
            name = m.actuator(i).name
            largest[name] = max(largest.get(name, 0.0), abs(float(d.ctrl[i])))

    def hooked_step2(m, d):
        record(m, d)
        step2(m, d)

    def hooked_step(m, d, *n):
        record(m, d)
        step(m, d, *n)

    # The biped's loop is compiled (sim/semicircular_biped_kernel.py): its mj_step2 calls are
    # not these; a controller act patched in from Python runs from Python in that loop, so
    # the biped's commands are recorded as its controller returns them (before the torque
    # noise, 0.05 N m where shipped, against a ctrlrange of 3000 N m).
    from ballwalk_sim.control.semicircular_biped import BipedOutputFollowing

    act = BipedOutputFollowing.act

    def hooked_act(self, m, d):
        out = act(self, m, d)
        record(m, d)
        return out

    # The rimless wheel's loop is compiled (it calls MuJoCo's C API, not these bindings): its
    # controller keeps the largest |u| it commanded (each held over its period), read per run.
    from ballwalk_sim.sim.rimless_wheel import WheelSim

    wheel_run = WheelSim.run

    def hooked_wheel_run(sim, *args, **kwargs):
        try:
            return wheel_run(sim, *args, **kwargs)
        finally:
            if sim.model.nu:
                name = sim.model.actuator(0).name
                u = sim.controller.max_abs_u
                largest[name] = max(largest.get(name, 0.0), u)

    # The ball walker's kinematic stance loop is compiled too: it keeps the largest |ctrl| per
    # actuator it commanded (BallWalkerRun.ctrl_max), read per run.
    from ballwalk_sim.sim.ball_walker import BallWalkerRun

    ball_run = BallWalkerRun.run

    def hooked_ball_run(run, *args, **kwargs):
        try:
            return ball_run(run, *args, **kwargs)
        finally:
            for i, u in enumerate(run.ctrl_max.tolist()):
                name = run.m.actuator(i).name
                largest[name] = max(largest.get(name, 0.0), u)

    mujoco.mj_step2, mujoco.mj_step = hooked_step2, hooked_step
    BipedOutputFollowing.act = hooked_act
    WheelSim.run = hooked_wheel_run
    BallWalkerRun.run = hooked_ball_run
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            main(argv)
    finally:
        mujoco.mj_step2, mujoco.mj_step = step2, step
        BipedOutputFollowing.act = act
        WheelSim.run = wheel_run
        BallWalkerRun.run = ball_run
    return largest


def _golden_cases() -> dict[str, list[str]]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    try:
        from make_golden_logs import CASES
    finally:
        sys.path.pop(0)
    return CASES


_RANGE_CASES = {
    **{k: v for k, v in _golden_cases().items() if "passive" not in k and "linear" not in k},
    "rimless_wheel_tset_0.5": ["rollout", "rimless-wheel", "--tset", "0.5", "--steps", "3"],
    "biped_tset_0.5": ["rollout", "biped", "--tset", "0.5", "--steps", "3"],
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(_RANGE_CASES))
def test_own_controllers_stay_inside_the_ctrlrange(case):
    """The MJCF ctrlranges are wide enough that the testbed's controllers never saturate on the
    shipped scenarios (the golden rollouts and the smallest shipped T_set): largest command
    below 60 % of the range, so no existing result changes."""
    from ballwalk_sim.resources import model_path

    walker = _RANGE_CASES[case][1]
    xml = {"rimless-wheel": "rimless_wheel_torso", "biped": "semicircular_biped"}.get(
        walker, "ball_walker"
    )
    model = mujoco.MjModel.from_xml_path(str(model_path(xml)))
    largest = _largest_commands(_RANGE_CASES[case])
    assert largest
    for name, value in largest.items():
        act = model.actuator(name)
        assert act.ctrllimited[0] == 1, name
        assert value < 0.6 * min(-act.ctrlrange[0], act.ctrlrange[1]), (name, value)
