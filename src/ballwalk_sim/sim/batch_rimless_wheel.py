"""The rimless wheel's batched path: its rows run one after another, each in the walker's own
compiled loop (``sim.rimless_wheel.WheelSim.run``), on its own MjModel and MjData.

Row by row rather than lockstep: with the whole per-step loop compiled (numba, MuJoCo's C API
through ``ballwalk_sim.native``) there is no per-step Python overhead left for a lockstep batch
to share out, and one row's MjData stays in cache for its whole run. A row is built and run by
exactly the parts of ``walkers.rimless_wheel.run_scenario``
(``sim.rimless_wheel_rollout.scenario_parts`` and ``rollout``), so the batch's step logs
and summaries are the single path's by construction (tests/test_sweep_rimless.py).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import mujoco

from ballwalk_sim.sim.result import RolloutResult
from ballwalk_sim.sim.scenario import Scenario


class RimlessWheelRows:
    """The rimless wheel's row walker (sim/batch.py's ``run_rows`` shape)."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        from ballwalk_sim.sim.rimless_wheel_rollout import scenario_parts

        self.scenarios = list(scenarios)
        self.parts = [scenario_parts(s) for s in self.scenarios]  # nominal, plant, ctrl, v+
        self.models: list[mujoco.MjModel] = [p[1].model for p in self.parts]

    def run_rows(
        self, max_physics_steps: int | None = None, stats: dict[str, float] | None = None
    ) -> list[RolloutResult]:
        """Each row to its end (or ``max_physics_steps``), in order."""
        from ballwalk_sim.sim import rimless_wheel_rollout as sim_rollout

        t0 = time.perf_counter()
        out = []
        for s, (_, plant, controller, start) in zip(self.scenarios, self.parts):
            sim = sim_rollout.wheel_sim(plant, controller)
            out.append(
                sim_rollout.rollout(
                    sim, start, s.steps, s.push, max_physics_steps=max_physics_steps
                )
            )
        if stats is not None:
            stats["physics_steps"] = float(sum(r.summary["physics_steps"] for r in out))
            stats["loop_s"] = time.perf_counter() - t0
        return out


def vector_walker(scenarios: Sequence[Scenario]) -> RimlessWheelRows:
    """The rimless wheel's batched-path hook (sim/batch.py's factory protocol)."""
    return RimlessWheelRows(scenarios)
