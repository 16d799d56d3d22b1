"""Ball walker: the swing leg's mass in the controller's single-support model
(``--swing-mass lumped``, ``params.with_swing_mass``) against the MJCF and MuJoCo.

The paper's single-support model has a massless swing leg; the contact swing mode's MuJoCo
walker has the real one (the MJCF's foot, 4 kg). With the option the swing leg is rigid with
the lump, its CoM d_swing below the hip along the stance leg (the servo's hip pose qpos0).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballwalk_sim import plant
from ballwalk_sim.analysis.ball_walker_model_check import (
    SINGLE_STEP_X0,
    linear_model_from_mujoco,
    single_step_comparison,
)
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker import dynamics as dyn
from ballwalk_sim.theory.ball_walker.contact_forces import contact_forces, static_forces
from ballwalk_sim.theory.ball_walker.nonlinear_flow import rhs_batch
from ballwalk_sim.theory.ball_walker.params import (
    MODEL,
    PARAMETERS,
    BallWalkerParams,
    with_swing_mass,
)

PLANT = plant.load_plant(MODEL, PARAMETERS, None)
P0 = BallWalkerParams.from_model(PLANT.model)
P = with_swing_mass(P0, PLANT.model, "lumped")


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_swing_leg_is_read_from_the_model() -> None:
    """The MJCF's swing leg is one foot body (CoM at the ankle, L0 below the hip): m1, I1, L0
    of the parameter table; a plant override of m1 moves it; "none" is the paper's model."""
    assert (P.m_swing, P.d_swing) == pytest.approx((P0.m1, P0.L0), rel=1e-12)
    assert P.I_swing == pytest.approx(P0.I1, rel=1e-9)
    q = plant.load_plant(MODEL, PARAMETERS, {"m1": 1.0, "L0": 0.9})
    pq = with_swing_mass(BallWalkerParams.from_model(q.model), q.model, "lumped")
    assert (pq.m_swing, pq.d_swing) == pytest.approx((1.0, 0.9), rel=1e-12)
    assert with_swing_mass(P0, PLANT.model, "none") is P0
    assert P0.key() == dataclasses.replace(P, m_swing=0.0, I_swing=0.0, d_swing=0.0).key()
    assert P.key() != P0.key()  # another plan cache entry
    with pytest.raises(BallwalkError, match="swing mass model"):
        with_swing_mass(P0, PLANT.model, "path")


def test_option_needs_the_contact_swing() -> None:
    base = {"speed": 0.1, "step_time": 0.6}
    with pytest.raises(BallwalkError, match="needs --swing contact"):
        BallWalkerOptions.from_scenario(
            Scenario("ball-walker", options={**base, "swing_mass": "lumped"})
        )
    with pytest.raises(BallwalkError, match="--swing-mass must be"):
        BallWalkerOptions.from_scenario(
            Scenario("ball-walker", options={**base, "swing": "contact", "swing_mass": "x"})
        )
    o = BallWalkerOptions.from_scenario(
        Scenario("ball-walker", options={**base, "swing": "contact", "swing_mass": "lumped"})
    )
    assert o.swing_mass == "lumped"
    assert BallWalkerOptions.from_scenario(Scenario("ball-walker")).swing_mass == "none"


def test_lumped_linear_model_is_the_nonlinear_models_linearization() -> None:
    """Closed-form M, G with the swing leg = the nonlinear model's mass matrix at 0 and the
    finite-difference Hessian of its potential; A, B = its finite-difference linearization
    (rel. 1e-6, as for the paper's model); and the swing leg changes them."""
    lm = dyn.linear_model(P)
    assert _rel(dyn.mass_matrix(P, np.zeros(4)), lm.M) < 1e-12
    assert _rel(dyn.stiffness_fd(P), lm.G) < 1e-6
    A, B = dyn.linearize_nonlinear(P)
    assert _rel(A, lm.A) < 1e-6 and _rel(B, lm.B) < 1e-6
    # the swing foot at the stance ankle (d_swing = L0): M1 += 4 m r0^2 + I, M44 += m,
    # G1 += m g r0 (an ankle mass that also slides with l and turns with b)
    dM = lm.M - dyn.linear_model(P0).M
    assert dM[0, 0] == pytest.approx(4 * P.m_swing * P.r0**2 + P.I_swing, rel=1e-12)
    assert dM[3, 3] == pytest.approx(P.m_swing, rel=1e-12)
    dG = lm.G - dyn.linear_model(P0).G
    assert dG[1, 1] == pytest.approx(P.m_swing * P.g * P.r0, rel=1e-12)


def test_batched_model_and_contact_forces_carry_the_swing_leg() -> None:
    """The batched flow's rhs = ``nonlinear_rhs`` (two implementations) with the swing leg;
    at rest the sole carries the whole walker above the cylinder, (m1 + m2 + m_swing) g."""
    x = np.array([0.05, -0.1, 0.1, 0.02, 0.3, -0.2, 0.5, 0.1])
    u = np.array([3.0, 20.0])
    np.testing.assert_allclose(rhs_batch(P, x, u), dyn.nonlinear_rhs(P, x, u), atol=1e-8)
    f = contact_forces(P, np.zeros(8), np.zeros(2))
    np.testing.assert_allclose(f, static_forces(P), atol=1e-9)
    assert f[0] == pytest.approx((P.m1 + P.m2 + P.m_swing) * P.g, rel=1e-12)


def test_mujoco_contact_model_reproduces_the_lumped_M_and_G() -> None:
    """MuJoCo's mass matrix and gravity Hessian of the contact-mode model (real 4 kg swing
    leg at its hip pose qpos0), pulled back to (theta0, theta1, theta2, l), are the lumped
    model's M and G (rel. 1e-6); the paper's massless-swing M, G miss them by > 1 %
    (measured 1.5 % and 2.5 %)."""
    M, G = linear_model_from_mujoco(PLANT, swing="contact")
    lm, lm0 = dyn.linear_model(P), dyn.linear_model(P0)
    assert _rel(M, lm.M) < 1e-6
    assert _rel(G, lm.G) < 1e-6
    assert _rel(M, lm0.M) > 0.01 and _rel(G, lm0.G) > 0.01


@pytest.mark.slow
def test_mujoco_single_support_step_with_the_real_swing_leg() -> None:
    """One LQR step (T 0.5 s) in the contact-mode model, the real swing leg servoed at its
    hip pose, against the lumped rigid nonlinear model: within 1e-3 rad / m (measured 2.7e-4,
    the massless-swing model tested the same way: 1.9e-4); the paper's massless-swing model
    under the same K misses by over 3x more (measured 1.8e-2)."""
    one = single_step_comparison(PLANT, SINGLE_STEP_X0, swing="contact")
    print(
        f"MuJoCo - lumped nonlinear: {one['err_nonlinear']:.2e}; massless: "
        f"{one['err_nonlinear_massless']:.2e}; servo hold error {one['swing_hold_error']:.1e}"
    )
    assert one["err_nonlinear"] < 1e-3
    assert one["err_nonlinear_massless"] > 3.0 * one["err_nonlinear"]
    assert one["swing_hold_error"] < 1e-3
    assert abs(one["slip_floor"]) < 1e-5


@pytest.mark.slow
def test_lumped_swing_mass_at_the_contact_point_walks_step_0_then_falls_as_its_model_says():
    """Measured negative result (``--swing-mass lumped`` at ``CONTACT_POINT``: long-sole,
    0.1 rad/s, T 0.6 s, nominal, reset on, paper impact map; a fresh 30-start plan ~1 min).

    Step 0 rolls at the plan's speed (measured 1.018 of it; main's massless-swing model: 0.78)
    and x+ lands 0.166 off x0* (massless: 1.16), but the stance foot leaves the cylinder early
    in step 1. The cause is in the plan, not in the model: MuJoCo follows the lumped rigid
    model (tests above), and the lumped model itself, run from MuJoCo's x+, all but unloads
    the stance foot (normal force down to 10 N, under the plan's 100 N margin; from x+ rounded
    to 3 digits it goes to -91 N: the step is that sensitive). The plan is
    realizable only on its linear trajectory (the linear plan's check): the nonlinear step from
    x0* rocks the foot at up to 15 rad/s (linear: 5.7) and its normal force falls to 77 N.
    Step 0's x+ miss comes from the swing foot's motion along its path, which the lumped model
    holds under the hip."""
    from ballwalk_sim.analysis.ball_walker_validation import CASES, CONTACT_POINT, point_scenario
    from ballwalk_sim.sim.ball_walker_setup import mujoco_rollout, setup_for
    from ballwalk_sim.sim.result import FALL
    from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow

    setup = setup_for(point_scenario(CONTACT_POINT, CASES[0], True, 3, swing_mass="lumped"))
    th = setup.theory
    res = mujoco_rollout(setup)
    assert res.summary["swing_mass"] == "lumped"
    assert res.status == FALL and len(res.steps) == 1
    assert "stance foot left the cylinder" in res.message
    step0 = res.to_json()["steps"][0]
    assert step0["roll"] / step0["duration"] == pytest.approx(CONTACT_POINT.speed, rel=0.03)
    assert step0["x_plus_error"] < 0.25

    def min_normal_force(x: np.ndarray) -> float:
        traj = step_flow(th.p_nom, th.K, x, th.step_time, th.period, deriv=False).traj[:, 0]
        return float(contact_forces(th.p_nom, traj, -(traj @ th.K.T))[:, 0].min())

    margin = th.cspec.gait.normal_force_min
    assert min_normal_force(np.asarray(step0["x_plus"])) < 0.2 * margin
    assert min_normal_force(th.x0) < margin
    # what the lumped model leaves out: the swing foot's motion along its path. Held at its
    # hip pose, the same step from x0* ends within 1.1e-3 of the model (rates included); on its
    # path, MuJoCo's pre-impact state misses the model at the touchdown time by 0.38 rad/s
    held = single_step_comparison(setup.plant, th.x0, th.step_time, swing="contact")
    assert np.max(np.abs(held["x_mujoco"] - held["x_nonlinear"])) < 3e-3
    t_touch = round(step0["time"] / th.period) * th.period
    x_model = step_flow(th.p_nom, th.K, th.x0, t_touch, th.period, deriv=False).xf
    assert np.max(np.abs(np.asarray(step0["x_minus"]) - x_model)) > 0.1
    assert setup.theory.plan.stats["realizability"]["min_normal_force_sole"] > 500.0
