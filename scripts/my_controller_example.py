"""A user's controller for the rimless wheel with torso, validated through `--policy`.

A PD law on the torso: the output y = theta1 - theta2 (stance spoke angle minus torso angle)
follows a straight ramp from -alpha/2 to +alpha/2 over T_RAMP seconds after each impact (the
papers' controller uses a quintic and computed torque through MuJoCo's dynamics; this one
knows nothing of the model), u = KP (y_ref - y) + KD (y_ref_dot - y_dot) in N m, clipped to
the actuator's range. Only the observation is used (theta, y, time since impact).

    ballwalk rollout rimless-wheel --policy scripts/my_controller_example.py:policy --steps 10
    ballwalk validate --walker rimless-wheel --policy scripts/my_controller_example.py:policy
"""

from __future__ import annotations

import math

import numpy as np

ALPHA = 2 * math.pi / 8  # rad, spoke angle of the 8-spoke wheel (models/rimless_wheel_torso.xml)
T_RAMP = 0.7  # s
KP = 400.0  # N m / rad
KD = 40.0  # N m s / rad
U_MAX = 3000.0  # N m, the MJCF ctrlrange


def policy(time_step) -> np.ndarray:
    """Torso torque (N m) from the observation of ``ballwalk_sim.envs.load('rimless-wheel')``."""
    obs = time_step.observation
    s = float(obs["time_since_impact"][0])
    y, y_dot = float(obs["y"][0]), float(obs["y"][1])
    if s < T_RAMP:
        y_ref, y_ref_dot = -ALPHA / 2 + ALPHA * s / T_RAMP, ALPHA / T_RAMP
    else:
        y_ref, y_ref_dot = ALPHA / 2, 0.0
    u = KP * (y_ref - y) + KD * (y_ref_dot - y_dot)
    return np.array([min(max(u, -U_MAX), U_MAX)])
