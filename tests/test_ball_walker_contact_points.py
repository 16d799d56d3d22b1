"""The ball walker's contact swing mode at its operating points (plan speed, step time T,
variant; issue: real MuJoCo impacts): the touchdown accepts every solved reset QP, the
nonlinear model's walk as a prediction, the impulse comparison and the operating-point rows."""

from __future__ import annotations

import pytest

from ballwalk_sim.sim.ball_walker_setup import run_mujoco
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
