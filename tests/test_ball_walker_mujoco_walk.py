"""Ball walker walking in MuJoCo: kinematic and contact swing, statuses, reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballwalk_sim.analysis.ball_walker_model_check import impact_check
from ballwalk_sim.analysis.ball_walker_validation import CASES, case_scenario
from ballwalk_sim.control.ball_walker import Actuation, Layout, SwingServo
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker import SLIP_TOL
from ballwalk_sim.sim.ball_walker_mjcf import build_models
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import (
    linear_prediction,
    plant_for,
    run_mujoco,
    setup_for,
)
from ballwalk_sim.sim.result import FALL, NO_GAIT, OK
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.dynamics import nonlinear_rhs

NOMINAL = CASES[0]
POST_IMPACT_BOUND = 0.1  # max |x+ - x0*| over 100 steps (rad, m, rad/s, m/s), measured 0.064


@pytest.fixture(scope="module")
def kinematic_nominal():
    """100 steps, kinematic swing, paper-literal (unbounded) plan, Section V on, with the
    reset's speed correction (the linear prediction's per-step roll bias)."""
    sc = case_scenario(NOMINAL, "kinematic", True, 100, bounded=False, speed_correction=True)
    return run_mujoco(sc)


@pytest.mark.slow
def test_kinematic_nominal_walks_100_steps_at_plan_speed(kinematic_nominal):
    r = kinematic_nominal
    s = r.summary
    print(
        f"mean speed {s['mean_speed']:.6f} rad/s, post-impact error max "
        f"{s['post_impact_error_max']:.4f}, theta1 [{s['theta1_min']:.4f}, "
        f"{s['theta1_max']:.4f}], slip max {s['slip_max_m']:.2e} m"
    )
    assert r.status == OK, r.message
    assert s["steps_completed"] == 100
    assert abs(s["mean_speed"] - 0.2) / 0.2 < 0.01
    assert s["post_impact_error_max"] < POST_IMPACT_BOUND
    assert s["contact_on_sole"]
    assert s["slip_max_m"] < SLIP_TOL
    # the JSON shape of the linear rollout plus sim, swing and per-step slip / contact_on_sole
    j = r.to_json()
    assert j["sim"] == "mujoco" and j["swing"] == "kinematic"
    assert {"roll", "x0", "theta1_min", "theta1_max", "slip", "contact_on_sole"} <= set(
        j["steps"][0]
    )


@pytest.mark.slow
def test_kinematic_nominal_roll_per_step_is_the_plan(kinematic_nominal):
    """Roll per step 0.1 rad (0.2 rad/s x 0.5 s) within 1% on every step after the first few
    (the speed correction averages the bias of the previous steps)."""
    rolls = np.array([s.roll for s in kinematic_nominal.steps])
    assert np.all(np.abs(rolls[5:] - 0.1) < 1e-3)


def _nonlinear_theta1_range(p, K, x0, T=0.5, period=1e-3):
    x, lo, hi = np.array(x0, float), np.inf, -np.inf
    for _ in range(round(T / period)):
        u = -K @ x
        x = solve_ivp(
            lambda t, y, u=u: nonlinear_rhs(p, y, u), (0, period), x, rtol=1e-8, atol=1e-10
        ).y[:, -1]
        lo, hi = min(lo, x[1]), max(hi, x[1])
    return lo, hi


@pytest.mark.slow
def test_bounded_plan_rolls_off_the_toe_in_mujoco_and_in_the_rigid_model():
    """The bounded plan of (33) as written (--no-realizability) keeps theta1 on the sole in
    the linear model, but MuJoCo and the rigid nonlinear model (independently) roll the foot
    off the toe in step 0; its step also needs the cylinder to pull on the stance foot."""
    sc = case_scenario(NOMINAL, "kinematic", True, 3, realizable=False)
    r = run_mujoco(sc)
    lin = linear_prediction(sc)
    th = setup_for(sc).theory
    _, hi = _nonlinear_theta1_range(th.p_nom, th.K, th.x0)
    toe = th.p_nom.l_toe / th.p_nom.r0
    print(
        f"linear theta1 max {lin.summary['theta1_max']:.3f}; rigid nonlinear {hi:.3f}; "
        f"toe {toe:.3f}; MuJoCo: {r.status} {r.message}"
    )
    assert not th.cspec.gait.realizable
    assert lin.summary["theta1_max"] <= toe
    assert hi > toe
    assert r.status == FALL and "off the sole" in r.message
    assert len(r.steps) == 0
    # measured: the stance normal force along its step is -218 N at t = 0
    assert th.plan.stats["realizability"]["min_normal_force_sole"] < 0.0


@pytest.mark.slow
def test_paper_walker_contact_mode_has_no_realizable_bounded_gait_and_falls_off_the_toe():
    """The finding for the paper's walker in the contact swing mode (a real swing foot needs
    the bounded-qc- plan): with the realizability constraints (default for MuJoCo) no bounded
    exact gait exists at 0.2 rad/s, T = 0.5 s (measured: 0 of 100 starts), so the run is
    NO_GAIT; the bounded plan of (33) as written, walked anyway, falls in step 0 off the toe
    (measured: t = 0.100 s, r0 theta1 = 0.407 m, toe at 0.15 m; 0.096 s, 0.374 m before the
    contact swing's located-touchdown exchange), as the rigid nonlinear model predicts."""
    r = run_mujoco(case_scenario(NOMINAL, "contact", True, 3))
    print(f"realizable: {r.status} {r.message}")
    assert r.status == NO_GAIT and "no exact cyclic gait" in r.message
    r = run_mujoco(case_scenario(NOMINAL, "contact", True, 3, realizable=False))
    print(f"as written: {r.status} {r.message}; theta1 max {r.summary['theta1_max']}")
    assert r.status == FALL and "off the sole" in r.message
    assert len(r.steps) == 0
    toe = 0.15 / 0.5
    assert r.summary["theta1_max"] > toe


@pytest.mark.slow
@pytest.mark.xfail(
    strict=False,
    reason=(
        "measured: NO_GAIT. With the realizability constraints (the MuJoCo default) the "
        "bounded linear plan has no exact gait (0 of 100 starts), so there is nothing to "
        "continue. Without them (--no-realizability) plan_model = nonlinear finds none either: "
        "continuing the bounded linear optima onto the rigid nonlinear model (blend linear -> "
        "nonlinear), the exact family ends at 6-12% of the blend (paper box), at 69-75% with "
        "the x0 box widened (theta1 to the sole, rates +-6 rad/s) where both sole limits are "
        "active. An on-sole non-exact point (E = 1.9e-4, theta1 max 0.29 on the nonlinear "
        "model) walked anyway (contact, reset off) rolls off the toe in MuJoCo at t = 0.106 s "
        "(theta1 max 0.302; toe 0.30): ~0.01 rad of swing-leg/soft-contact error on top"
    ),
)
def test_contact_nonlinear_plan_walks_100_steps():
    """The issue's contact-mode target with the plan cyclic on the nonlinear model."""
    r = run_mujoco(case_scenario(NOMINAL, "contact", True, 100, plan_model="nonlinear"))
    assert r.summary["plan_model"] == "nonlinear"
    assert r.status == OK, r.message
    assert abs(r.summary["mean_speed"] - 0.2) / 0.2 < 0.02


def test_linear_plan_model_predicts_with_phi_T():
    """The default plan model is the paper's: the stance end state is Phi(T) x."""
    sc = case_scenario(NOMINAL, "kinematic", True, 1, bounded=False)
    setup = setup_for(sc)
    assert setup.options.plan_model == "linear"
    th = setup.theory
    x = np.linspace(-0.1, 0.1, 8)
    assert np.array_equal(th.end_state(x), th.phi_T @ x)


@pytest.mark.slow
def test_noise_runs_are_bit_reproducible():
    a = case_scenario(CASES[1], "kinematic", True, 2, seed=3, bounded=False)
    r1, r2 = run_mujoco(a), run_mujoco(a)
    assert r1.status == r2.status
    assert [s.roll for s in r1.steps] == [s.roll for s in r2.steps]
    r3 = run_mujoco(a.with_(seed=4))
    assert [s.roll for s in r3.steps] != [s.roll for s in r1.steps]


def test_swing_servo_reference_meets_its_end_conditions():
    """The servo's joint references start at the lift-off state and reach the touchdown pose
    and rates at t1 (the lift bump has zero height and rate at both ends); hip and ankle have
    zero end accelerations (the quintic), and the reference's rates are its time derivative."""
    model = build_models(plant_for(Scenario("ball-walker")), "contact")[0]
    lay, act = Layout.from_model(model), Actuation.from_model(model)
    servo = SwingServo(lay, act, m1=4.0, I1=0.05, L0=0.8)
    q0, qd0 = np.array([0.3, 0.01, -0.1]), np.array([-0.5, 0.2, 1.0])
    q1, qd1 = np.array([-0.2, -0.02, 0.15]), np.array([1.5, -0.3, -2.0])
    t0, t1 = 0.2, 0.7
    servo.plan(1, t0, q0, qd0, t1, q1, qd1)
    for t, q, qd in ((t0, q0, qd0), (t1, q1, qd1)):
        r, rd, rdd = servo.reference(t)
        np.testing.assert_allclose(r, q, atol=1e-12)
        np.testing.assert_allclose(rd, qd, atol=1e-11)
        np.testing.assert_allclose(rdd[[0, 2]], 0.0, atol=1e-9)
    h, t = 1e-6, 0.43
    (qa, qda, _), (qb, qdb, _) = servo.reference(t - h), servo.reference(t + h)
    np.testing.assert_allclose((qb - qa) / (2 * h), servo.reference(t)[1], rtol=1e-6)
    np.testing.assert_allclose((qdb - qda) / (2 * h), servo.reference(t)[2], rtol=1e-5)


@pytest.mark.parametrize(
    ("options", "steps", "match"),
    [
        ({"swing": "flying"}, 5, "--swing"),
        ({"step_time": -1.0}, 5, "step time"),
        ({"plan_model": "quadratic"}, 5, "--plan-model"),
        ({"reset_model": "cubic"}, 5, "--reset-model"),
        ({"sole_margin": -0.1}, 5, "--sole-margin"),
        ({"plan_box": "huge"}, 5, "--plan-box"),
        ({"plan_rate_box": -3.0}, 5, "plan rate box"),
        ({}, 0, "--steps"),
    ],
)
def test_bad_input_is_a_one_line_error(options, steps, match):
    with pytest.raises(BallwalkError, match=match):
        BallWalkerOptions.from_scenario(Scenario("ball-walker", steps=steps, options=options))


def test_contact_mode_refuses_the_unbounded_plan():
    sc = case_scenario(NOMINAL, "contact", True, 1, bounded=False)
    with pytest.raises(BallwalkError, match="bounded"):
        run_mujoco(sc)


@pytest.mark.slow
def test_real_mujoco_impact_against_the_collision_model():
    """Contact swing: a servoed 4 kg swing leg lands near T with the planned (bounded)
    velocity; MuJoCo's post-impact configuration and cylinder rate match solve_impact applied
    to the measured pre-impact state and swing velocity. (The foot-rocking mode, 80 rad/s, is
    excited by the soft, finite-duration impact, so theta1dot and theta2dot are reported.)"""
    r = impact_check()
    xp, xm = r["x_plus_collision"], r["x_plus_mujoco"]
    print(
        f"touchdown {r['t_touchdown']:.4f} s; x+ MuJoCo {np.round(xm, 4)}; "
        f"collision model {np.round(xp, 4)}; rejoin impulse {r['rejoin_impulse']:.3f} N m s"
    )
    assert abs(r["t_touchdown"] - 0.5) < 0.02
    np.testing.assert_allclose(r["qc_minus_measured"], r["qc_minus_planned"], atol=0.1)
    assert np.max(np.abs(xm[:4] - xp[:4])) < 0.01
    assert abs(xm[4] - xp[4]) < 0.2 * abs(xp[4])
    # the lump mass's angular rate follows the leg: b-dot = theta0dot + theta1dot + theta2dot
    assert abs(np.sum(xm[4:7]) - np.sum(xp[4:7])) < 0.05
