"""The contact swing on the long-sole variant with a realizable plan cyclic on the rigid
nonlinear model (issue: ball walker with real MuJoCo impacts). Targets as the issue states them;
where not reached they are xfail with the measured value and cause."""

from __future__ import annotations

import pytest

from ballwalk_sim.sim.ball_walker_setup import run_mujoco
from ballwalk_sim.sim.result import OK
from ballwalk_sim.sim.scenario import Scenario

VARIANT = "long-sole"
# the nonlinear plan's options on the variant: x0 box theta1 = sole, rates +-6 rad/s (the route
# that found the exact, unconstrained long-sole gait), CoP margin 0.03 rad, realizability on
PLAN = {
    "plan_model": "nonlinear",
    "plan_box": "sole",
    "plan_rate_box": 6.0,
    "sole_margin": 0.03,
    "speed": 0.2,
    "step_time": 0.5,
    "bounded": True,
}
NO_REALIZABLE_GAIT = (
    "measured: no exact realizable gait cyclic on the nonlinear model on the long-sole variant "
    "(heel 0.15 m, toe 0.20 m) at 0.2 rad/s. The CLI's plan with these options "
    "(scripts/nonlinear_gait_map.py, compiled flow, realizability along the nonlinear step) "
    "ends at E 2.1e-6 / 1.7e-4 / 3.1e-5 for T 0.4 / 0.5 / 0.6 s (impact cone F1- active; "
    "exact gaits end at blend 0.75 / 0.56 / 0.38 of linear -> nonlinear); at T 0.5 s with "
    "200 Gauss-Newton iterations and blend steps down to 0.01: E 2.4e-6 (sole toe (31) "
    "active). Exact realizable gaits exist at 0.05 and 0.1 rad/s (T 0.4-0.6 s) and 0.15 "
    "rad/s T 0.6 s (test_ball_walker_nonlinear_variant_gait.py walks 0.1 rad/s T 0.6 s). "
    "Earlier: the exact unconstrained gait (E 1.5e-23, x0 rates -4.04/+3.97 "
    "rad/s) needs the cylinder to pull: stance normal force -2265 N at t = 0, negative for 3 "
    "ms, sole friction rows violated for 6 ms (LQR ankle torque -489 N m at x0), and it uses "
    "theta1 in [-0.290, 0.390] of the sole's [-0.3, 0.4] (margin 0.01 < 0.03 rad). Started "
    "there, (33) with realizability (N >= 100 N, |T| <= 0.8 mu N) and the 0.03 rad margin "
    "stalls at E = 1.36e-4 with N >= 386 N, sole friction 0.80 mu at t = 0 (the contact lands "
    "at theta0 + theta1 = -0.50 rad), both margined sole limits and the impact cones F0, F1 "
    "active. None of the levers moves that stall: the normal-force margin 0 N instead of 100 N "
    "(E 1.36e-4, as with 100 N), friction use 1.0 instead of 0.8 (E 1.36e-4), the sole "
    "lengthened to heel 0.20 / toe 0.25 m from the stall (E 1.36e-4, stationary); heel 0.25 / "
    "toe 0.30 m from the exact unconstrained gait ends at E = 2.33e-5 after 100 iterations "
    "with the sole no longer binding (CoP margin 0.126 rad), N >= 141 N, sole friction "
    "0.78 mu, cone F1- active, and stays there with friction use 1.0 (E 2.32e-5); from there "
    "a 2 kg swing foot (I1 0.025) ends at E 1.30e-4 (impact cones active) and T = 0.4 s at "
    "E 1.21e-3 (24 iterations, < 1 % per iteration). All of heel 0.25 / toe 0.30 m, 0 N and "
    "friction use 1.0 together: E 8.6e-5 with the realizability rows slack (N >= 87 N, sole "
    "friction 0.70 mu, CoP margin 0.161 rad) and only the impact cones F0, F1 active (both "
    "faces: an impulse-free touchdown). Wider qc- bounds (v_max 3 m/s, rate_max 30 rad/s): "
    "the same stall (E 1.36e-4, same x0). Walking those near-gaits anyway (scripts/"
    "walk_near_gait.py, 20 steps asked) ends by step 1 in every mode: contact swing with the "
    "nonlinear reset lands at t = 0.510 s, then the next reset QP is infeasible (0.514 s); "
    "with the linear reset the swing foot does not touch down by 0.750 s; Section V at the "
    "near-gait's own x0 returns x+ 5.9-6.5 rad/s off (nonlinear reset; on the exact gait: "
    "1.6e-3). So the run is NO_GAIT (not run: there is no gait to walk). The "
    "MuJoCo step map itself (test_ball_walker_step_map.py): near the 0.2 rad/s near-gait a "
    "1e-8 start change moves x+ by 5.8e-5..4.4e-3 and least squares on F(s) - s and the speed "
    "stalls at |r| 0.38; its only stable gait found (|mu| <= 0.58, 100 steps, reset off) rolls "
    "at 0.0117 rad/s; its seven touchdown levers together (Nelder-Mead) saturate at 0.047 "
    "rad/s and T 0.3-0.6 s gives 0.021-0.028 rad/s"
)


def _scenario(swing: str, steps: int = 100, **extra) -> Scenario:
    return Scenario(
        "ball-walker",
        steps=steps,
        variant=VARIANT,
        options={**PLAN, "swing": swing, "reset": True, **extra},
    )


@pytest.mark.slow
@pytest.mark.xfail(run=False, strict=True, reason=NO_REALIZABLE_GAIT)
def test_variant_kinematic_nonlinear_plan_walks_100_steps_within_1_percent():
    r = run_mujoco(_scenario("kinematic"))
    assert r.status == OK, r.message
    assert r.summary["steps_completed"] == 100
    assert abs(r.summary["mean_speed"] - 0.2) / 0.2 < 0.01


POST_IMPACT_BOUND = 0.1  # max |x+ - x0*| over the run (rad, m, rad/s, m/s)
IMPULSE_TOL = 0.2  # relative: MuJoCo's impact impulse vs the collision model on x-


# at 0.2 rad/s no plan of any model walks the contact mode; below it the plan cyclic on the
# nominal MuJoCo contact walk does (test_ball_walker_mujoco_plan.py)
NO_CONTACT_GAIT_AT_0P2 = NO_REALIZABLE_GAIT + (
    ". The plan cyclic on the nominal MuJoCo contact walk (--plan-model mujoco) walks 100 "
    "contact steps within 2 % at 0.09 and 0.0925 rad/s (T 0.6 s; 0.997-0.998 of plan, x+ max "
    "0.054 / 0.083, F1 0.028 / 0.032 off the rigid-lump map), 0.085 (T 0.5 s) and 0.068 "
    "(T 0.4 s), but its speed continuation stalls at 0.0925-0.0966 rad/s: the walk's x+ jumps "
    "(theta1dot 0.054 for a 2e-5 rad/s start change) where the new sole re-touches the "
    "cylinder after bouncing in the impact window (tests/test_ball_walker_rejoin_jump.py); "
    "the 0.0965 plan from the 0.1 rad/s seed unloads the stance foot (0 N) and falls in step 9"
)


@pytest.mark.slow
@pytest.mark.xfail(run=False, strict=True, reason=NO_CONTACT_GAIT_AT_0P2)
def test_variant_contact_mode_walks_100_steps_within_2_percent():
    import numpy as np

    r = run_mujoco(_scenario("contact", reset_model="nonlinear"))
    assert r.summary["variant"] == VARIANT and r.summary["reset_model"] == "nonlinear"
    assert r.status == OK, r.message
    assert abs(r.summary["mean_speed"] - 0.2) / 0.2 < 0.02
    assert r.summary["post_impact_error_max"] < POST_IMPACT_BOUND
    for s in r.to_json()["steps"]:
        mj, model = np.asarray(s["impulses"]["F1"]), np.asarray(s["impulses_model"]["F1"])
        assert np.linalg.norm(mj - model) <= IMPULSE_TOL * np.linalg.norm(model)
