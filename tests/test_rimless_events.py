"""Generic contact-event helpers (sim/events.py) on a ball dropped onto a plane."""

from __future__ import annotations

import math

import mujoco
import pytest

from ballwalk_sim.sim.events import (
    ContactTracker,
    active_contacts,
    contact_info,
    crossing_time_back,
    geom_ids,
)

XML = """
<mujoco>
  <option timestep="1e-3" integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="ball" pos="0 0 1">
      <freejoint/>
      <geom name="ball" type="sphere" size="0.1" mass="1"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_touchdown_detected_and_corrected_to_crossing_instant():
    m = mujoco.MjModel.from_xml_string(XML)
    d = mujoco.MjData(m)
    d.qvel[0] = 0.3  # sideways drift: slip speed at touch-down
    ball, floor = geom_ids(m, ["ball"]), geom_ids(m, ["floor"])
    tracker = ContactTracker(m, ball, floor)
    mujoco.mj_forward(m, d)
    tracker.reset(m, d)
    g, h = -m.opt.gravity[2], m.opt.timestep
    # the integrator's own crossing: semi-implicit Euler moves at v_(n+1) within step n,
    # so the gap after n steps is 0.9 - g h^2 n (n + 1) / 2
    n = next(k for k in range(10**5) if 0.9 - g * h * h * k * (k + 1) / 2 < 0) - 1
    gap, v = 0.9 - g * h * h * n * (n + 1) / 2, g * h * (n + 1)
    t_true = n * h + gap / v
    event = None
    while d.time < 1.0:
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # contacts of the current state, not the pre-step one
        events = tracker.update(m, d)
        if events:
            event = events[0]
            break
    assert event is not None and event.kind == "touchdown" and event.geom == ball[0]
    assert 0.0 <= event.time - t_true <= h + 1e-12
    assert abs(t_true - math.sqrt(2 * 0.9 / g)) < h  # close to the continuous free fall
    rows = active_contacts(m, d, ball, floor)[int(ball[0])]
    info = contact_info(m, d, rows[0], int(ball[0]))
    assert info.normal == pytest.approx([0, 0, 1], abs=1e-12)  # from the floor to the ball
    assert info.normal_speed == pytest.approx(-v, rel=1e-9)
    assert info.slip_speed == pytest.approx(0.3, rel=1e-6)
    tau = crossing_time_back(info.dist, info.normal_speed, m.opt.timestep)
    # depth / approach speed recovers the crossing instant within the step exactly
    assert event.time - tau == pytest.approx(t_true, abs=1e-9)


def test_crossing_time_back_clipped():
    assert crossing_time_back(0.001, -1.0, 1e-3) == 0.0  # not penetrating
    assert crossing_time_back(-0.001, 0.5, 1e-3) == 0.0  # separating
    assert crossing_time_back(-1e-4, -1.0, 1e-3) == pytest.approx(1e-4)
    assert crossing_time_back(-1.0, -1.0, 1e-3) == 1e-3
