"""The semicircular-foot biped's batched path: its compiled single loop, row by row.

``BipedSim``'s loop is compiled (``sim.semicircular_biped_kernel``): a row of a batch runs its
scenario's whole rollout in machine code, returning to Python only at impacts, so a batch is
the rows' rollouts one after the other (``walkers.semicircular_biped``'s own parts; the step
logs are the single path's by construction). Row by row rather than in lockstep: on one thread
lockstep gains nothing once no Python runs between the physics steps (one ``mj_step`` per row
either way), and one row's MjData stays in cache for its whole run; the lockstep
``mujoco.batch`` mirror this replaces ran at 0.19-0.21 of open-loop ``mujoco.rollout``
(its two probes per step were full ``Batch.forward`` passes, collision included).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.sim import semicircular_biped_rollout as sim_rollout
from ballwalk_sim.sim.result import NO_GAIT, RolloutResult
from ballwalk_sim.sim.scenario import Scenario


class SemicircularBipedRows:
    """The biped's batch hook (sim/batch.py's ``run_rows`` protocol)."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.scenarios = list(scenarios)

    def run_rows(self, stats: dict[str, float] | None = None) -> list[RolloutResult]:
        """Each scenario's rollout, in order; ``stats``: 'physics_steps' (all rows), 'loop_s'
        and 'loop_cpu_s' (the rows' rollouts without their planned starts, s: wall and this
        process's CPU time) and 'wall_s'."""
        from ballwalk_sim.walkers import semicircular_biped as walker  # plots etc.: only here

        t0 = time.perf_counter()
        out, loop_s, loop_cpu, steps = [], 0.0, 0.0, 0
        for s in self.scenarios:
            try:
                _, plant, controller, start = sim_rollout.scenario_parts(s)
            except NoGaitError as exc:  # run_scenario records it: so does the batch
                out.append(RolloutResult(sim_rollout.WALKER, NO_GAIT, str(exc)))
                continue
            t_row, cpu_row = time.perf_counter(), time.process_time()
            out.append(walker.rollout(s, plant, controller, start))
            loop_s += time.perf_counter() - t_row
            loop_cpu += time.process_time() - cpu_row
            steps += out[-1].summary["physics_steps"]
        if stats is not None:
            stats.update(physics_steps=float(steps), loop_s=loop_s, loop_cpu_s=loop_cpu)
            stats["wall_s"] = time.perf_counter() - t0
        return out


def vector_walker(scenarios: Sequence[Scenario]) -> SemicircularBipedRows:
    """The biped's batch hook (sim/batch.py's factory protocol)."""
    return SemicircularBipedRows(scenarios)
