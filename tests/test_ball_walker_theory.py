"""Ball walker theory: LQR, collision QP (27)-(29), gait optimizer (33), reset, linear walking."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm

from ballwalk_sim.sim.result import OK
from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker import dynamics as dyn
from ballwalk_sim.theory.ball_walker.gait import GaitProblem, plan_gait
from ballwalk_sim.theory.ball_walker.linear_walk import walk_linear
from ballwalk_sim.theory.ball_walker.lqr import (
    closed_loop_transition,
    design_lqr,
    torque_gramian,
)
from ballwalk_sim.theory.ball_walker.params import load_params, nominal_params
from ballwalk_sim.theory.ball_walker.reset import com_jacobian, inverse_kinematics, swing_reset
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

P = nominal_params()
SPEC = load_controller_spec()
K = design_lqr(P, SPEC)
LM = dyn.linear_model(P)
PHI = closed_loop_transition(LM.A, LM.B, K, 0.5)


@pytest.fixture(scope="module")
def plans():
    """The two 100-start plans at T = 0.5 s, 0.2 rad/s (shared by the tests)."""
    return {b: plan_gait(P, 0.2, 0.5, 100, 0, 2, b, SPEC) for b in (False, True)}


# --- LQR -----------------------------------------------------------------------------------


def test_closed_loop_is_hurwitz_for_lqr_and_pole_placement() -> None:
    for method in ("lqr", "place"):
        Km = design_lqr(P, load_controller_spec(overrides={"lqr.method": method}))
        ev = np.linalg.eigvals(LM.A - LM.B @ Km)
        assert np.max(ev.real) < -0.5
    # per-block design: tau2 never acts on l and f never on theta
    assert np.all(K[0, [3, 7]] == 0) and np.all(K[1, [0, 1, 2, 4, 5, 6]] == 0)


def test_energy_gramian_is_exact() -> None:
    W = torque_gramian(LM.A, LM.B, K, 0.5)
    x0 = np.array([-0.05, 0.02, 0.01, 0.01, 0.2, -0.1, 0.05, 0.1])
    Acl = LM.A - LM.B @ K
    val, _ = quad(
        lambda t: float((K[0] @ expm(Acl * t) @ x0) ** 2),
        0,
        0.5,
        limit=400,
        epsabs=1e-12,
        epsrel=1e-12,
    )
    assert x0 @ W @ x0 == pytest.approx(val, rel=1e-8)


# --- collision ------------------------------------------------------------------------------


def _momentum(p, qo, qleg_a, qleg_b, Ja, Jb, beta=0.5):
    """Total linear momentum (N s) of cylinder + two legs (foot at the ankle, beta of m2)."""
    return p.m0 * qo[:2] + sum(
        p.m1 * q[:2] + beta * p.m2 * (J @ q) for q, J in ((qleg_a, Ja), (qleg_b, Jb))
    )


def _impact_cases():
    rng = np.random.default_rng(3)
    base = np.array([-0.05, 0.0, 0.02, 0.0, 0.2, -0.1, 0.05, 0.0])
    return [base] + [
        base + rng.normal(size=8) * [0.02, 0.02, 0.02, 0.01, 0.05, 0.05, 0.05, 0.02]
        for _ in range(3)
    ]


@pytest.mark.parametrize("bounded", [False, True])
@pytest.mark.parametrize("case", range(4))
def test_collision_qp_equalities_cones_independent_solve_momentum(bounded, case) -> None:
    x0 = _impact_cases()[case]
    xf = PHI @ x0
    bounds = SPEC.bounds if bounded else None
    sysm = col.collision_system(P, x0[:4], xf, SPEC.collision.beta)
    assert np.linalg.matrix_rank(sysm.Q) == 23
    status, z, pieces = col.fit_qp(P, sysm, x0[4:], SPEC.collision, bounds)
    assert status.startswith("ok")
    # every equality of (27)
    assert np.max(np.abs(sysm.Q @ z - sysm.b)) < 1e-9
    # the enforced cones (and bounds)
    C, d = pieces["C"], pieces["d"]
    scale = np.linalg.norm(C, axis=1)
    assert np.min((C @ z - d) / scale) > -1e-9
    # an independent solve: active-set enumeration of the same QP
    S, gu = col.whiten(pieces["R"], pieces["c"])  # exact change of variables, w = S u
    u_e = col.enumerate_active_sets(np.eye(S.shape[1]), gu, pieces["Cw"] @ S, pieces["dw"])
    z_e = pieces["z_p"] + pieces["N"] @ (S @ u_e)
    assert np.max(np.abs(z - z_e)) <= 1e-8 * max(1.0, np.max(np.abs(z)))
    # impulse-momentum balance of the whole system: only F0 changes its momentum
    I = col.IDX
    pre = _momentum(P, sysm.qo_minus, sysm.qs_minus, z[I["qc-"]], sysm.J_s["M"], sysm.J_c["M"])
    post = _momentum(P, z[I["qo+"]], z[I["qs+"]], z[I["qc+"]], sysm.J_s["M"], sysm.J_c["M"])
    np.testing.assert_allclose(post - pre, z[I["F0"]], atol=1e-8 * max(1, np.abs(z).max()))
    # the collision map applied to the fitted qc- gives the same impact
    opts = col.ImpactOptions(x0[:4], None, SPEC.collision, bounds)
    again = col.solve_impact(P, xf, z[I["qc-"]], opts)
    np.testing.assert_allclose(again.z, z, atol=1e-8 * max(1, np.abs(z).max()))


def test_unbounded_fit_needs_absurd_swing_velocities_bounded_does_not() -> None:
    x0 = _impact_cases()[0]
    xf = PHI @ x0
    free = col.solve_impact(P, xf, None, col.ImpactOptions(x0[:4], x0[4:], SPEC.collision, None))
    bnd = col.solve_impact(
        P, xf, None, col.ImpactOptions(x0[:4], x0[4:], SPEC.collision, SPEC.bounds)
    )
    assert np.max(np.abs(free.qc_minus)) > 100.0  # m/s: the flat null-space direction
    b = SPEC.bounds
    assert np.all(np.abs(bnd.qc_minus[:2]) <= b.v_max + 1e-9)
    assert np.all(np.abs(bnd.qc_minus[2:4]) <= b.rate_max + 1e-9)


def test_failed_qp_is_reported_with_its_status() -> None:
    x0 = _impact_cases()[0]
    tight = load_controller_spec(overrides={"bounds.approach_max": -1.0}).bounds
    res = col.solve_impact(
        P, PHI @ x0, None, col.ImpactOptions(x0[:4], x0[4:], SPEC.collision, tight)
    )
    assert res.status == "qp_infeasible"
    assert np.all(np.isnan(res.x_plus))


# --- gait ------------------------------------------------------------------------------------


def test_gait_gradients_are_exact() -> None:
    pr = GaitProblem(P, SPEC, 0.2, 0.5, True)
    v = np.concatenate([pr.lo + (pr.hi - pr.lo) * 0.3, np.random.default_rng(1).normal(size=26)])
    h = 1e-6
    eye = np.eye(34)
    _, g = pr.objective(v)
    g_fd = [(pr.objective(v + h * e)[0] - pr.objective(v - h * e)[0]) / (2 * h) for e in eye]
    np.testing.assert_allclose(g, g_fd, atol=1e-6)
    Je = np.array([(pr.eq(v + h * e) - pr.eq(v - h * e)) / (2 * h) for e in eye]).T
    np.testing.assert_allclose(pr.eq_jac(v), Je, atol=1e-5 * np.abs(Je).max())
    Ji = np.array([(pr.ineq(v + h * e) - pr.ineq(v - h * e)) / (2 * h) for e in eye]).T
    np.testing.assert_allclose(pr.ineq_jac(v), Ji, atol=1e-6 * max(1, np.abs(Ji).max()))


@pytest.mark.slow
def test_gait_unbounded_energy_ordering(plans) -> None:
    plan = plans[False]
    st = plan.stats
    print("unbounded:", {k: v for k, v in st.items()}, "wall", plan.wall_s)
    assert st["spearman_abs_theta01_energy"] > 0.5  # smaller |theta0+theta1|, lower energy
    assert plan.best is not None and plan.best.exact
    assert st["fraction_below_1e-8"] >= 0.85


@pytest.mark.slow
@pytest.mark.xfail(
    strict=False,
    reason="measured 0.89-0.90 of 100 starts below 1e-8 (seed 0); every miss is the same "
    "constrained local minimum E = 1.67e-6 (theta1 at the box bound 0.15, theta2dot at -pi/2, "
    "toe limit (31) and F1 cone active), a true minimum of (33) that attracts ~10% of starts",
)
def test_gait_unbounded_fraction_exact_paper_claim(plans) -> None:
    assert plans[False].stats["fraction_below_1e-8"] >= 0.90  # the paper: "most" below 1e-8


@pytest.mark.slow
def test_gait_statistics_bounded(plans) -> None:
    plan = plans[True]
    st = plan.stats
    print("bounded:", {k: v for k, v in st.items()}, "wall", plan.wall_s)
    b = SPEC.bounds
    exact = [o for o in plan.optima if o.exact]
    assert exact, "no exact bounded gait"
    for o in exact:
        assert o.cost < 1e-10
        assert np.all(np.abs(o.qc_minus[:2]) <= b.v_max + 1e-7)
        assert np.all(np.abs(o.qc_minus[2:4]) <= b.rate_max + 1e-7)
        assert abs(o.qc_minus[4]) <= b.ldot_max + 1e-7
        assert all(np.all(np.abs(v) <= b.impulse_max + 1e-6) for v in o.impulses.values())
        # (32): the gait rolls speed * T per step
        assert (PHI @ o.x0)[0] - o.x0[0] == pytest.approx(0.1, abs=1e-8)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=False,
    reason="measured -0.41 to -0.78 (seed 0, 100 starts): the bounded exact optima (14-15 "
    "starts) sit on only 2-3 distinct minima, so the correlation ranks 2-3 gaits, and the "
    "lowest-energy one is not the one with the smallest |theta0 + theta1|",
)
def test_gait_bounded_energy_ordering_paper_claim(plans) -> None:
    assert plans[True].stats["spearman_abs_theta01_energy"] > 0.5  # as the paper claims


def test_infeasible_speed_gives_a_message_not_an_exception() -> None:
    plan = plan_gait(P, 20.0, 0.5, 4, 0, 1, True, SPEC)
    assert plan.best is None and plan.fraction_exact == 0.0
    assert all(not o.exact for o in plan.optima)
    assert "no exact cyclic gait" in plan.message
    res = walk_linear(P, P, plan, K, 5, spec=SPEC)
    assert res.status == "no_gait"


# --- reset -----------------------------------------------------------------------------------


def test_ik_jacobian_matches_finite_differences_and_ik_converges() -> None:
    theta = np.array([-0.1, 0.05, 0.2, 0.03])
    J = com_jacobian(P, theta)
    h = 1e-7
    J_fd = np.array(
        [
            (dyn.com_position(P, theta + h * e) - dyn.com_position(P, theta - h * e)) / (2 * h)
            for e in np.eye(4)
        ]
    ).T
    np.testing.assert_allclose(J, J_fd, atol=1e-7)
    target = dyn.com_position(P, theta) + np.array([0.01, -0.005])
    th, _, ok = inverse_kinematics(P, target, theta)
    assert ok and np.linalg.norm(dyn.com_position(P, th) - target) < 1e-10


@pytest.mark.parametrize("bounded", [False, True])
def test_reset_on_the_plan_returns_the_plan(plans, bounded) -> None:
    plan = plans[bounded]
    x0 = plan.best.x0
    r = swing_reset(P, PHI @ x0, 0.5, plan, K, SPEC, x_step_start=x0)
    assert r.status.startswith("ok")
    np.testing.assert_allclose(r.predicted_x_plus, x0, atol=1e-5)
    # mid-step call: predicts the end of the step itself
    x_mid = closed_loop_transition(LM.A, LM.B, K, 0.2) @ x0
    r2 = swing_reset(P, x_mid, 0.2, plan, K, SPEC)
    np.testing.assert_allclose(r2.predicted_x_plus, x0, atol=1e-4)  # Phi(-t) start estimate


# --- linear walking --------------------------------------------------------------------------


@pytest.mark.parametrize("bounded", [False, True])
def test_hundred_linear_steps_roll_point_one_rad(plans, bounded) -> None:
    res = walk_linear(P, P, plans[bounded], K, 100, spec=SPEC)
    assert res.status == OK
    rolls = np.array([s.roll for s in res.steps])
    assert len(rolls) == 100
    assert np.max(np.abs(rolls - 0.1)) < 1e-3
    assert res.summary["mean_speed"] == pytest.approx(0.2, abs=1e-3)


def test_walk_is_bit_reproducible(plans) -> None:
    pa = load_params({"m2": 70.0, "I2": 15.0})
    a = walk_linear(pa, P, plans[False], K, 5, 0.2, 7, True, spec=SPEC)
    b = walk_linear(pa, P, plans[False], K, 5, 0.2, 7, True, spec=SPEC)
    assert [s.roll for s in a.steps] == [s.roll for s in b.steps]


@pytest.mark.slow
def test_case_a_paper_literal_with_reset(plans) -> None:
    """m2 = 70, I2 = 15, sigma 0.2 N m, Section V (k_p = k_s = 0.2), unbounded plan."""
    pa = load_params({"m2": 70.0, "I2": 15.0})
    res = walk_linear(pa, P, plans[False], K, 100, 0.2, 0, True, spec=SPEC)
    print(
        "case (a) unbounded reset:",
        res.status,
        res.summary["mean_speed"],
        res.summary["theta1_min"],
        res.summary["theta1_max"],
    )
    assert res.status == OK and len(res.steps) == 100
    assert all(s.contact_on_sole for s in res.steps)
    assert res.summary["mean_speed"] == pytest.approx(0.2, rel=0.02)


# --- CLI -------------------------------------------------------------------------------------


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ballwalk_sim.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        # bare environment, no cache; PYTHONPATH kept so a checkout under test runs its own code
        env={
            "BALLWALK_CACHE": "off",
            "PATH": "/usr/bin:/bin",
            "PYTHONPATH": os.environ.get("PYTHONPATH", ""),
        },
    )


def test_cli_plan_and_linear_rollout_json(tmp_path) -> None:
    out = _cli("plan", "ball-walker", "--starts", "6", "--json", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    for key in ("optima", "fraction_exact", "best"):
        assert key in d
    assert "wall_s" not in d and (tmp_path / "timing.json").is_file()  # timings kept apart
    o = d["optima"][0]
    assert len(o["x0"]) == 8 and len(o["qc_minus"]) == 5
    assert {"cost", "energy", "exact"} <= set(o)
    assert (tmp_path / "fig4_cost.png").is_file() and (tmp_path / "fig5_energy.png").is_file()
    out = _cli("rollout", "ball-walker", "--linear", "--steps", "3", "--starts", "6", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["status"] in ("ok", "no_gait") and "mean_speed" in d
    if d["status"] == "ok":
        s = d["steps"][0]
        assert len(s["x0"]) == 8 and {"roll", "theta1_min", "theta1_max"} <= set(s)
    bad = _cli("rollout", "ball-walker", "--linear", "--speed", "-1")
    assert bad.returncode == 2 and "speed" in bad.stderr
