"""Exact, realizable gaits (33) cyclic on the rigid nonlinear single-support model: on the
long-sole variant at the validation's contact operating point (0.1 rad/s, T 0.6 s) and at
0.15 rad/s T 0.6 s, and on the paper's walker at 0.1 rad/s T 0.5 s, and their kinematic-swing
walks in MuJoCo (issue: ball walker with real MuJoCo impacts, Build 0 and 2).

The plans are the CLI's ``--plan-model nonlinear --plan-box sole --plan-rate-box 6
--sole-margin 0.03`` plans, solved here from their committed warm starts
(theory/ball_walker/plan_starts/*.json, scripts/make_plan_start.py --from-plan): seconds
instead of the 50-130 s of the continuation. Its realizability is
checked here on the NONLINEAR step's states (independently of the plan's own rows), and its
cyclicity with an adaptive integrator."""

from __future__ import annotations

import numpy as np
import pytest
from nonlinear_reference import adaptive_step

from ballwalk_sim.sim.ball_walker_setup import run_mujoco, setup_for
from ballwalk_sim.sim.result import OK
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.contact_forces import RealizabilityLimits, contact_forces
from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition
from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow

MARGIN = 0.03
# (variant, plan speed rad/s, T s): the measured exact realizable gaits with committed starts
POINTS = [("long-sole", 0.1, 0.6), ("long-sole", 0.15, 0.6), ("paper", 0.1, 0.5)]
SPEED = POINTS[0][1]  # the contact operating point (rad/s)


def _scenario(
    swing: str, steps: int = 100, point: tuple[str, float, float] = POINTS[0], **extra
) -> Scenario:
    variant, speed, step_time = point
    return Scenario(
        "ball-walker",
        steps=steps,
        variant=variant,
        options={
            "plan_model": "nonlinear",
            "plan_box": "sole",
            "plan_rate_box": 6.0,
            "sole_margin": MARGIN,
            "speed": speed,
            "step_time": step_time,
            "bounded": True,
            "swing": swing,
            "reset": True,
            **extra,
        },
    )


@pytest.mark.slow
@pytest.mark.parametrize("point", POINTS, ids=lambda v: str(v))
def test_an_exact_realizable_nonlinear_gait_exists(point):
    """Measured (E, stance normal force minimum along the nonlinear step, CoP margin):
    long-sole 0.1 / 0.6: 1.7e-30, 101.2 N, 0.053 rad; long-sole 0.15 / 0.6: 4.8e-30, 275 N,
    0.046 rad; paper 0.1 / 0.5: 3.7e-30, 431 N, 0.063 rad (threshold 1e-10, margin 100 N,
    asked 0.03 rad). The forces the plan reports are those of the nonlinear step's states,
    not of the linear Phi(k period) x0."""
    _, _, T = point
    th = setup_for(_scenario("kinematic", 1, point, reset_model="nonlinear")).theory
    plan, p, spec, K = th.plan, th.p_nom, th.cspec, th.K
    assert plan.stats["plan_model"] == "nonlinear"
    assert plan.best is not None and plan.best.exact, plan.message
    x0 = plan.best.x0
    assert plan.best.cost < spec.gait.exact_tol
    period = spec.walk.control_period
    f = step_flow(p, K, x0, T, period, 1, deriv=False)
    xs = np.real(f.traj[:, 0])
    F = contact_forces(p, xs, -(xs @ K.T))
    lim = RealizabilityLimits(spec.gait.normal_force_min, spec.collision.mu, spec.gait.friction_use)
    assert spec.gait.normal_force_min == 100.0
    assert np.min(F[:, 0]) >= spec.gait.normal_force_min - 1e-6  # stance sole pushes
    assert np.min(lim.rows(F)) >= -1e-6  # both normals and both friction cones
    real = plan.stats["realizability"]
    assert real["min_normal_force_sole"] == pytest.approx(np.min(F[:, 0]), abs=1e-9)
    lm = linear_model(p)
    lin = np.array([closed_loop_transition(lm.A, lm.B, K, k * period) @ x0 for k in range(len(xs))])
    F_lin = contact_forces(p, lin, -(lin @ K.T))  # the linear step's: another number
    assert abs(np.min(F_lin[:, 0]) - np.min(F[:, 0])) > 1.0
    lo, hi = p.theta1_limits
    assert f.theta1.min() >= lo + MARGIN - 1e-9 and f.theta1.max() <= hi - MARGIN + 1e-9
    assert plan.stats["sole_margin_achieved"] >= MARGIN - 1e-9
    # cyclic on the nonlinear model by an independent integrator (E of (24) + (29)); the
    # plan's RK4 (one substep per 1 ms control period) is 6.7e-6 off DOP853 at x(T)
    xf = adaptive_step(p, K, x0, T, period, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(xf - f.xf)) < 2e-5
    sysm = col.collision_system(p, x0[:4], xf, spec.collision.beta)
    status, z, _ = col.fit_qp(p, sysm, x0[4:], spec.collision, spec.bounds)
    assert status.startswith("ok")
    r = col.selector_P() @ z - x0[4:]
    assert 0.5 * float(r @ r) < 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("point", POINTS, ids=lambda v: str(v))
def test_kinematic_swing_walks_the_nonlinear_plan_100_steps_within_1_percent(point):
    """Measured, with the reset linearized about the nonlinear orbit (--reset-model
    nonlinear): long-sole 0.1 / 0.6: 0.10008 rad/s (post-impact error max 3.6e-3);
    long-sole 0.15 / 0.6: 0.15005 (1.1e-3); paper 0.1 / 0.5: 0.10001 (1.9e-4)."""
    variant, speed, _ = point
    r = run_mujoco(_scenario("kinematic", 100, point, reset_model="nonlinear"))
    assert r.status == OK, r.message
    assert r.summary["steps_completed"] == 100
    assert r.summary["plan_model"] == "nonlinear" and r.summary["variant"] == variant
    assert abs(r.summary["mean_speed"] - speed) / speed < 0.01


POST_IMPACT_BOUND = 0.1  # max |x+ - x0*| over the run (rad, m, rad/s, m/s)
IMPULSE_TOL = 0.2  # relative: MuJoCo's impact impulse vs the collision model on x-


@pytest.mark.slow
@pytest.mark.xfail(
    run=False,
    strict=True,
    reason=(
        "measured (nonlinear plan, --reset-model nonlinear, 100 steps asked): impact model "
        "rigid-lump (its own exact plan): ok, 100 steps at 0.0389 rad/s (0.39 of plan; main's "
        "bounded linear plan at this point: 0.63), post-impact error max 7.54, F1 impulse "
        "median 0.019 / max 0.121 relative off the collision model; impact model paper: reset "
        "QP infeasible at step 4 (0.0786 rad/s until then, post-impact max 4.91, F1 median "
        "0.24 off). Kinematic swing on the same plan: 0.10008 rad/s, so the loss is the real "
        "swing foot's (the lead's m1 sweep) and the real touchdown, not the plan"
    ),
)
def test_contact_swing_walks_the_nonlinear_plan_within_the_issue_targets():
    r = run_mujoco(_scenario("contact", reset_model="nonlinear", impact_model="rigid-lump"))
    assert r.status == OK, r.message
    assert abs(r.summary["mean_speed"] - SPEED) / SPEED < 0.02
    assert r.summary["post_impact_error_max"] < POST_IMPACT_BOUND
    for s in r.to_json()["steps"]:
        mj, model = np.asarray(s["impulses"]["F1"]), np.asarray(s["impulses_model"]["F1"])
        assert np.linalg.norm(mj - model) <= IMPULSE_TOL * np.linalg.norm(model)
