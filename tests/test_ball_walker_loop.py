"""The compiled kinematic-swing stance loop (sim/ball_walker_loop.py) against the per-period
Python API it shares its compiled pieces with (``BallWalkerRun.control_period``, which the
contact swing and the environment drive): the same physics bit for bit, monitor included;
and the LQR's ``np.dot`` in the loop is NumPy's ``K @ x``."""

from __future__ import annotations

import mujoco
import numba
import numpy as np

from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.sim.scenario import Push, Scenario

WALKS = {"swing": "kinematic", "bounded": False, "speed_correction": True}


def _runs(scenario: Scenario) -> tuple[BallWalkerRun, BallWalkerRun]:
    su = setup_for(scenario)
    return tuple(BallWalkerRun(su.plant, su.theory, su.options) for _ in range(2))


def _python_stance(run: BallWalkerRun, step: int):
    run.monitor.start(float(run.d.time))
    for k in range(run.n_ctrl):
        fail = run.control_period(step, k, (k + 1) / run.n_ctrl)
        if fail is not None:
            return fail
    mujoco.mj_step1(run.m, run.d)  # as the compiled phase ends
    return None


def test_compiled_stance_equals_the_python_control_periods():
    scenario = Scenario("ball-walker", steps=2, seed=1, noise_sigma=0.3, push=Push(0, 1.0))
    scenario.options.update(WALKS)
    a, b = _runs(scenario)
    xa, xb = a.begin(), b.begin()
    assert np.array_equal(xa, xb)
    for i in range(2):
        sa, sb = a.start_step(i, xa), b.start_step(i, xb)
        assert a.stance_phase(i) is None and _python_stance(b, i) is None
        assert np.array_equal(a.d.qpos, b.d.qpos) and np.array_equal(a.d.qvel, b.d.qvel)
        assert np.array_equal(a.monitor.state, b.monitor.state, equal_nan=True)
        assert a.monitor.samples == a.n_ctrl and a.monitor.use_floor > 0.0
        ra, _ = a.finish_step(sa)
        rb, _ = b.finish_step(sb)
        xa, xb = ra.x_plus, rb.x_plus
        assert np.array_equal(xa, xb)
    assert float(a.d.time) > 0.9  # two steps of T = 0.5 s walked


def test_a_fall_is_caught_in_the_same_period_with_the_same_words():
    scenario = Scenario("ball-walker", steps=2, seed=3, noise_sigma=0.2, push=Push(0, 8.0))
    scenario.options.update(WALKS)
    a, b = _runs(scenario)
    xa, xb = a.begin(), b.begin()
    a.start_step(0, xa)
    b.start_step(0, xb)
    fa, fb = a.stance_phase(0), _python_stance(b, 0)
    assert fa is not None and fa == fb and fa[0] == "fall"
    assert a.d.time == b.d.time < 0.5
    assert np.array_equal(a.monitor.state, b.monitor.state, equal_nan=True)


@numba.njit(cache=True)
def _dot(K, x):
    return np.dot(K, x)


def test_the_loops_matrix_product_is_numpys():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        K = rng.standard_normal((2, 8)) * 10.0 ** rng.uniform(-3, 3, (2, 8))
        x = rng.standard_normal(8) * 10.0 ** rng.uniform(-3, 1, 8)
        assert np.array_equal(_dot(K, x), K @ x)
