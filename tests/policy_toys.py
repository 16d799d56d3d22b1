"""Deliberately wrong policies for the `--policy` error-handling tests (tests/test_envs_cli.py)."""

import numpy as np


def wrong_shape(time_step):
    return np.zeros(3)


def nan_action(time_step):
    return np.array([np.nan])


def raises(time_step):
    raise RuntimeError("controller bug\nsecond line")


def zero(time_step):
    return np.zeros(1)


NOT_CALLABLE = 1.5


class ball_walker_nan_touchdown:
    """The ball walker's own LQR stance law, but a NaN touchdown at the impact step."""

    def __init__(self):
        from ballwalk_sim.policies import BallWalkerLQR

        self.lqr = BallWalkerLQR()

    def __call__(self, time_step):
        action = self.lqr(time_step)
        if time_step.observation["impact_due"][0]:
            action[6:] = np.nan
        return action
