"""The ball walker's contact swing mode at its operating points (plan speed, step time T,
variant; issue: real MuJoCo impacts): the touchdown accepts every solved reset QP, the
nonlinear model's walk as a prediction, the impulse comparison and the operating-point rows."""

from __future__ import annotations

import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_contact_points import (
    impulse_errors,
    impulse_relative_errors,
    nonlinear_prediction,
    point_summary,
    points_table,
)
from ballwalk_sim.analysis.ball_walker_validation import (
    CASES,
    CONTACT_POINT,
    IMPULSE_TOL,
    POST_IMPACT_BOUND,
    point_scenario,
)
from ballwalk_sim.sim.ball_walker_setup import mujoco_rollout, run_linear, run_mujoco, setup_for
from ballwalk_sim.sim.scenario import Scenario


def _contact(variant: str, speed: float, step_time: float, steps: int, **extra) -> Scenario:
    return Scenario(
        "ball-walker",
        steps=steps,
        variant=variant,
        options={
            "swing": "contact",
            "bounded": True,
            "starts": 30,
            "reset": True,
            "speed": speed,
            "step_time": step_time,
            **extra,
        },
    )


@pytest.mark.slow
def test_a_reset_solved_by_the_active_set_fallback_is_a_solved_reset():
    """The reset QP (41) solved by the exact active-set enumeration after proxqp gave up has
    status 'ok (active-set enumeration after proxqp failure)'; the linear walk accepted it, the
    MuJoCo touchdown ended the run on it (measured: paper walker, T 0.6 s, 0.05 rad/s, contact:
    'step 1: reset failed: ok (...)'). Now the run walks on (measured: to step 11, where the
    reset QP is infeasible)."""
    r = run_mujoco(_contact("paper", 0.05, 0.6, 3))
    assert "reset failed: ok" not in r.message
    assert r.status == "ok", r.message
    assert r.summary["steps_completed"] == 3


def test_impulse_errors_are_the_vector_miss_against_the_collision_model():
    steps = [
        {"impulses": {"F1": [0.0, 3.0]}, "impulses_model": {"F1": [4.0, 0.0]}},
        {"impulses": {"F1": [1.0, 1.0]}, "impulses_model": {"F1": [1.0, 1.0]}},
        {"impulses": {"F1": [1.0, 0.0]}, "impulses_model": {"F1": [0.0, 0.0]}},
        {"reset_status": "off"},  # no MuJoCo impact in this record
    ]
    e = impulse_errors(steps)
    np.testing.assert_allclose(e, [[5.0, 4.0], [0.0, np.sqrt(2.0)], [1.0, 0.0]])
    np.testing.assert_allclose(impulse_relative_errors(steps), [1.25, 0.0])  # 0 N s skipped


@pytest.fixture(scope="module")
def small_gait():
    """The paper's walker's bounded realizable plan at 0.01 rad/s, T 0.5 s (30 starts)."""
    return setup_for(_contact("paper", 0.01, 0.5, 2))


@pytest.mark.slow
def test_the_rigid_nonlinear_walk_approaches_the_linear_walk_on_a_small_gait(small_gait):
    """Independent methods: the rigid nonlinear model (RK4, its own accelerations) under the
    same LQR, touchdown, reset and collision model against the paper's linear model (exact
    ZOH) on a gait whose states are small (0.01 rad/s), where (1) is its linearization.
    Measured: mean speed 0.010009 vs 0.010005 rad/s (2 steps), theta1 ranges within 7e-4 rad."""
    nl = nonlinear_prediction(small_gait)
    lin = run_linear(small_gait).summary
    print(nl, lin["mean_speed"], lin["theta1_min"], lin["theta1_max"])
    assert nl["status"] == "ok" and nl["steps_completed"] == 2
    assert abs(nl["mean_speed"] - lin["mean_speed"]) < 0.01 * lin["mean_speed"]
    assert abs(nl["theta1_min"] - lin["theta1_min"]) < 2e-3
    assert abs(nl["theta1_max"] - lin["theta1_max"]) < 2e-3


@pytest.fixture(scope="module")
def contact_point():
    """The contact mode at the validation's operating point: 100 steps, nominal, reset on,
    with the linear model's walk of the same setup."""
    setup = setup_for(point_scenario(CONTACT_POINT, CASES[0], True, 100))
    return setup, mujoco_rollout(setup), run_linear(setup)


@pytest.mark.slow
def test_contact_mode_walks_100_steps_at_its_operating_point_below_the_plan_speed(contact_point):
    """The measured result at the operating point (long-sole, 0.02 rad/s, T 0.6 s): the plan
    meets the realizability constraints (stance normal force >= its margin along the step),
    MuJoCo's contact mode walks all 100 steps as the linear model does, every step's contact
    point on the sole, but rolls slower than the plan (measured 0.0142 rad/s, 0.71 of the
    plan; the linear model 1.00): each real impact's impulse misses the collision model's
    (measured median relative F1 error 0.45), so x+ misses the reset's prediction."""
    setup, mj, lin = contact_point
    real = setup.theory.plan.stats["realizability"]
    assert real["constraints"] and real["min_normal_force_sole"] >= real["normal_force_min"]
    s = mj.summary
    assert s["variant"] == CONTACT_POINT.variant and s["step_time"] == CONTACT_POINT.step_time
    assert mj.status == "ok", mj.message
    assert s["steps_completed"] == lin.summary["steps_completed"] == 100
    assert s["contact_on_sole"]
    assert abs(lin.summary["mean_speed"] / CONTACT_POINT.speed - 1.0) < 0.01
    ratio = s["mean_speed"] / CONTACT_POINT.speed
    print(f"speed {s['mean_speed']:.5f} ({ratio:.3f} of plan)")
    assert 0.0 < ratio < 0.98
    rel = impulse_relative_errors(mj.to_json()["steps"])
    assert rel.size == 100 and np.median(rel) > IMPULSE_TOL


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason=(
        "measured at long-sole, 0.02 rad/s, T 0.6 s (contact, reset on, 100 steps): mean "
        "speed 0.0142 rad/s, 0.71 of the plan (the closest of 36 operating points, "
        "scripts/sweeps/ball_walker_contact_speed.toml); post-impact error max 3.1, median "
        "1.3; MuJoCo's F1 impulse misses the collision model's by 0.45 (median relative)"
    ),
)
def test_contact_mode_at_its_operating_point_meets_the_issue_targets(contact_point):
    """The issue's contact-mode targets at the operating point: speed within 2 % of the
    plan, post-impact state within POST_IMPACT_BOUND of x0*, the impulse within IMPULSE_TOL."""
    _, mj, _ = contact_point
    s = mj.summary
    assert abs(s["mean_speed"] / CONTACT_POINT.speed - 1.0) < 0.02
    assert s["post_impact_error_max"] < POST_IMPACT_BOUND
    assert np.median(impulse_relative_errors(mj.to_json()["steps"])) < IMPULSE_TOL


def test_the_operating_point_sweep_spec_expands_to_its_grid():
    from pathlib import Path

    from ballwalk_sim.sweep_spec import load_sweep_spec

    spec = Path(__file__).resolve().parents[1] / "scripts/sweeps/ball_walker_contact_speed.toml"
    cases = load_sweep_spec(spec).expand()
    assert len(cases) == 2 * 3 * 6
    grid = {
        (c.scenario.variant, c.scenario.options["step_time"], c.scenario.options["speed"])
        for c in cases
    }
    assert len(grid) == 36 and ("long-sole", 0.6, 0.02) in grid
    for c in cases:
        o = c.scenario.options
        assert c.scenario.steps == 100 and o["swing"] == "contact" and o["reset"] is True


def test_a_point_without_a_gait_takes_its_plan_from_the_sweep_scenario():
    record = {
        "scenario": {"options": {"speed": 0.2, "step_time": 0.5, "reset": True}},
        "status": "no_gait",
        "message": "no exact cyclic gait",
        "summary": {"variant": "paper", "steps_completed": None},
        "steps": [],
    }
    p = point_summary(record)
    assert (p["speed"], p["step_time"], p["steps"], p["speed_ratio"]) == (0.2, 0.5, 0, None)
    assert "| paper | 0.5 | 0.2 | no_gait, 0 | - |" in points_table([p])
