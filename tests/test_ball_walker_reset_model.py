"""The reset's step predictor (theory reset.StepPredictor): the paper's Phi and the nonlinear
step linearized about the planned orbit."""

from __future__ import annotations

import numpy as np
import pytest

from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition, design_lqr
from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow
from ballwalk_sim.theory.ball_walker.params import nominal_params
from ballwalk_sim.theory.ball_walker.reset import StepPredictor
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

X_STAR = np.array([-0.03, 0.01, 0.02, 0.005, 0.08, -0.02, 0.05, -0.01])
T, PERIOD = 0.5, 1e-3


@pytest.fixture(scope="module")
def setup():
    p = nominal_params()
    return p, design_lqr(p, load_controller_spec())


def test_linear_predictor_is_phi(setup):
    p, K = setup
    lm = linear_model(p)
    pred = StepPredictor.linear(p, K, T)
    A, c = pred.affine(0.2)
    np.testing.assert_allclose(A, closed_loop_transition(lm.A, lm.B, K, T - 0.2), atol=1e-13)
    assert not np.any(c)


@pytest.mark.slow
def test_nonlinear_predictor_is_the_flow_on_the_orbit_and_second_order_off_it(setup):
    """On the planned orbit the prediction is the nonlinear step itself; off it the error of
    the linearization falls quadratically with the distance (halving dx quarters it)."""
    p, K = setup
    pred = StepPredictor.nonlinear(p, K, T, X_STAR, PERIOD)
    xf = step_flow(p, K, X_STAR, T, PERIOD, deriv=False).xf
    np.testing.assert_allclose(pred.end_state(X_STAR, 0.0), xf, atol=1e-12)
    # from 0.2 s into the step, on the orbit
    k = 200
    xk = np.real(step_flow(p, K, X_STAR, k * PERIOD, PERIOD, deriv=False).xf)
    np.testing.assert_allclose(pred.end_state(xk, k * PERIOD), xf, atol=1e-10)
    dx = np.array([0.005, -0.002, 0.005, 0.001, 0.02, 0.02, -0.02, 0.01])
    errs = []
    for s in (0.5, 0.25):  # measured 0.059, 0.0146
        x = X_STAR + s * dx
        ref = step_flow(p, K, x, T, PERIOD, deriv=False).xf
        errs.append(np.max(np.abs(pred.end_state(x, 0.0) - ref)))
    assert errs[1] < 0.3 * errs[0]
    # the linear (paper) prediction misses the nonlinear step on the orbit itself by more
    # (measured 0.114)
    lin = StepPredictor.linear(p, K, T).end_state(X_STAR, 0.0)
    assert np.max(np.abs(lin - xf)) > 5 * errs[1]


@pytest.mark.slow
def test_nonlinear_reset_walks_the_paper_walker_closer_to_its_plan():
    """MuJoCo, kinematic swing, paper-literal plan, Section V on, 100 steps: the reset that
    predicts with the nonlinear step linearized about the planned orbit (measured: 0.19979
    rad/s, post-impact error max 0.0033, median 0.0015) against the paper's Phi(T) (0.19812,
    0.0416, 0.0396); both labelled in the summary."""
    from ballwalk_sim.analysis.ball_walker_validation import CASES, case_scenario
    from ballwalk_sim.sim.ball_walker_setup import run_mujoco
    from ballwalk_sim.sim.result import OK

    r = run_mujoco(
        case_scenario(CASES[0], "kinematic", True, 100, bounded=False, reset_model="nonlinear")
    )
    s = r.summary
    print(s["mean_speed"], s["post_impact_error_max"], s["post_impact_error_median"])
    assert r.status == OK and s["steps_completed"] == 100 and s["reset_model"] == "nonlinear"
    assert abs(s["mean_speed"] - 0.2) / 0.2 < 0.005
    assert s["post_impact_error_max"] < 0.01
