"""Single-support contact forces of the rigid ball-walker model (theory contact_forces) and the
realizability rows of the gait problems (33)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from ballwalk_sim.plant import load_plant
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.theory.ball_walker.contact_forces import (
    RealizabilityLimits,
    contact_forces,
    force_report,
    static_forces,
)
from ballwalk_sim.theory.ball_walker.dynamics import jacobians, linear_model, nonlinear_rhs
from ballwalk_sim.theory.ball_walker.gait import GaitProblem
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition, design_lqr
from ballwalk_sim.theory.ball_walker.nominal import build_theory
from ballwalk_sim.theory.ball_walker.nonlinear_gait import NonlinearGaitProblem
from ballwalk_sim.theory.ball_walker.params import PARAMETERS, BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

X0 = np.array([-0.03, 0.01, 0.02, 0.005, 0.3, -1.0, 0.5, -0.1])


def realizable(spec):
    """The spec with the realizability constraints on (as a MuJoCo run plans)."""
    return dataclasses.replace(spec, gait=dataclasses.replace(spec.gait, realizable=True))


@pytest.fixture(scope="module")
def model():
    plant = load_plant("ball_walker.xml", PARAMETERS, {})
    p = BallWalkerParams.from_model(plant.model)
    spec = load_controller_spec()
    return plant, p, spec, design_lqr(p, spec)


def test_forces_at_rest_are_the_weights(model):
    """Upright at rest with the static leg force: the sole carries foot + lump, the floor the
    whole walker, no tangential force (closed form)."""
    _, p, _, _ = model
    F = contact_forces(p, np.zeros(8), np.zeros(2))
    np.testing.assert_allclose(F, static_forces(p), atol=1e-9)
    assert F[0] == pytest.approx((p.m1 + p.m2) * p.g)
    assert F[2] == pytest.approx((p.m0 + p.m1 + p.m2) * p.g)


def _momentum_rate_forces(p: BallWalkerParams, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Independent route: accelerations from ``dynamics.nonlinear_rhs`` (finite-difference
    velocity terms), linear momentum rates sum m (J theta'' + Jdot thetadot) with Jdot by
    central differences of ``dynamics.jacobians``; F = dP/dt + m g e_y per subsystem."""
    theta, qd = x[:4], x[4:]
    qdd = nonlinear_rhs(p, x, u)[4:]
    h = 1e-6
    Jp, Jm, J = jacobians(p, theta + h * qd), jacobians(p, theta - h * qd), jacobians(p, theta)

    def acc(key: str) -> np.ndarray:
        return J[key] @ qdd + (Jp[key] - Jm[key]) @ qd / (2 * h)

    ey = np.array([0.0, 1.0])
    F1 = p.m1 * (acc("A") + p.g * ey) + p.m2 * (acc("M") + p.g * ey)
    F0 = p.m0 * (acc("c") + p.g * ey) + F1
    a = theta[0] + theta[1]
    n, t = np.array([np.sin(a), np.cos(a)]), np.array([np.cos(a), -np.sin(a)])
    return np.array([F1 @ n, F1 @ t, F0[1], F0[0]])


def test_forces_are_the_momentum_balance_of_the_reference_model(model):
    _, p, _, K = model
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=8) * np.array([0.2, 0.1, 0.3, 0.03, 1.0, 2.0, 2.0, 0.3])
        u = -K @ x
        ref = _momentum_rate_forces(p, x, u)
        np.testing.assert_allclose(contact_forces(p, x, u), ref, rtol=1e-6, atol=1e-4)


def test_batched_forces_match_pointwise(model):
    _, p, _, K = model
    rng = np.random.default_rng(4)
    X = rng.normal(size=(3, 4, 8)) * 0.2
    U = -(X @ K.T)
    F = contact_forces(p, X, U)
    for i in range(3):
        for j in range(4):
            np.testing.assert_allclose(F[i, j], contact_forces(p, X[i, j], U[i, j]), rtol=1e-12)


def mujoco_step_forces(plant, p, K, x0: np.ndarray, periods: int) -> np.ndarray:
    """MuJoCo (kinematic swing, real rolling contacts) under the LQR from x0: per control
    period, the sole-cylinder and floor-cylinder forces of MuJoCo's constraint solve
    (``mj_contactForce`` on the contacts of that physics step, resolved in the world frame
    along the cylinder normal at the measured contact angle) beside the rigid model's forces at
    the measured state and command. Rows: [N1, T1, N0, T0] MuJoCo, then the same rigid."""
    th = build_theory(p, p, load_controller_spec(), None, step_time=0.5, control_period=1e-3, x0=x0)
    run = BallWalkerRun(plant, th, BallWalkerOptions(step_time=0.5))
    run.start_at(x0)
    lay, f, rows = run.lay, np.zeros(6), []
    for _ in range(periods):
        m, d = run.m, run.d
        mujoco.mj_step1(m, d)
        x = run.obs.leg_state(d, 0)
        u = -K @ x
        run.lqr.apply(d, 0, u)
        mujoco.mj_step2(m, d)
        a = x[0] + x[1]
        n1, t1 = np.array([np.sin(a), np.cos(a)]), np.array([np.cos(a), -np.sin(a)])
        F1, F0 = np.zeros(2), np.zeros(2)
        for i in range(d.ncon):
            c = d.contact[i]
            g = (int(c.geom[0]), int(c.geom[1]))
            if lay.cylinder_geom not in g:
                continue
            mujoco.mj_contactForce(m, d, i, f)
            w = c.frame.reshape(3, 3).T @ f[:3]
            w2 = np.array([w[0], w[2]])
            if lay.floor in g:
                F0 += w2 if w2[1] > 0 else -w2  # the floor pushes the cylinder up
            elif lay.legs[0].sole in g:
                F1 += w2 if w2 @ n1 > 0 else -w2  # the cylinder pushes the sole out
        rows.append([F1 @ n1, F1 @ t1, F0[1], F0[0], *contact_forces(p, x, u)])
        mujoco.mj_step(m, d, run.nsub - 1)
    return np.array(rows)


@pytest.mark.slow
def test_forces_match_mujoco_efc_forces_over_a_step(model):
    """The rigid model's constraint forces against MuJoCo's (efc_force through
    mj_contactForce) over 0.1 s of an LQR step with large rates (|theta1dot| = 1 rad/s): after
    the placement transient (10 ms), within 1 % of the weight they carry."""
    plant, p, _, K = model
    rows = mujoco_step_forces(plant, p, K, X0, 100)[10:]
    mj, rig = rows[:, :4], rows[:, 4:]
    scale = static_forces(p)[[0, 0, 2, 2]]
    err = np.max(np.abs(mj - rig) / scale, axis=0)
    print("max |MuJoCo - rigid| / weight, [N1, T1, N0, T0]:", err)
    assert np.all(err < 0.01)
    assert rows[:, 0].min() > 300.0  # the comparison is over a carried, pushing contact


@pytest.mark.parametrize("cls", [GaitProblem, NonlinearGaitProblem])
def test_realizability_rows_have_exact_derivatives(model, cls):
    _, p, spec, _ = model
    prob = cls(p, realizable(spec), 0.2, 0.5, True)
    x = np.array([-0.3, -0.1, 0.6, 0.03, 0.3, -1.5, 1.0, -0.15])
    g, dg = prob.force_rows(x, deriv=True)
    assert g.shape == (6 * (round(0.5 / spec.walk.control_period) + 1),)
    h = 1e-6
    for k in (0, 5):
        e = np.zeros(8)
        e[k] = h
        prob._force_key = None
        gp = prob.force_rows(x + e)[0].copy()
        prob._force_key = None
        gm = prob.force_rows(x - e)[0].copy()
        fd = (gp - gm) / (2 * h)
        assert np.max(np.abs(dg[:, k] - fd)) < 1e-6 * max(1.0, np.max(np.abs(fd)))


def test_rows_are_the_cone_and_margin_faces():
    lim = RealizabilityLimits(normal_min=100.0, mu=1.0, friction_use=0.8)
    F = np.array([500.0, 300.0, 2000.0, -1700.0])
    np.testing.assert_allclose(lim.rows(F), [400.0, 1900.0, 100.0, 700.0, 3300.0, -100.0])
    rep = force_report(F[None, :])
    assert rep["worst_friction_ratio_sole"] == pytest.approx(0.6)
    assert rep["worst_friction_ratio_floor"] == pytest.approx(0.85)
    assert force_report(np.array([[-5.0, 1.0, 10.0, 0.0]]))["worst_friction_ratio_sole"] is None


def test_realizability_off_is_problem_33_as_written(model):
    """The controller spec's default (the paper's figures, the linear walks) has no rows."""
    _, p, spec, _ = model
    assert not spec.gait.realizable
    prob = GaitProblem(p, spec, 0.2, 0.5, True)
    g, dg = prob.force_rows(X0, deriv=True)
    assert g.shape == (0,) and dg.shape == (0, 8)


@pytest.mark.slow
def test_plans_walked_in_mujoco_keep_the_stance_normal_force_above_its_margin(model):
    """The paper-literal plan the kinematic MuJoCo runs walk (setup_for: realizability on;
    the realizable bounded plan does not exist on the paper's sole, test_ball_walker_mujoco_walk)
    keeps, at every control
    instant of its step, the stance normal force >= gait.normal_force_min and both contacts
    inside friction_use * mu, recomputed here from the plan's x0 along Phi(k period) x0 with
    the rigid model's forces (and reported so in the plan JSON)."""
    from ballwalk_sim.analysis.ball_walker_validation import CASES, case_scenario
    from ballwalk_sim.sim.ball_walker_setup import setup_for

    _, p, _, K = model
    setup = setup_for(case_scenario(CASES[0], "kinematic", True, 1, bounded=False))
    th = setup.theory
    assert th.cspec.gait.realizable
    lim = th.cspec.gait.normal_force_min
    mu_use = th.cspec.gait.friction_use * th.cspec.collision.mu
    rep = th.plan.to_json()["realizability"]
    print(rep)
    assert th.x0 is not None
    A, B = linear_model(p).A, linear_model(p).B
    xs = np.array([closed_loop_transition(A, B, K, k * 1e-3) @ th.x0 for k in range(501)])
    F = contact_forces(p, xs, -(xs @ K.T))
    assert F[:, 0].min() >= lim - 1e-6 and F[:, 2].min() >= lim - 1e-6
    assert np.all(np.abs(F[:, 1]) <= mu_use * F[:, 0] + 1e-6)
    assert np.all(np.abs(F[:, 3]) <= mu_use * F[:, 2] + 1e-6)
    assert rep["min_normal_force_sole"] == pytest.approx(F[:, 0].min())
    assert rep["worst_friction_ratio_sole"] == pytest.approx(np.max(np.abs(F[:, 1]) / F[:, 0]))


LONG_SOLE_EXACT_X0 = np.array([-0.215, -0.2875, 0.623, -0.0103, 0.2575, -4.043, 3.970, -0.539])


def test_the_exact_long_sole_nonlinear_gait_needs_the_cylinder_to_pull(model):
    """The finding behind the long-sole variant's step-0 fall (issue: the foot left the
    cylinder at t = 0.014 s in MuJoCo): at the exact gait cyclic on the nonlinear model (heel
    0.15 m, toe 0.20 m; x0 as measured, 4 digits) the rigid model under u = -K x needs a
    stance normal force of -2265 N at t = 0 (ankle torque -489 N m), negative for the first 3
    control instants (measured -2265, -817, -149 N), then pushing."""
    _, p0, spec, _ = model
    p = dataclasses.replace(p0, l_heel=0.15, l_toe=0.20)
    prob = NonlinearGaitProblem(p, realizable(spec), 0.2, 0.5, True, "sole", rate_box=6.0)
    F, _ = prob.force_path(LONG_SOLE_EXACT_X0)
    u0 = -prob.K @ LONG_SOLE_EXACT_X0
    assert u0[0] == pytest.approx(-489.0, abs=1.0)
    assert F[0, 0] == pytest.approx(-2265.0, abs=5.0)
    assert np.all(F[:3, 0] < 0.0) and np.all(F[3:, 0] > 0.0)
    assert np.min(prob.force_rows(LONG_SOLE_EXACT_X0)[0]) < 0.0
