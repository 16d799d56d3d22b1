"""MuJoCo Floquet multipliers of any policy, through the environment.

The return map at the impact section is evaluated by one-step episodes of
``ballwalk_sim.envs``, started at a section state through the task's ``init_perturbation``;
``analysis.floquet.floquet`` finds the map's own fixed point and its central-difference
Jacobian. A fresh policy (``factory()``) runs each episode, so a policy's internal state does
not carry over.

Sections (what the environment can start from):

- ball walker: the new stance leg's post-impact linear state x+ (8 coordinates, the section
  of ``analysis.floquet_ball_walker``: rad, m, rad/s, m/s), perturbed over all eight
  ``STATE_NAMES``;
- rimless wheel, biped: the post-impact speed v+ (rad/s; the environment starts just after an
  impact with the torso / swing leg on the controller's post-impact output, perturbed by
  ``dv_plus``): a one-coordinate map whose multiplier is lambda = R-bar Q-bar (Asano,
  eqs. (31)-(33)).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ballwalk_sim import envs
from ballwalk_sim.analysis.floquet import FloquetResult, floquet
from ballwalk_sim.analysis.floquet_ball_walker import BALL_WALKER_DELTA, BALL_WALKER_LABELS
from ballwalk_sim.envs.runs import Policy, run_episode
from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.sim.ball_walker_options import STATE_NAMES

SPEED_DELTA = 5e-3  # rad/s, the Asano walkers' v+ step (as the central-difference Q-bar)
VPLUS_KEY = {"rimless-wheel": "vplus", "biped": "thetadot_plus"}


@dataclass
class EnvSection:
    """The impact-section return map of ``walker`` under the policies ``factory`` makes."""

    walker: str
    factory: Callable[[], Policy]
    seed: int = 0
    evaluations: int = 0

    def __post_init__(self) -> None:
        env = envs.load(self.walker, seed=self.seed, steps=1)
        env.reset()
        kit = env.task.kit
        if self.walker == "ball-walker":
            self.x0 = np.asarray(kit.setup(env.task.scenario).theory.x0, dtype=float)
            self.labels, self.delta = list(BALL_WALKER_LABELS), np.asarray(BALL_WALKER_DELTA)
        else:
            self.x0 = np.array([float(kit.vplus_start)])
            self.labels, self.delta = ["vplus"], np.array([SPEED_DELTA])

    def perturbation(self, x: np.ndarray) -> dict[str, float]:
        dx = np.asarray(x, dtype=float) - self.x0
        if self.walker == "ball-walker":
            return {name: float(v) for name, v in zip(STATE_NAMES, dx) if v != 0.0}
        return {"dv_plus": float(dx[0])} if dx[0] != 0.0 else {}

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Section state of the next impact (NaN where the step fails)."""
        self.evaluations += 1
        env = envs.load(
            self.walker, seed=self.seed, steps=1, init_perturbation=self.perturbation(x)
        )
        result = run_episode(env, self.factory())
        if not (result.ok and result.steps):
            return np.full(self.x0.size, np.nan)
        step = result.steps[0]
        if self.walker == "ball-walker":
            return np.asarray(step.get("x_plus", np.full(8, np.nan)), dtype=float)
        return np.array([float(step[VPLUS_KEY[self.walker]])])


def policy_floquet(
    walker: str, factory: Callable[[], Policy], seed: int = 0, max_iter: int = 3
) -> FloquetResult | None:
    """Floquet multipliers of the policy's limit cycle at its own fixed point near the
    nominal start (None when the map fails there: the policy has no gait nearby)."""
    section = EnvSection(walker, factory, seed)
    tol = 1e-9 if walker == "ball-walker" else 1e-10
    try:
        res = floquet(
            section,
            section.x0,
            labels=section.labels,
            delta=section.delta,
            tol=tol,
            max_iter=max_iter,
        )
    except NoGaitError:
        return None
    res.extra["env_evaluations"] = section.evaluations
    return res
