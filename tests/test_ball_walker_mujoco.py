"""Ball walker in MuJoCo: the model against the linear model, observer, contacts, stance law."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballwalk_sim.control.ball_walker import Layout, Observer, Placer, world_pose
from ballwalk_sim.plant import load_plant
from ballwalk_sim.sim import ball_walker as bw
from ballwalk_sim.theory.ball_walker.dynamics import linear_model, nonlinear_rhs
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition, design_lqr
from ballwalk_sim.theory.ball_walker.params import PARAMETERS, BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec


@pytest.fixture(scope="module")
def plant():
    return load_plant("ball_walker", PARAMETERS, {})


@pytest.fixture(scope="module")
def params(plant):
    return BallWalkerParams.from_model(plant.model)


def test_mass_matrix_and_stiffness_match_linear_model(plant, params):
    """MuJoCo's mass matrix and gravity Hessian pulled back to (theta0, theta1, theta2, l)
    reproduce M and the corrected G of eq. (1) (G22 = -159.9)."""
    M, G = bw.linear_model_from_mujoco(plant)
    lm = linear_model(params)
    assert np.max(np.abs(M - lm.M)) / np.max(np.abs(lm.M)) < 1e-6
    assert np.max(np.abs(G - lm.G)) / np.max(np.abs(lm.G)) < 1e-6
    assert G[1, 1] == pytest.approx(-159.903, abs=1e-3)


def test_observer_inverts_placement(plant, params):
    """Observer(place(x)) = x for states across the sole and leg range."""
    m = bw.build_models(plant, "kinematic")[0]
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


def _one_step(plant, params, x0, T=0.5):
    """MuJoCo single support for T under the LQR law: (final x, cylinder slip in m)."""
    cs = load_controller_spec()
    K = design_lqr(params, cs)
    lm = linear_model(params)
    theory = bw.Theory(
        params, params, cs, K, None, x0, np.zeros(5), closed_loop_transition(lm.A, lm.B, K, T)
    )
    run = bw.BallWalkerRun(plant, theory, bw.RunOptions(step_time=T))
    run.hip_lock = 0.0
    run._set_model(0)
    run.place(0, x0, np.array([0.0, params.r0]), 0.0)
    run.swing_from = run.swing_to = run._leg_q(1)
    assert run.stance_phase(0) is None
    c, phi = run.cylinder_state()
    xf = run.obs.leg_state(run.d, 0)
    return xf, c[0] - params.r0 * phi, run


def _nonlinear_reference(params, x0, K, T=0.5, period=1e-3):
    """The theory's nonlinear rigid model under the same zero-order-hold LQR law."""
    x = np.array(x0, float)
    for _ in range(round(T / period)):
        u = -K @ x
        sol = solve_ivp(
            lambda t, y, u=u: nonlinear_rhs(params, y, u),
            (0, period),
            x,
            rtol=1e-10,
            atol=1e-12,
            method="DOP853",
        )
        x = sol.y[:, -1]
    return x


@pytest.mark.slow
def test_single_support_matches_rigid_and_linear_models(plant, params):
    """One LQR step in MuJoCo (real rolling contacts) against the rigid nonlinear model
    (independent integration) and the linear prediction Phi(T) x0."""
    x0 = np.array([-0.03, 0.01, 0.0, 0.0, 0.08, -0.02, 0.0, 0.0])
    xf, slip, run = _one_step(plant, params, x0)
    K = run.th.K
    x_nl = _nonlinear_reference(params, x0, K)
    x_lin = run.th.phi_T @ x0
    err_nl = np.max(np.abs(xf[:4] - x_nl[:4]))
    err_lin = np.max(np.abs(xf[:4] - x_lin[:4]))
    print(f"MuJoCo - rigid nonlinear: {err_nl:.2e} rad; MuJoCo - linear: {err_lin:.2e} rad")
    assert err_nl < 1e-3
    assert err_lin < 5e-3
    assert abs(slip) < 1e-5  # the cylinder rolls without slip on the floor
