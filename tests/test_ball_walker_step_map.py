"""The ball walker's MuJoCo step map in the contact swing on the long-sole variant (issue: real
MuJoCo impacts): the gait of the real contact mode as a fixed point of one MuJoCo step (servoed
real swing foot, MuJoCo's own impact, LQR balance, reset off), measured.

Findings asserted here (scripts/mujoco_step_map.py prints each number):
- a stable contact-mode gait exists, but it rolls at about 0.012-0.014 rad/s, not the plan's
  0.2 rad/s: the paper's LQR regulates the state to x = 0 within the step (the rigid stance
  map's multipliers are <= 0.53) and a servoed swing foot's impact does not put the speed
  back (one at a time its touchdown levers move the speed by < 0.006 rad/s; all seven together,
  maximized by Nelder-Mead, saturate at 0.047 rad/s);
- near the rigid model's realizable 0.2 rad/s near-gait the MuJoCo step map is not smooth
  enough for a fixed point: a 1e-8 change of the start moves x+ by 6e-5 to 4e-3.
"""

from __future__ import annotations

import numpy as np
import pytest

from ballwalk_sim.sim.ball_walker_step_map import LOADING_TIME, ContactStepMap, StanceForces
from ballwalk_sim.sim.result import OK

# the contact-mode gait: the plan (x0 = the touchdown pose's IK guess, qc-) and the fixed point
# x* of the start-state map with that plan held (Newton, scripts/mujoco_step_map.py; found from
# the walk of the long-sole paper-literal x0 [-0.058, 0.083, -0.051, 0.001, 0.209, -1.239,
# 0.966, 0.044] with qc- [0.2, -0.3, 2, -2, 0.1], which settles on it)
PLAN_X0 = np.array([-0.03782, 0.07333, -0.01311, -0.00175, 0.01270, 0.36578, -0.37644, -0.02817])
PLAN_QC = np.array([0.2, -0.3, 1.86041, -2.00110, 0.24938])
X_STAR = np.array([-0.03903, 0.06092, 0.00579, -0.00402, 0.00899, 0.48561, -0.49852, -0.02028])
# max |F(x*) - x*| (rad, m, rad/s, m/s): measured 5.2e-4 at this 5-digit x* (Newton: 6.9e-7 at
# full precision; before the located touchdown no iterate fell below the map's 9e-3 jitter)
FLOOR = 0.03

# the rigid model's realizable near-gait at 0.2 rad/s (the E 1.36e-4 stall, README) and its qc-
NEAR_X0 = np.array([-0.22899, -0.27, 0.64562, -0.00428, 0.22974, 1.62632, -2.19682, 0.14231])
NEAR_QC = np.array([0.32375, -0.16591, 1.84, -2.20098, 0.14157])


@pytest.fixture(scope="module")
def gait_map() -> ContactStepMap:
    return ContactStepMap(PLAN_X0)


@pytest.mark.slow
def test_contact_mode_has_a_stable_gait_but_far_below_the_planned_speed(gait_map):
    sm = gait_map
    rec = sm.step(PLAN_X0, PLAN_QC, X_STAR)
    assert rec is not None
    assert np.max(np.abs(rec.x_plus - X_STAR)) < FLOOR
    mu = np.abs(np.linalg.eigvals(sm.jacobian_at(PLAN_X0, PLAN_QC, X_STAR)))
    assert mu.max() < 0.8  # measured 0.41: a stable gait of the real contact mode
    run = sm.run(PLAN_X0, PLAN_QC, 12, X_STAR)
    forces = StanceForces(run)
    r = run.run()
    assert r.status == OK and r.summary["steps_completed"] == 12, r.message
    # realizable by construction (one-sided contacts); the margin measured: >= 360 N (100 steps)
    assert forces.normal_after(LOADING_TIME).min() > 300.0
    lo, hi = sm.p.theta1_limits
    assert r.summary["theta1_min"] - lo > 0.1 and hi - r.summary["theta1_max"] > 0.1
    xs = np.array([s.x_plus for s in r.steps])
    assert np.max(np.abs(xs[-5:] - X_STAR)) < 0.1  # it stays at x*
    # the finding: the gait rolls at ~0.012 rad/s, < 1/4 of the plan's 0.2 rad/s
    assert 0.0 < r.summary["mean_speed"] < 0.05


@pytest.mark.slow
def test_step_map_near_the_rigid_near_gait_is_not_smooth(gait_map):
    near = ContactStepMap(NEAR_X0)
    h = 1e-8
    gains_near = [near.sensitivity(NEAR_X0, NEAR_QC, k, h) for k in range(8)]
    gains_gait = [gait_map.sensitivity(PLAN_X0, PLAN_QC, k, h, X_STAR) for k in (0, 4, 5)]
    # near-gait: a 1e-8 start change moves x+ by > 1e-5 in every direction (measured
    # 4.7e3 .. 1.4e5 per unit); at the slow gait the same change moves it < 1e-6 (gain 19-83)
    assert min(gains_near) > 1e3, gains_near
    assert max(gains_gait) < 1e3, gains_gait
