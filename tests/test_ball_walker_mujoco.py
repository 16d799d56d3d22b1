"""Ball walker in MuJoCo: the model against the linear model, observer, contacts, stance law."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_model_check import (
    SINGLE_STEP_X0,
    linear_model_from_mujoco,
    single_step_comparison,
)
from ballwalk_sim.control.ball_walker import Layout, Observer, Placer, world_pose
from ballwalk_sim.plant import load_plant
from ballwalk_sim.sim.ball_walker_mjcf import build_models
from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.params import PARAMETERS, BallWalkerParams


@pytest.fixture(scope="module")
def plant():
    return load_plant("ball_walker", PARAMETERS, {})


@pytest.fixture(scope="module")
def params(plant):
    return BallWalkerParams.from_model(plant.model)


def test_mass_matrix_and_stiffness_match_linear_model(plant, params):
    """MuJoCo's mass matrix and gravity Hessian pulled back to (theta0, theta1, theta2, l)
    reproduce M and the corrected G of eq. (1) (G22 = -159.9)."""
    M, G = linear_model_from_mujoco(plant)
    lm = linear_model(params)
    assert np.max(np.abs(M - lm.M)) / np.max(np.abs(lm.M)) < 1e-6
    assert np.max(np.abs(G - lm.G)) / np.max(np.abs(lm.G)) < 1e-6
    assert G[1, 1] == pytest.approx(-159.903, abs=1e-3)


def test_observer_inverts_placement(plant, params):
    """Observer(place(x)) = x for states across the sole and leg range."""
    m = build_models(plant, "kinematic")[0]
    d = mujoco.MjData(m)
    lay = Layout.from_model(m)
    obs, placer = Observer(m, lay, params.r0, params.L0), Placer(m, lay)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.uniform(-1, 1, 8) * np.array([0.3, 0.2, 0.3, 0.05, 1, 1, 1, 0.5])
        c = np.array([rng.uniform(-2, 2), params.r0])
        pose = world_pose(x, c, rng.uniform(-3, 3), params.r0, params.L0)
        placer.place(d, 0, pose, rng.uniform(-0.2, 0.2), np.zeros(3), np.zeros(3))
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(obs.leg_state(d, 0), x, atol=1e-10)


@pytest.mark.slow
def test_single_support_matches_rigid_and_linear_models(plant):
    """One LQR step in MuJoCo (real rolling contacts) against the rigid nonlinear model
    (independent integration) and the linear prediction Phi(T) x0."""
    one = single_step_comparison(plant, SINGLE_STEP_X0)
    print(
        f"MuJoCo - rigid nonlinear: {one['err_nonlinear']:.2e} rad; "
        f"MuJoCo - linear: {one['err_linear']:.2e} rad; slip {one['slip_floor']:.1e} m"
    )
    assert one["err_nonlinear"] < 1e-3
    assert one["err_linear"] < 5e-3
    assert abs(one["slip_floor"]) < 1e-5  # the cylinder rolls without slip on the floor
