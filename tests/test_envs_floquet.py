"""MuJoCo Floquet multipliers through the environment (``envs.floquet``): the ball walker's
impact-section map under the testbed's own policy equals the native section map."""

from __future__ import annotations

import numpy as np

from ballwalk_sim import policies
from ballwalk_sim.analysis.floquet_ball_walker import BallWalkerSection, ball_walker_scenario
from ballwalk_sim.envs.floquet import EnvSection


def test_ball_walker_section_map_equals_the_native_one():
    """One evaluation of the return map x+ -> x+ (one step from a perturbed post-impact state)
    through the environment with ``BallWalkerLQR`` equals ``BallWalkerSection``'s (the native
    run the ``ballwalk floquet ball-walker`` multipliers come from) bit for bit, and the
    perturbation moves the next post-impact state (so the map is not a constant)."""
    env_map = EnvSection(lambda: policies.native_policy("ball-walker"))
    native_map = BallWalkerSection(ball_walker_scenario())
    np.testing.assert_array_equal(env_map.x0, native_map.x0)
    x = env_map.x0 + np.array([1e-3, -2e-3, 1e-3, 1e-4, 0.01, -0.01, 0.02, 1e-3])
    mine, theirs = env_map(x), native_map(x)
    assert np.all(np.isfinite(mine))
    np.testing.assert_array_equal(mine, theirs)
    assert np.max(np.abs(mine - env_map(env_map.x0))) > 1e-6
