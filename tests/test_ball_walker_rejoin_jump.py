"""Where the walk residual of ``--plan-model mujoco`` jumps (a measured negative result): at the
long-sole plan continued to 0.0925 rad/s (T 0.6 s) the next post-impact state x+ jumps with a
1e-5 change of the start's theta1dot, and the jump is made in the support exchange's re-join
steps by a contact event: the new stance sole leaves the cylinder inside the impact window and
touches it again in the re-join, at a physics step (``analysis.ball_walker_rejoin``).

The operating point is an input: the plan ``plan_on_mujoco`` reached from the committed 0.09
rad/s start at 0.0925 rad/s (cycle residual 6.2e-5, walk speed 0.09246 rad/s)."""

from __future__ import annotations

import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_rejoin import exchange_log
from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.sim.ball_walker_step_map import ContactStepMap
from ballwalk_sim.sim.result import OK
from ballwalk_sim.sim.scenario import Scenario

X0 = np.array([-0.240126763819, 0.158795157443, 0.241055421058, 0.012811301703,
               0.13015966091, 0.747711850834, -0.976796561256, -0.116463172792])  # fmt: skip
QC = np.array([-0.709613171731, -0.699507814595, 5.442868001088, -4.588920758408, 0.779502954658])
SPEED, STEP_TIME = 0.0925, 0.6
H = 2e-5  # rad/s, spacing of the start's theta1dot scan


@pytest.fixture(scope="module")
def step_map() -> ContactStepMap:
    opts = {"swing": "contact", "bounded": True, "speed": 0.09, "step_time": STEP_TIME}
    th = setup_for(Scenario("ball-walker", steps=1, variant="long-sole", options=opts)).theory
    return ContactStepMap(
        X0, {}, SPEED, STEP_TIME, variant="long-sole", prediction="nonlinear", cspec=th.cspec
    )


def _start(h: float) -> np.ndarray:
    s = X0.copy()
    s[5] += h
    return s


@pytest.mark.slow
def test_the_next_post_impact_state_jumps_in_the_rejoin_on_a_sole_that_retouches(step_map):
    hs = np.arange(-5, 6) * H
    xp = []
    for h in hs:
        r, _ = exchange_log(step_map, X0, QC, _start(h), 2)
        assert r.status == OK
        xp.append(r.steps[1].x_plus)
    slope = np.max(np.abs(np.diff(xp, axis=0)), axis=1) / H
    k = int(np.argmax(slope))
    # one interval jumps (measured 0.054 rad/s in theta1dot over 2e-5: slope ~2700), the others
    # are smooth (slopes ~2-10)
    assert slope[k] > 500
    assert np.median(slope) < 50
    logs = [exchange_log(step_map, X0, QC, _start(h), 2)[1] for h in hs[k : k + 2]]
    for log in logs:
        impact = [s for s in log if s.phase == "impact"]
        rejoin = [s for s in log if s.phase == "rejoin"]
        # the bounce: the new sole has no cylinder contact for a physics step or more inside
        # the impact window, and touches again within the re-join steps
        assert any(s.new_contacts == 0 for s in impact)
        assert rejoin[-1].new_contacts > 0
    # the states at the window's end (the last "impact" row) are near each other; the
    # difference is made in the re-join
    ends = [[s for s in log if s.phase == "impact"][-1].rates for log in logs]
    reads = [log[-1].rates for log in logs]
    assert np.max(np.abs(ends[1] - ends[0])) < 1e-3
    assert np.max(np.abs(reads[1] - reads[0])) > 0.02
