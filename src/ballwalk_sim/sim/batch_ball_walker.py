"""The ball walker (Zheng & Yamane, "Optimization and Control of Cyclic Biped Locomotion on a
Rolling Ball") on the lockstep path (sim/batch.py), kinematic swing leg.

Every scenario is one ``sim.ball_walker.BallWalkerRun`` (the single path's plant half: its two
stance models, observer, placer, monitor, touchdown planner and seeded generator) on its own
MjData. The fixed step time T makes every row exchange support after the same number of
physics steps, so the rows walk in lockstep one step at a time: each live row's single support
is the compiled stance loop (``sim.ball_walker_loop``, one call per row and step, no Python per
control period), then each row's support exchange with the Section V reset
(``BallWalkerRun.walk_step``: the single path's own code). This replaced the ``mujoco.batch``
path, whose per-period numpy work over the rows cost more than the compiled loop
(bench/bench_batch.py): the walker steps its rows itself (``run_rows``, sim/batch.py's
compiled row protocol) and needs no ``mujoco.batch.Batch``. Step logs and summaries are
bit-identical to ``BallWalkerRun.run`` (tests/test_batch_ball_walker.py): they are its steps.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_record import StepRecord
from ballwalk_sim.sim.ball_walker_setup import Setup, no_gait_result, setup_for
from ballwalk_sim.sim.result import OK, RolloutResult
from ballwalk_sim.sim.scenario import Scenario


def unsupported(scenario: Scenario) -> str | None:
    """Why a ball-walker scenario cannot run on the lockstep path (None: it can)."""
    try:
        o = BallWalkerOptions.from_scenario(scenario)
    except (BallwalkError, TypeError, ValueError):
        return None  # bad input: the lockstep path records it as the single path does
    if o.linear:
        return "the linear model (option linear) runs on its own path"
    if o.swing != "kinematic":
        return f"the lockstep path has the kinematic swing only (swing '{o.swing}')"
    return None


class BallWalkerVector:
    """The ball walker's lockstep rows (sim/batch.py's compiled row-by-row protocol)."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        for s in scenarios:
            why = unsupported(s)
            if why is not None:
                raise BallwalkError(f"ball-walker lockstep batch: {why}")
        self.setups: list[Setup] = [setup_for(s) for s in scenarios]
        self.n = len(scenarios)
        self.no_gait = [no_gait_result(su) for su in self.setups]
        self.runs = [BallWalkerRun(su.plant, su.theory, su.options) for su in self.setups]
        self.models = [x.models[0] for x in self.runs]
        # the Section V resets' share of the loop's time (s, benchmarks)
        self.timings = {"reset_s": 0.0}
        self.physics_steps = 0

    def run_rows(
        self, max_physics_steps: int | None = None, stats: dict[str, float] | None = None
    ) -> list[RolloutResult]:
        """Walk every row in lockstep, one step of all live rows at a time (each row:
        ``BallWalkerRun.walk_step``); max_physics_steps: stop after the step that reaches
        this many physics steps (benchmarks). stats: 'physics_steps', 'loop_s'."""
        wall0 = time.perf_counter()
        runs, n = self.runs, self.n
        live = [i for i in range(n) if self.no_gait[i] is None]
        x_start = {i: runs[i].begin() for i in live}
        steps: list[list[StepRecord]] = [[] for _ in range(n)]
        end: list[tuple[str, str]] = [(OK, "")] * n
        n_steps = max((runs[i].opts.steps for i in live), default=0)
        if max_physics_steps is not None and live:
            per_step = runs[live[0]].n_ctrl * runs[live[0]].nsub
            n_steps = min(n_steps, -(-max_physics_steps // per_step))
        for k in range(n_steps):
            going = []
            for i in live:
                if k >= runs[i].opts.steps:
                    continue
                rec, stop = runs[i].walk_step(k, x_start[i])
                if rec is not None:
                    self.timings["reset_s"] += getattr(rec.impact, "reset_wall_s", 0.0)
                    steps[i].append(rec)
                if stop is not None:
                    end[i] = stop
                    continue
                x_start[i] = rec.x_plus
                going.append(i)
            live = going
        wall = (time.perf_counter() - wall0) / max(1, n)
        out = []
        for i, run in enumerate(runs):
            ng = self.no_gait[i]
            if ng is not None:
                out.append(ng)
                continue
            self.physics_steps += round(float(run.d.time) / run.dt)
            out.append(run.result(steps[i], *end[i], wall))
        if stats is not None:
            stats["physics_steps"] = float(self.physics_steps)
            stats["loop_s"] = time.perf_counter() - wall0
        return out


def vector_walker(scenarios: Sequence[Scenario]) -> BallWalkerVector:
    """The ball walker's lockstep hook (sim/batch.py's factory protocol)."""
    return BallWalkerVector(scenarios)
