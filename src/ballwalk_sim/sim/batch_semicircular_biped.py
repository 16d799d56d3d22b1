"""The semicircular-foot biped's batched path: its compiled single loop, row by row.

``BipedSim``'s loop is compiled (``sim.semicircular_biped_kernel``): a row of a batch runs its
scenario's whole rollout in machine code, returning to Python only at impacts, so a batch is
the rows' rollouts one after the other (``sim.semicircular_biped_rollout``'s parts and
rollout, the walker's own; the step logs are the single path's by construction). Row by row
rather than in lockstep: on one thread lockstep gains nothing once no Python runs between the
physics steps (one ``mj_step`` per row either way), and one row's MjData stays in cache for
its whole run; the lockstep ``mujoco.batch`` mirror this replaces ran at 0.19-0.21 of
open-loop ``mujoco.rollout`` (its two probes per step were full ``Batch.forward`` passes,
collision included).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.sim import semicircular_biped_rollout as sim_rollout
from ballwalk_sim.sim.result import NO_GAIT, RolloutResult
from ballwalk_sim.sim.scenario import Scenario


class SemicircularBipedRows:
    """The biped's row walker (sim/batch.py's ``run_rows`` shape): the rows' scenario parts
    (plants, controllers, planned starts) at construction, their rollouts in ``run_rows``."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.scenarios = list(scenarios)
        self.parts: list[tuple | None] = []
        self.errors: list[str] = []
        for s in self.scenarios:
            try:
                self.parts.append(sim_rollout.scenario_parts(s))
                self.errors.append("")
            except NoGaitError as exc:  # run_scenario records it: so does the batch
                self.parts.append(None)
                self.errors.append(str(exc))
        self.models = [p[1].model for p in self.parts if p is not None]

    def run_rows(
        self, max_physics_steps: int | None = None, stats: dict[str, float] | None = None
    ) -> list[RolloutResult]:
        """Each row's rollout to its end (or ``max_physics_steps``), in order; ``stats``:
        'physics_steps' (all rows) and 'loop_s' (s)."""
        t0 = time.perf_counter()
        out = []
        for s, parts, error in zip(self.scenarios, self.parts, self.errors):
            if parts is None:
                out.append(RolloutResult(sim_rollout.WALKER, NO_GAIT, error))
                continue
            _, plant, controller, start = parts
            out.append(
                sim_rollout.scenario_rollout(
                    s, plant, controller, start, max_physics_steps=max_physics_steps
                )
            )
        if stats is not None:
            stats["physics_steps"] = float(sum(r.summary.get("physics_steps", 0) for r in out))
            stats["loop_s"] = time.perf_counter() - t0
        return out


def vector_walker(scenarios: Sequence[Scenario]) -> SemicircularBipedRows:
    """The biped's batched-path hook (sim/batch.py's factory protocol)."""
    return SemicircularBipedRows(scenarios)
