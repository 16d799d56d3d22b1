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
