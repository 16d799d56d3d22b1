"""The Section V reset identified on MuJoCo's contact step (``--reset-model mujoco`` and its
fallback ``mujoco-deadbeat``; issue: real MuJoCo impacts), on the long-sole variant's MuJoCo
orbit: the contact step map's fixed point x* with the bounded linear plan (0.1 rad/s, T 0.6 s)
held, walked as the plan (x*, qc-) at its own speed 0.057 rad/s (``development_orbit``;
scripts/contact_mujoco_reset.py prints every number).

Asserted as measured:
- the identified x- = c + A x_start and x+ = x+* + J dx + G dqc- predict a held-out MuJoCo step
  (perturbed start and qc-) far better than the rigid models (Phi(T) / the rigid nonlinear step,
  then the collision model);
- the fallback (step-to-step LQR on the identified Poincare map) holds the nominal gait with
  x+ within 0.03 of x0 (reset off: 0.17), and 100 steps in cases (a) and (b), though on an
  orbit of its own there (model error: x+ 1.5 / 4.1 off x0, 1.25 / 1.42 of the orbit's speed);
- with the fallback on, the MuJoCo step map's fixed point lies within 0.03 of x0, its spectral
  radius 0.42 (reset off 0.36, the identified model's closed loop 0.37);
- Section V on the identified step falls (nominal: step 4; (a), (b): step 1): its speed
  constraint (36) pins the next step's roll through qc-, whose lever on that roll is
  ~0.006 rad per rad/s, so qc- leaves the range where the linearized step holds.
"""

from __future__ import annotations

import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_mujoco_reset import (
    ORBIT_POINT,
    RESETS,
    Orbit,
    orbit_cases,
    setup_on_orbit,
)
from ballwalk_sim.analysis.ball_walker_validation import CASES, point_scenario
from ballwalk_sim.analysis.floquet_ball_walker_reset import reset_floquet
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker_mujoco_reset import NominalContactStep
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import mujoco_rollout, nominal_plant
from ballwalk_sim.sim.ball_walker_step_map import ContactStepMap
from ballwalk_sim.sim.result import FALL, OK
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow
from ballwalk_sim.theory.ball_walker.reset_identified import SERVO_QC

# the orbit (``development_orbit``: Newton on the step map, residual 1.4e-8), 6 digits
ORBIT = Orbit(
    np.array([-0.167605, 0.141257, 0.141657, 0.001581, 0.069459, 1.156804, -1.271572, -0.101347]),
    np.array([-0.109754, -0.567052, 5.243917, -5.129629, 0.582444]),
    0.057,
    1.4e-8,
    "MuJoCo fixed point (plan long-sole, 0.1 rad/s, T 0.6 s held)",
)
# a held-out start and swing velocity (rad, m, rad/s, m/s): not on the identification's stencil
DX = np.array([0.0015, -0.002, 0.002, 0.0005, 0.01, -0.025, 0.025, 0.005])
DQC = np.array([0.0, 0.0, 0.1, -0.08, 0.03])


def orbit_setup(reset_model: str, steps: int, reset: bool = True, case=CASES[0]):
    sc = point_scenario(ORBIT_POINT, case, reset, steps, reset_model=reset_model)
    return setup_on_orbit(sc, ORBIT)


@pytest.fixture(scope="module")
def identified():
    return orbit_setup("mujoco", 1)


def test_identified_step_predicts_a_held_out_mujoco_step_better_than_the_rigid_models(
    identified,
):
    su = identified
    th, st = su.theory, su.theory.identified
    x, qc = ORBIT.x0 + DX, ORBIT.qc + DQC
    ns = NominalContactStep(nominal_plant(su.scenario), th, su.options)
    mj = ns.step(x, st.c, st.A, qc)  # the run's servo target: the identified prediction
    assert mj is not None
    # (i) the stance state at touchdown
    err_id = np.max(np.abs(mj.x_minus - st.end_state(x)))
    err_lin = np.max(np.abs(mj.x_minus - th.phi_T @ x))
    err_nl = np.max(np.abs(mj.x_minus - step_flow(th.p_nom, th.K, x, 0.6, th.period).xf))
    # measured: identified 0.0091, Phi(T) 0.082, rigid nonlinear 0.070 (max over x-)
    assert err_id < 0.015 and min(err_lin, err_nl) > 0.05, (err_id, err_lin, err_nl)
    # (ii) the post-impact state (the next step's start)
    sm = ContactStepMap(ORBIT.x0, {}, ORBIT.speed, 0.6, variant="long-sole")
    errp_id = np.max(np.abs(mj.x_plus - st.post_impact(x, qc)))
    errp_rigid = {
        m: np.max(np.abs(mj.x_plus - sm.model_step(ORBIT.x0, qc, x, m)))
        for m in ("linear", "nonlinear")
    }
    # measured: identified 0.118; rigid linear 0.98, nonlinear 0.95 (max over x+, rad/s)
    assert errp_id < 0.2 and min(errp_rigid.values()) > 0.7, (errp_id, errp_rigid)
    # only the servo's qc- entries move MuJoCo's step
    others = [k for k in range(5) if k not in SERVO_QC]
    assert np.all(st.G[:, others] == 0.0) and np.all(np.abs(st.G[:, SERVO_QC]).max(0) > 0.1)


def test_identified_reset_needs_the_contact_swing():
    sc = Scenario("ball-walker", options={"reset_model": "mujoco", "swing": "kinematic"})
    with pytest.raises(BallwalkError, match="needs --swing contact"):
        BallWalkerOptions.from_scenario(sc)


@pytest.mark.slow
def test_the_deadbeat_fallback_holds_the_nominal_gait_and_section_v_falls():
    steps = 30
    db = mujoco_rollout(orbit_setup("mujoco-deadbeat", steps))
    off = mujoco_rollout(orbit_setup("mujoco", steps, reset=False))
    sv = mujoco_rollout(orbit_setup("mujoco", steps))
    assert db.status == OK and db.summary["steps_completed"] == steps, db.message
    assert off.status == OK and off.summary["steps_completed"] == steps, off.message
    # measured over 100 steps: max |x+ - x0| 0.0205 (deadbeat), 0.181 (reset off)
    assert db.summary["post_impact_error_max"] < 0.03
    assert off.summary["post_impact_error_max"] > 0.15
    assert abs(db.summary["mean_speed"] / ORBIT.speed - 1.0) < 0.02  # measured 1.012
    # Section V on the identified step: the contact point runs off the sole in step 4
    assert sv.status == FALL and sv.summary["steps_completed"] < 10, sv.message


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES[1:], ids=lambda c: c.name)
def test_cases_with_the_identified_resets(case):
    resets = tuple(r for r in RESETS if r[0] in ("mujoco", "mujoco-deadbeat"))
    rows = {r["reset"]: r for r in orbit_cases(ORBIT, cases=(case,), resets=resets)}
    db, sv = rows["mujoco-deadbeat"]["mujoco"], rows["mujoco"]["mujoco"]
    # the fallback walks 100 steps (measured), on an orbit of its own: the model error moves
    # the plant's gait (x+ median 1.53 / 4.10 off x0, speed 1.25 / 1.42 of the orbit's)
    assert db["status"] == OK and db["steps_completed"] == 100, db["message"]
    assert db["post_impact_error_median"] > 1.0
    assert db["mean_speed"] > 1.2 * ORBIT.speed
    # Section V on the identified step falls in step 1 (stance foot left the cylinder)
    assert sv["status"] == FALL and sv["steps_completed"] <= 1, sv["message"]


@pytest.mark.slow
def test_floquet_multipliers_with_the_deadbeat_reset_on():
    res = reset_floquet("mujoco-deadbeat", orbit=ORBIT)
    on, off = res.spectral_radius, res.extra["reset_off"]["spectral_radius"]
    half = float(np.max(np.abs(res.extra["multipliers_half_delta"])))
    half_off = float(np.max(np.abs(res.extra["reset_off"]["multipliers_half_delta"])))
    pred = res.extra["prediction"]["spectral_radius"]
    # measured: x <- F(x) converges to 2.5e-7 in 12 steps, the fixed point within 0.022 of x0
    # (reset off: 0.17); reset on 0.420 (half step 0.416), reset off 0.357 (0.351), the
    # identified model's closed loop 0.371: the feedback moves the fixed point onto the plan
    # but does not speed the contraction (its lever is on the rates; the slowest mode is not)
    assert res.residual < 1e-5
    assert np.max(np.abs(res.fixed_point - ORBIT.x0)) < 0.03
    assert abs(half - on) < 0.02 and abs(half_off - off) < 0.02, (on, half, off, half_off)
    assert 0.38 < on < 0.46 and 0.32 < off < 0.40, (on, off)
    assert abs(pred - off) < 0.05
