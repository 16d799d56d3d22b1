"""The contact swing's support exchange physics step by physics step (``ContactSwing.exchange``):
where the walk residual of ``--plan-model mujoco`` jumps.

After every ``mj_step1`` of the exchange (phase "touchdown": the impact step's constraints;
"impact": the window with the new leg free; "rejoin": the new leg under the LQR law, the lump
joined to it, until x+ is read) it records the new and old stance soles' contacts with the
cylinder (count, deepest penetration) and the new stance leg's rates x[4:8] (rad/s, m/s; spec
coordinates, ``Observer.leg_state``). Measured with it (README, "The plan cyclic on MuJoCo's
contact step"): the new sole leaves the cylinder after the impact, inside the window, and
touches it again in the re-join, a contact made at a physics step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ballwalk_sim.sim.ball_walker_step_map import ContactStepMap
from ballwalk_sim.sim.result import RolloutResult


@dataclass(frozen=True)
class ExchangeStep:
    """One ``mj_step1`` of the exchange: phase, time (s), the new / old stance sole's cylinder
    contacts (count, deepest penetration in m, 0 without one), the new leg's rates x[4:8]."""

    phase: str
    time: float
    new_contacts: int
    new_depth: float
    old_contacts: int
    old_depth: float
    rates: np.ndarray


def exchange_log(
    sm: ContactStepMap, x0: np.ndarray, qc: np.ndarray, start: np.ndarray, steps: int
) -> tuple[RolloutResult, list[ExchangeStep]]:
    """Walk ``steps`` contact-swing steps of ``sm`` (plan x0, qc-, reset off) from ``start``;
    the last exchange's physics steps (``ExchangeStep``)."""
    run = sm.run(np.asarray(x0, float), np.asarray(qc, float), steps, np.asarray(start, float))
    log: list[ExchangeStep] = []
    lay = run.lay

    def sole(leg: int) -> tuple[int, float]:
        n, depth = 0, 0.0
        for i in range(run.d.ncon):
            g = run.d.contact[i].geom
            if lay.legs[leg].sole in g and lay.cylinder_geom in g:
                n, depth = n + 1, max(depth, -float(run.d.contact[i].dist))
        return n, depth

    def hook(phase: str) -> None:
        if phase == "touchdown":
            log.clear()
        new = 1 - run.stance if phase != "rejoin" else run.stance
        (nn, nd), (on, od) = sole(new), sole(1 - new)
        rates = run.obs.leg_state(run.d, new)[4:].copy()
        log.append(ExchangeStep(phase, float(run.d.time), nn, nd, on, od, rates))

    run.contact.step_hook = hook
    return run.run(), log
