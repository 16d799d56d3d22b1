"""MuJoCo Floquet multipliers of the ball walker under any policy, through the environment.

The return map at the impact section is the one of ``analysis.floquet_ball_walker``: the new
stance leg's post-impact linear state x+ (8 coordinates: rad, m, rad/s, m/s) to the next
step's. It is evaluated by one-step episodes of ``envs.load('ball-walker')`` started at x
through the task's ``init_perturbation`` (x - plan x0 over all eight ``STATE_NAMES``), with a
fresh policy (``factory()``) each, so a policy's internal state does not carry over;
``analysis.floquet.floquet`` finds the map's own fixed point and its central-difference
Jacobian. Under the testbed's own policy (``policies.BallWalkerLQR``) each evaluation equals
the native section map's bit for bit (tests/test_envs_floquet.py).

(The rimless wheel's and the biped's environments start only from a post-impact speed; their
one-coordinate multiplier is in ``envs.validate``.)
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

WALKER = "ball-walker"


@dataclass
class EnvSection:
    """The ball walker's impact-section return map under the policies ``factory`` makes."""

    factory: Callable[[], Policy]
    seed: int = 0
    evaluations: int = 0

    def __post_init__(self) -> None:
        env = envs.load(WALKER, seed=self.seed, steps=1)
        self.x0 = np.asarray(env.task.kit.setup(env.task.scenario).theory.x0, dtype=float)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x+ of the next impact after a step from post-impact state x (NaN where the step
        fails)."""
        self.evaluations += 1
        dx = np.asarray(x, dtype=float) - self.x0
        start = {name: float(v) for name, v in zip(STATE_NAMES, dx) if v != 0.0}
        env = envs.load(WALKER, seed=self.seed, steps=1, init_perturbation=start)
        result = run_episode(env, self.factory())
        first = result.steps[0].record.record if result.steps else None  # EpisodeStep(PlantStep)
        if not (result.ok and first is not None and first.x_plus is not None):
            return np.full(8, np.nan)
        return np.asarray(first.x_plus, dtype=float)


def policy_floquet(
    factory: Callable[[], Policy], seed: int = 0, max_iter: int = 3
) -> FloquetResult | None:
    """Floquet multipliers of the policy's limit cycle at its own fixed point near the plan's
    x0 (None when the map fails there: the policy has no gait nearby)."""
    section = EnvSection(factory, seed)
    try:
        res = floquet(
            section,
            section.x0,
            labels=BALL_WALKER_LABELS,
            delta=np.asarray(BALL_WALKER_DELTA),
            tol=1e-9,
            max_iter=max_iter,
        )
    except NoGaitError:
        return None
    res.extra["env_evaluations"] = section.evaluations
    return res
