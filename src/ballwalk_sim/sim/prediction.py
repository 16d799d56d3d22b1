"""A model's prediction of a rollout as a pose trajectory of the plant's MJCF (the "ghost" a
video draws beside the simulated walker).

A walker that can predict its own rollout has a member ``prediction(scenario, kind, times)``
returning a ``Prediction`` sampled at ``times`` (s): the theory's model of the same gait
(``kind`` 'linear' or 'nonlinear'), integrated from the rollout's own start state, mapped to
qpos of the plant model so that it is rendered through the same scene.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.result import OK, Trace

GHOST_KINDS = ("linear", "nonlinear")
GHOST_CHOICES = ("none", *GHOST_KINDS)


def check_ghost_kind(kind: str) -> str:
    """``kind`` if it is a prediction kind, else a one-line error."""
    if kind not in GHOST_KINDS:
        raise BallwalkError(f"ghost must be one of {', '.join(GHOST_CHOICES)}, got '{kind}'")
    return kind


@dataclass(frozen=True)
class Prediction:
    """A predicted walk as poses of the plant's MJCF.

    kind: 'linear' or 'nonlinear'. label: one caption line naming the model, its equations and
    the start state. trace: qpos rows (plant coordinates) at trace.time (s, the rollout's clock,
    0 = the rollout's start state); step_index: the predicted impacts so far. hidden_by_step:
    bodies (with their subtrees) the predicting model does not contain, so not drawn: at
    predicted step k those of entry k mod its length (e.g. the swing leg, which alternates);
    empty: all drawn. status: how the predicted walk ended ('ok', or e.g. 'fall' when the
    model itself falls).
    """

    kind: str
    label: str
    trace: Trace
    hidden_by_step: tuple[tuple[str, ...], ...] = ()
    status: str = OK

    def hidden(self, step: int) -> tuple[str, ...]:
        """Bodies not drawn at predicted step ``step``."""
        return self.hidden_by_step[step % len(self.hidden_by_step)] if self.hidden_by_step else ()

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """qpos rows and predicted step counts at ``times`` (s): the latest sample at or before
        each time; the last pose is held after the prediction ends."""
        t = np.asarray(self.trace.time, dtype=float)
        if len(t) == 0:
            raise BallwalkError("the prediction is empty")
        idx = np.clip(np.searchsorted(t, np.asarray(times) + 1e-9, side="right") - 1, 0, None)
        return np.asarray(self.trace.qpos)[idx], np.asarray(self.trace.step_index)[idx]

    @property
    def end_time(self) -> float:
        return float(self.trace.time[-1])


def output_following_phase(tset: float, servo: str, legs: int = 0) -> Callable[[int, float], str]:
    """(step, s since the last impact) -> the caption's phase of an output-following stance
    (Asano): the ``servo`` tracks y_d until T_set (s), then holds it until the impact;
    ``legs`` > 0 names the stance leg (1-based, alternating each step)."""

    def phase(step: int, t: float) -> str:
        head = f"stance leg {1 + step % legs}" if legs else "stance"
        if t < tset:
            return f"{head}, {servo} servo y -> y_d ({t:.2f} s of T_set = {tset:g} s)"
        return f"{head}, {servo} held (t > T_set = {tset:g} s), to the impact"

    return phase
