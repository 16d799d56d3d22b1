"""The Section V reset identified on MuJoCo's contact step (``--reset-model mujoco`` and its
fallback ``mujoco-deadbeat``; issue: real MuJoCo impacts), on the long-sole variant's plan
cyclic on the nominal MuJoCo contact step (``--plan-model mujoco``, 0.09 rad/s, T 0.6 s;
scripts/contact_mujoco_reset.py prints every number).

Asserted as measured:
- the identified x- = c + A x_start and x+ = x+* + J dx + G dqc- predict a held-out MuJoCo step
  (perturbed start and qc-) far better than the rigid models (Phi(T) / the rigid nonlinear step,
  then the collision model);
- the fallback (offset-free step-to-step LQR on the identified Poincare map, in a trust region)
  holds the nominal gait closer to x0 than the reset off, and walks 100 steps in cases (a)
  and (b); in (a) with x+ back near x0 after the first impacts, in (b) not;
- Section V on the identified step falls: its speed constraint (36) pins the next step's roll
  through qc-, whose lever on that roll is small, so qc- leaves the range where the linearized
  step holds;
- with the fallback on, the MuJoCo step map's fixed point and multipliers beside the reset-off
  map's and the identified model's closed loop.
"""

from __future__ import annotations

import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_mujoco_reset import (
    MUJOCO_POINT,
    RESETS,
    point_cases,
    point_setup,
)
from ballwalk_sim.analysis.ball_walker_validation import CASES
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

# a held-out start and swing velocity (rad, m, rad/s, m/s): not on the identification's stencil
DX = np.array([0.0015, -0.002, 0.002, 0.0005, 0.01, -0.025, 0.025, 0.005])
DQC = np.array([0.0, 0.0, 0.1, -0.08, 0.03])


def setup(reset_model: str, steps: int, reset: bool = True, case=CASES[0]):
    return point_setup(MUJOCO_POINT, case, reset, steps, 0, reset_model)


def test_identified_step_predicts_a_held_out_mujoco_step_better_than_the_rigid_models():
    su = setup("mujoco", 1)
    th, st = su.theory, su.theory.identified
    x0, qc0 = th.x0, th.qc_minus
    x, qc = x0 + DX, qc0 + DQC
    mj = NominalContactStep(nominal_plant(su.scenario), th, su.options).step(x, qc)
    assert mj is not None
    # (i) the stance state at touchdown
    err_id = np.max(np.abs(mj.x_minus - st.end_state(x)))
    err_lin = np.max(np.abs(mj.x_minus - th.phi_T @ x))
    err_nl = np.max(np.abs(mj.x_minus - step_flow(th.p_nom, th.K, x, 0.6, th.period).xf))
    # measured: identified 0.011, Phi(T) 0.38, rigid nonlinear 0.40 (max over x-)
    assert err_id < 0.02 and min(err_lin, err_nl) > 0.3, (err_id, err_lin, err_nl)
    # (ii) the post-impact state (the next step's start)
    sm = ContactStepMap(x0, {}, th.plan.speed, 0.6, variant="long-sole")
    errp_id = np.max(np.abs(mj.x_plus - st.post_impact(x, qc)))
    errp_rigid = {
        m: np.max(np.abs(mj.x_plus - sm.model_step(x0, qc, x, m))) for m in ("linear", "nonlinear")
    }
    # measured: identified 0.24; Phi(T) 1.54, rigid nonlinear 1.49, then the collision model
    assert errp_id < 0.4 and min(errp_rigid.values()) > 1.2, (errp_id, errp_rigid)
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
    db = mujoco_rollout(setup("mujoco-deadbeat", steps))
    off = mujoco_rollout(setup("linear", steps, reset=False))
    sv = mujoco_rollout(setup("mujoco", steps))
    assert db.status == OK and db.summary["steps_completed"] == steps, db.message
    assert off.status == OK and off.summary["steps_completed"] == steps, off.message
    err = np.array([s.x_plus_error for s in db.steps])
    err_off = np.array([s.x_plus_error for s in off.steps])
    # measured over 100 steps: deadbeat max |x+ - x0| 0.12 (its first steps), median 0.0034;
    # reset off max 0.054, median 0.024
    assert np.median(err) < 0.01 < np.median(err_off), (np.median(err), np.median(err_off))
    assert err[10:].max() < 0.02, err
    assert abs(db.summary["mean_speed"] / 0.09 - 1.0) < 0.01  # measured 1.0005
    # Section V on the identified step: the stance foot leaves the cylinder in step 20
    assert sv.status == FALL and sv.summary["steps_completed"] < steps, sv.message


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES[1:], ids=lambda c: c.name)
def test_cases_with_the_identified_resets(case):
    resets = tuple(r for r in RESETS if r[0] in ("mujoco", "mujoco-deadbeat"))
    rows = {r["reset"]: r for r in point_cases(MUJOCO_POINT, (case,), resets)}
    db, sv = rows["mujoco-deadbeat"]["mujoco"], rows["mujoco"]["mujoco"]
    # the fallback walks 100 steps (measured); x+ median 0.11 off x0 in (a), 1.8 in (b) (the
    # first impact, before any offset estimate: 1.45 / 3.33), 1.13 / 1.28 of the plan's speed
    assert db["status"] == OK and db["steps_completed"] == 100, db["message"]
    limit = {"a": 0.2, "b": 2.5}[case.name]
    assert db["post_impact_error_median"] < limit, db
    assert db["mean_speed"] > 1.1 * 0.09, db
    # Section V on the identified step falls in step 1
    assert sv["status"] != OK and sv["steps_completed"] < 5, sv


@pytest.mark.slow
def test_floquet_multipliers_with_the_deadbeat_reset_on():
    res = reset_floquet("mujoco-deadbeat", iters=6, half_step=False)
    x = res.extra
    # measured: the one-step map with the reset on (no offset estimate in a one-step map)
    # settles on a 2-cycle (max |F(x) - x| 0.055 in theta1dot / theta2dot, |F(F(x)) - x| <
    # 1e-4), within 0.06 of x0; its F o F spectral radius 0.226 (half step 0.29), 0.48 a
    # step; reset off at the same points 0.276 (0.53 a step); the identified model 0.144
    assert x["period"] == 2
    assert max(np.max(np.abs(c)) for c in x["cycle_minus_plan_x0"]) < 0.08
    assert x["per_step_radius"] < 0.6 and x["reset_off"]["per_step_radius"] < 0.6
    assert x["prediction"]["per_step_radius"] < x["reset_off"]["per_step_radius"]
