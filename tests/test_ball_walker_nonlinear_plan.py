"""Cyclic gait (33) on the rigid nonlinear single-support model (plan_model = "nonlinear")."""

from __future__ import annotations

import numpy as np
import pytest
from nonlinear_reference import adaptive_step

from ballwalk_sim.plant import load_plant
from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.dynamics import nonlinear_rhs
from ballwalk_sim.theory.ball_walker.lqr import design_lqr
from ballwalk_sim.theory.ball_walker.nonlinear_flow import (
    complex_step_points,
    flow_batch,
    rhs_batch,
    step_flow,
)
from ballwalk_sim.theory.ball_walker.nonlinear_gait import (
    NonlinearGaitProblem,
    get_nonlinear_plan,
)
from ballwalk_sim.theory.ball_walker.params import PARAMETERS, BallWalkerParams
from ballwalk_sim.theory.ball_walker.plan_cache import get_plan
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

X0 = np.array([-0.03, 0.01, 0.02, 0.005, 0.08, -0.02, 0.05, -0.01])


@pytest.fixture(scope="module")
def model():
    p = BallWalkerParams.from_model(load_plant("ball_walker.xml", PARAMETERS, {}).model)
    spec = load_controller_spec()
    return p, spec, design_lqr(p, spec)


def test_batched_rhs_is_the_nonlinear_model(model):
    p, _, _ = model
    rng = np.random.default_rng(1)
    X = rng.normal(size=(6, 8)) * 0.5
    U = rng.normal(size=(6, 2)) * 20.0
    batch = rhs_batch(p, X, U)
    for x, u, xd in zip(X, U, batch):
        ref = nonlinear_rhs(p, x, u)
        assert np.max(np.abs(xd - ref)) < 1e-8 * max(1.0, np.max(np.abs(ref)))


@pytest.mark.parametrize("swing_leg", [False, True])
def test_compiled_flow_is_the_numpy_rk4_of_the_batched_rhs(model, swing_leg):
    """The compiled closed-loop step (nonlinear_flow_kernel) is the RK4 of rhs_batch under the
    zero-order-hold LQR law: same states and same complex-step derivatives, to rounding (the
    paper's massless swing leg, and a swing leg with mass in the model)."""
    import dataclasses

    p, _, K = model
    if swing_leg:
        p = dataclasses.replace(p, m_swing=8.0, I_swing=0.4, d_swing=0.5)
    X = complex_step_points(X0)
    _, traj = flow_batch(p, K, X, 0.05, 1e-3, 2)
    h, x, ref = 5e-4, X.copy(), [X]
    for _ in range(50):
        u = -(x @ K.T)
        for _ in range(2):
            k1 = rhs_batch(p, x, u)
            k2 = rhs_batch(p, x + 0.5 * h * k1, u)
            k3 = rhs_batch(p, x + 0.5 * h * k2, u)
            k4 = rhs_batch(p, x + h * k3, u)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        ref.append(x)
    ref = np.stack(ref)
    np.testing.assert_allclose(traj.real, ref.real, rtol=0, atol=1e-12)
    scale = np.max(np.abs(ref.imag))
    np.testing.assert_allclose(traj.imag, ref.imag, rtol=0, atol=1e-11 * scale)
    real_xf, real_traj = flow_batch(p, K, X0, 0.05, 1e-3, 2)  # real in, real out
    assert real_traj.dtype == np.float64 and real_traj.shape == (51, 8)
    np.testing.assert_allclose(real_xf, ref[-1, 0].real, rtol=0, atol=1e-12)


def test_step_flow_jacobian_is_the_finite_difference_one(model):
    p, _, K = model
    f = step_flow(p, K, X0, 0.5, 1e-3)
    h = 1e-6
    for k in (1, 5):
        e = np.zeros(8)
        e[k] = h
        fp = step_flow(p, K, X0 + e, 0.5, 1e-3, deriv=False)
        fm = step_flow(p, K, X0 - e, 0.5, 1e-3, deriv=False)
        np.testing.assert_allclose(f.dxf[:, k], (fp.xf - fm.xf) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(f.dtheta1[:, k], (fp.theta1 - fm.theta1) / (2 * h), atol=1e-6)


@pytest.mark.slow
def test_step_flow_matches_an_adaptive_integrator(model):
    p, _, K = model
    f = step_flow(p, K, X0, 0.5, 1e-3, deriv=False)
    assert np.max(np.abs(f.xf - adaptive_step(p, K, X0))) < 1e-6


@pytest.fixture(scope="module")
def nonlinear_plan(model):
    p, spec, _ = model
    linear = get_plan(p, spec, 0.2, 0.5, True)
    return linear, get_nonlinear_plan(p, spec, linear, sole_margin=spec.gait.theta1_margin)


@pytest.mark.slow
def test_bounded_linear_optima_do_not_continue_to_an_exact_nonlinear_gait(model, nonlinear_plan):
    """The finding: (33) on the nonlinear model (same cones, qc-/impulse bounds, box, sole),
    continued from the bounded linear plan's exact optima by blending the step linear ->
    nonlinear, keeps an exact gait only for a small part of the blend; at the nonlinear model
    it stalls above the exact threshold at the sole's toe limit (31): the contact point's
    theta1 path reaches the margined toe within 1 mrad (measured 0.28962 against 0.29 on this
    code, exactly 0.29 (active) before the nonlinear step cache; E 1.864e-4 / 1.872e-4 at the
    same x0 to 3e-4). The linear optimum itself leaves the sole on the nonlinear model."""
    p, spec, _ = model
    linear, plan = nonlinear_plan
    prob = NonlinearGaitProblem(p, spec, 0.2, 0.5, True)
    assert prob.theta1_path(linear.best.x0).max() > p.theta1_limits[1]
    best = min(plan.optima, key=lambda o: o.cost)
    print(
        f"{plan.message}; E = {[o.cost for o in plan.optima]}; blend reached "
        f"{plan.stats['homotopy_s_exact']}; x0 {np.round(best.x0, 4)}; active {best.active}"
    )
    assert plan.best is None and "no exact cyclic gait" in plan.message
    assert best.cost > 1e3 * spec.gait.exact_tol
    assert max(plan.stats["homotopy_s_exact"]) < 0.25
    toe = p.theta1_limits[1] - spec.gait.theta1_margin
    assert toe - 1e-3 <= prob.theta1_path(best.x0).max() <= toe + 1e-6


@pytest.mark.slow
@pytest.mark.xfail(
    strict=False,
    reason=(
        "measured: no exact gait on the nonlinear model with this sole. Blending the step "
        "linear -> nonlinear from the bounded linear optima, the exact family ends at blend "
        "s in (0.0625, 0.125) with the paper box (then E = 1.9e-4 at s = 1), in (0.5, 0.625) "
        "with the theta1 box = sole and x0 rates +-3 rad/s, in (0.6875, 0.75) with rates "
        "+-6 rad/s, where both sole limits (31) are active: the nonlinear step needs more sole "
        "than l_h + l_t = 0.25 m at these bounded-qc- gaits"
    ),
)
def test_nonlinear_plan_is_cyclic_on_the_nonlinear_model(model, nonlinear_plan):
    p, spec, K = model
    _, plan = nonlinear_plan
    assert plan.best is not None, plan.message
    x0 = plan.best.x0
    xf = adaptive_step(p, K, x0)
    prob = NonlinearGaitProblem(p, spec, 0.2, 0.5, True)
    sysm = col.collision_system(p, x0[:4], xf, spec.collision.beta)
    status, z, _ = col.fit_qp(p, sysm, x0[4:], spec.collision, spec.bounds)
    r = prob.P @ z - x0[4:]
    assert status.startswith("ok")
    assert prob.e_com(x0) + 0.5 * float(r @ r) < 1e-8
    lo, hi = p.theta1_limits
    th1 = prob.theta1_path(x0)
    assert lo <= th1.min() and th1.max() <= hi


@pytest.mark.slow
def test_blend_zero_is_the_linear_problem(model, nonlinear_plan):
    """At blend s = 0 the nonlinear problem is the linear (33): the linear plan's exact
    optimum scores exact there, and not on the nonlinear model (s = 1)."""
    p, spec, _ = model
    linear, _ = nonlinear_plan
    x = linear.best.x0
    prob = NonlinearGaitProblem(p, spec, 0.2, 0.5, True, blend=0.0)
    assert prob.score(x).exact
    np.testing.assert_allclose(prob.end_state(x), prob.Phi @ x, atol=1e-14)
    prob.set_blend(1.0)
    assert not prob.score(x).exact


@pytest.mark.slow
def test_a_longer_sole_admits_an_exact_nonlinear_gait(model):
    """What would fix it (a diagnostic, not the paper's walker): with the sole lengthened to
    l_h = 0.15, l_t = 0.20 m (theta1 in [-0.3, 0.4]), the theta1 box = sole and the x0 rates
    widened to +-6 rad/s, the continuation reaches the nonlinear model with an exact gait,
    cyclic on the nonlinear model (checked by DOP853: E < 1e-8) with the sole kept. Measured:
    an impulse-free touchdown using both sole limits, qc- within 4 rad/s."""
    import dataclasses

    from ballwalk_sim.theory.ball_walker.nonlinear_gait import (
        continue_to_nonlinear,
        linear_starts_widened,
    )

    p0, spec, K = model
    p = dataclasses.replace(p0, l_heel=0.15, l_toe=0.20)
    starts = linear_starts_widened(p, spec, 0.2, 0.5, True, "sole", 6.0, n=1)
    prob = NonlinearGaitProblem(p, spec, 0.2, 0.5, True, "sole", rate_box=6.0)
    o, s = continue_to_nonlinear(prob, starts[0])
    print(f"s {s}; E {o.cost:.3g}; x0 {np.round(o.x0, 4)}; qc- {np.round(o.qc_minus, 4)}")
    assert s == 1.0 and o.exact
    xf = adaptive_step(p, K, o.x0)
    sysm = col.collision_system(p, o.x0[:4], xf, spec.collision.beta)
    status, z, _ = col.fit_qp(p, sysm, o.x0[4:], spec.collision, spec.bounds)
    r = prob.P @ z - o.x0[4:]
    assert status.startswith("ok")
    assert prob.e_com(o.x0) + 0.5 * float(r @ r) < 1e-8
    lo, hi = p.theta1_limits
    th1 = prob.theta1_path(o.x0)
    assert lo <= th1.min() and th1.max() <= hi
    assert np.max(np.abs(o.qc_minus)) < 6.0
    # an exact gait is a fixed point of the Section V reset linearized about its own orbit
    # (--reset-model nonlinear): from x0* at t = 0 it returns x+ = x0* and the plan's qc-
    # (measured 1.6e-3 rad/s, 1.5e-3); the paper's Phi(T) reset does not (4.0 rad/s off). On
    # the realizable near-gaits (E 1.36e-4, 8.6e-5) the nonlinear reset's x+ is 5.9-6.5
    # rad/s off (README, long-sole finding; scripts/walk_near_gait.py --reset-check)
    from ballwalk_sim.theory.ball_walker.gait import GaitPlan
    from ballwalk_sim.theory.ball_walker.reset import StepPredictor, swing_reset

    plan = GaitPlan([o], o, 1.0, 0.0, 0.5, 0.2, True, p, spec)
    nonlinear = StepPredictor.nonlinear(p, prob.K, 0.5, o.x0, spec.walk.control_period)
    errors = {}
    for name, pred in (("linear", StepPredictor.linear(p, prob.K, 0.5)), ("nonlinear", nonlinear)):
        rr = swing_reset(p, o.x0, 0.0, plan, prob.K, spec, o.x0, None, pred)
        assert rr.status == "ok"
        errors[name] = float(np.max(np.abs(rr.predicted_x_plus - o.x0)))
        if name == "nonlinear":
            assert np.max(np.abs(rr.qc_minus - o.qc_minus)) < 1e-2
    print("reset at x0*: max |x+ - x0*|", errors)
    assert errors["nonlinear"] < 1e-2 and errors["linear"] > 1.0


@pytest.mark.slow
def test_a_warm_start_at_another_speed_is_solved_not_returned(model):
    """An exact gait at 0.1 rad/s (the paper walker's committed warm start, E ~ 4e-30) as the
    start of the 0.105 rad/s problem: E is zero there but (32) is off by (0.1 - 0.105) T =
    -2.5e-3 rad. It must neither score exact nor come back as Gauss-Newton's "converged"
    unchanged (the convergence test once ignored (27), (32)); solved, it is an exact gait at the
    new speed. Measured: one step, x0 moved 0.0128, speed residual 2.5e-15 rad, E 3.3e-30."""
    from ballwalk_sim.theory.ball_walker.plan_starts import PlanInputs, find_start

    p, spec, _ = model
    x = find_start(PlanInputs.of(p, spec, 0.1, 0.5, True, "sole", 6.0, 0.03))
    assert x is not None
    prob = NonlinearGaitProblem(p, spec, 0.105, 0.5, True, "sole", rate_box=6.0, sole_margin=0.03)
    start = prob.score(x)
    assert start.cost < 1e-20 and not start.exact
    assert prob.speed_residual(x) == pytest.approx((0.1 - 0.105) * 0.5, abs=1e-12)
    o = prob.solve_warm(x)
    assert o.nlp_status == "converged" and o.exact, (o.nlp_status, o.cost, o.active)
    assert abs(prob.speed_residual(o.x0)) < 1e-10
    assert np.max(np.abs(o.x0 - x)) > 1e-3
