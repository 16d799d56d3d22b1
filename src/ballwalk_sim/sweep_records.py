"""Sweep result records: run one case, or a walker's cases in lockstep, into JSON records.

A record is the JSON-ready outcome of one scenario (its key, the scenario, status, message,
summary, step log, the engine that ran it and its wall time). Anything a case raises becomes a
recorded status here, never an exception: a sweep goes on past a bad case.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from ballwalk_sim import walkers
from ballwalk_sim.errors import BallwalkError, NoGaitError
from ballwalk_sim.jsonio import to_jsonable
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.result import ERROR, NO_GAIT, RolloutResult
from ballwalk_sim.sim.scenario import Scenario

RESULT_VERSION = 1
# engine "auto" steps a walker's cases in lockstep from this many per batch: on one thread the
# lockstep path only reaches the single path's speed from ~32 rows (bench/bench_batch.py)
BATCH_MIN = 32
# walkers whose lockstep path "auto" leaves alone (--engine batch still runs it), and why
AUTO_SINGLE = {
    "ball-walker": "its batched path is its compiled stance loop run row by row (sim/"
    "batch_ball_walker.py, no work shared between rows): scripts/sweeps/"
    "ball_walker_noise_mass.toml, --workers 2, load ~3.5: 59.2 s wall / 60.3 s CPU one by "
    "one against 68.4-71.4 s / 66.0-67.7 s in two batches of 84 (identical results)",
    "biped": "its batch is its compiled single loop run row by row (sim/"
    "batch_semicircular_biped.py): the same work, so one by one, each case with its own wall "
    "time",
    "rimless-wheel": "its batched path is its single path's compiled loop run row by row (no "
    "work shared between rows), and one batch per worker balances the cases worse than "
    "case-by-case batches: scripts/sweeps/rimless_wheel_basin.toml, --workers 2, load ~5-6: "
    "39.6 s wall / 17.9 s CPU in batches against 38.1 s / 16.9 s one by one (identical "
    "results)",
}

Record = dict[str, Any]


def auto_lockstep(walker: str) -> bool:
    """Whether engine 'auto' runs ``walker``'s cases in lockstep (given BATCH_MIN of them):
    it has a lockstep path registered now (``sim.batch.BATCH_WALKERS``, looked up at call
    time, so a walker whose path lands later gets it) and is not in AUTO_SINGLE."""
    return batch_mod.supports(walker) and walker not in AUTO_SINGLE


def record_from_result(
    scenario: Scenario, result: RolloutResult, wall_s: float, engine: str
) -> Record:
    """The JSON-ready result record of one finished case. Its wall-clock measurements are
    under ``timing``, which the driver writes to ``timings.jsonl`` instead of the result file
    (so a result file depends on the scenario and seed alone)."""
    rollout = result.to_json()
    return {
        "version": RESULT_VERSION,
        "key": scenario.key(),
        "scenario": scenario.to_dict(),
        "status": result.status,
        "message": result.message,
        "summary": to_jsonable({k: v for k, v in rollout.items() if k not in _NOT_SUMMARY}),
        "steps": to_jsonable(rollout["steps"]),
        "engine": engine,
        "timing": to_jsonable({"wall_s": wall_s, **result.timing_json()}),
    }


_NOT_SUMMARY = ("status", "message", "steps")


def error_record(
    scenario: Scenario, status: str, message: str, wall_s: float = 0.0, engine: str = "single"
) -> Record:
    """Record of a case that could not run (bad input, no gait, a bug, a dead worker)."""
    return record_from_result(
        scenario, RolloutResult(scenario.walker, status, message), wall_s, engine
    )


def run_case(scenario: Scenario) -> Record:
    """Run one scenario alone; any exception becomes a recorded status, never a raise."""
    t0 = time.perf_counter()
    try:
        result = walkers.get(scenario.walker).run_scenario(scenario)
    except NoGaitError as exc:
        return error_record(scenario, NO_GAIT, str(exc), time.perf_counter() - t0)
    except BallwalkError as exc:
        return error_record(scenario, ERROR, str(exc), time.perf_counter() - t0)
    except Exception as exc:  # a bug or a MuJoCo error: recorded, the sweep goes on
        msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return error_record(scenario, ERROR, msg, time.perf_counter() - t0)
    return record_from_result(scenario, result, time.perf_counter() - t0, "single")


def run_batch(
    scenario_dicts: Sequence[dict[str, Any]], engine: str = "auto", threads: int = 1
) -> list[Record]:
    """Run a batch of scenarios (worker entry point; plain dicts in, records out).

    engine: 'auto' (lockstep batched MuJoCo for >= BATCH_MIN cases of a walker that its
    lockstep path runs, unless the walker is in AUTO_SINGLE; the others one by one), 'batch'
    (lockstep for any number; a case without a lockstep path is an error record) or
    'single'. threads: MuJoCo batch threads of the lockstep path.
    """
    scenarios = [Scenario.from_dict(d) for d in scenario_dicts]
    if engine == "single" or not scenarios:
        return [run_case(s) for s in scenarios]
    out: dict[str, Record] = {}
    by_walker: dict[str, list[Scenario]] = {}
    for s in scenarios:
        by_walker.setdefault(s.walker, []).append(s)
    for group in by_walker.values():
        why = {s.key(): batch_mod.unsupported(s) for s in group}
        fits = [s for s in group if why[s.key()] is None]
        auto = len(fits) >= BATCH_MIN and auto_lockstep(group[0].walker)
        if fits and (engine == "batch" or auto):
            for rec in run_records(fits, nthread=threads):
                out[rec["key"]] = rec
        for s in group:
            if s.key() in out:
                continue
            if engine == "batch":
                out[s.key()] = error_record(s, ERROR, f"no batched path: {why[s.key()]}")
            else:
                out[s.key()] = run_case(s)
    return [out[s.key()] for s in scenarios]


def run_records(scenarios: Sequence[Scenario], nthread: int = 1) -> list[Record]:
    """Records of scenarios of one walker run in lockstep (errors become records)."""
    factory = batch_mod.BATCH_WALKERS[scenarios[0].walker]
    t0 = time.perf_counter()
    try:
        results = batch_mod.run_lockstep(scenarios, factory, nthread)
    except Exception as exc:
        # a scenario that cannot start (no gait, bad input, a model of another size): run the
        # batch one by one so that the others still run and the bad one keeps its own message
        if len(scenarios) > 1:
            return [rec for s in scenarios for rec in run_records([s], nthread)]
        status = NO_GAIT if isinstance(exc, NoGaitError) else ERROR
        msg = str(exc) if isinstance(exc, BallwalkError) else f"{type(exc).__name__}: {exc}"
        return [
            error_record(
                scenarios[0],
                status,
                msg.splitlines()[0] if msg else status,
                time.perf_counter() - t0,
                "batch",
            )
        ]
    wall = (time.perf_counter() - t0) / max(1, len(scenarios))
    return [record_from_result(s, r, wall, "batch") for s, r in zip(scenarios, results)]
