"""Closed-loop batches stepped in lockstep through MuJoCo's batched stepping.

Many scenarios of one walker run as the rows of one ``mujoco.batch.Batch`` (persistent: one
MjData per simulation, each on its own possibly perturbed MjModel via ``set_models``). Every
physics step is one ``Batch.step`` call on a thread pool without the GIL; between calls the
walker's controller is evaluated for all live rows at once with numpy.

Determinism: ``mujoco.batch`` is bit-identical to a loop of ``mj_step`` over one MjData per
simulation at any thread count, every per-row numpy operation of a ``VectorWalker`` is
independent of the other rows, and each scenario draws its noise from its own
``numpy.random.default_rng(seed)`` in fixed blocks. So a scenario's step log does not depend
on the batch it runs in: ``run_single(s)`` (a batch of one) and ``run_batch([.., s, ..])``
give bit-identical logs, in any process, under any executor.

The walker hook (``VectorWalker``) a walker provides for this path: a factory in the static
table ``BATCH_WALKERS`` (the ball walker's is sim/batch_ball_walker.py), or one added with
``register`` (plug-ins, tests); a path that runs only some of a walker's scenarios says why
the others cannot in ``BATCH_LIMITS``. The same numbers as the walker's own single path need
the same operations: the most robust form is a walker whose ``run_scenario`` is
``run_single`` (one loop for both paths); a hand-written mirror must be kept in step with the
walker's loop (its bit-identity test says when it is not).

    factory(scenarios) -> VectorWalker        registered in BATCH_WALKERS[walker name]
    .models: list[MjModel]                    the plant each scenario runs on
    .noise_mask: (nu,) float                  which actuators get torque noise (1) or not (0)
    .push_body: int                           body id the push impulse acts on
    .step_stage: int (optional)               Batch.step stage (mjSTAGE_VEL: derived fields
                                              describe the new state, as after mj_step1; in a
                                              persistent batch the next step continues from it
                                              at no extra cost); read before every step (a
                                              walker may change it)
    .acc_rows(ids) -> (len(ids),) bool (optional)   rows of ``ids`` to step with mjSTAGE_ACC
                                              instead (mj_forward at the new state, about 0.4
                                              of a step here): those whose next control()
                                              reads the new state's accelerations; the others
                                              get step_stage. Without it every row gets
                                              step_stage.
    .substeps: int (optional, default 1)      physics steps of the next Batch.step call (read
                                              before every call): control periods stay whole,
                                              and the first step after an impact (a push's)
                                              is a call of one
    .control_every: int                       physics steps per control period, or
    .walker_periods = True                    control() is called every physics step and
                                              returns (rows, ctrl of those rows): the rows
                                              starting a new control period (others hold)
    .initialize(batch)                        write the initial states into the rows
    .control(batch, ids) -> (len(ids), nu)    ctrl for the live rows ``ids`` (numpy, vectorized)
    .after_step(batch, ids) -> (len(ids),) bool   detect events / log steps; True = finished
    .step_count(ids) -> (len(ids),) int       impacts so far (the push fires after push.step)
    .abort(ids, message)                      MuJoCo raised in rows ``ids``: end them (error)
    .results() -> list[RolloutResult]         one per scenario, in order

A walker whose batched path is a compiled loop over its rows' own MjData instead (no
``mujoco.batch``; each row run to its end by the walker's own loop) returns from its factory
an object with ``.models`` and ``.run_rows(max_physics_steps, stats) -> list[RolloutResult]``
(stats: 'physics_steps' and 'loop_s' at least); ``run_lockstep`` hands the scenarios to it
(the rimless wheel's: sim/batch_rimless_wheel.py; the biped's: sim/batch_semicircular_biped.py).

Disturbances are applied by the engine, the same for every walker: Gaussian torque noise of
``noise_sigma`` N m added to ``noise_mask`` actuators, drawn once per control period; a push
of ``impulse`` N s along +x on ``push_body`` as ``xfrc_applied = impulse / dt`` during the
first physics step after impact number ``push.step``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Protocol

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim import batch_ball_walker, batch_rimless_wheel, batch_semicircular_biped
from ballwalk_sim.sim.result import RolloutResult
from ballwalk_sim.sim.scenario import Scenario

NOISE_BLOCK = (
    256  # control periods of noise drawn at once per scenario (values do not depend on it)
)
_ACC = int(mujoco.mjtStage.mjSTAGE_ACC)  # the stage of VectorWalker.acc_rows' rows


class VectorWalker(Protocol):
    """The walker side of the lockstep path (see the module docstring)."""

    models: list[mujoco.MjModel]
    noise_mask: np.ndarray
    push_body: int

    def initialize(self, batch: mjbatch.Batch) -> None: ...

    def control(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray: ...

    def after_step(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray: ...

    def step_count(self, ids: np.ndarray) -> np.ndarray: ...

    def abort(self, ids: np.ndarray, message: str) -> None: ...

    def results(self) -> list[RolloutResult]: ...


Factory = Callable[[Sequence[Scenario]], VectorWalker]
# the walkers with a lockstep path: walker name -> factory (a static table; tests and plug-ins
# add theirs with ``register``)
BATCH_WALKERS: dict[str, Factory] = {
    "rimless-wheel": batch_rimless_wheel.vector_walker,
    "biped": batch_semicircular_biped.vector_walker,
    "ball-walker": batch_ball_walker.vector_walker,
}
# walkers whose lockstep path runs only some of their scenarios: name -> why a scenario cannot
# run on it (None: it can)
BATCH_LIMITS: dict[str, Callable[[Scenario], str | None]] = {
    "ball-walker": batch_ball_walker.unsupported
}


def register(walker: str, factory: Factory) -> None:
    """Register a walker's lockstep hook."""
    BATCH_WALKERS[walker] = factory


def supports(walker: str) -> bool:
    """Whether ``walker`` has a lockstep batched path."""
    return walker in BATCH_WALKERS


def unsupported(scenario: Scenario) -> str | None:
    """Why ``scenario`` cannot run on the lockstep path (None: it can)."""
    if not supports(scenario.walker):
        return f"walker '{scenario.walker}' has no lockstep batched path"
    limit = BATCH_LIMITS.get(scenario.walker)
    return None if limit is None else limit(scenario)


class _Noise:
    """Per-scenario Gaussian noise, drawn in blocks of NOISE_BLOCK control periods.

    A generator's stream does not depend on how it is chunked, so the values are those of one
    ``standard_normal(nu)`` call per control period; rows with sigma = 0 draw nothing.
    """

    def __init__(self, scenarios: Sequence[Scenario], nu: int) -> None:
        n = len(scenarios)
        self.sigma = np.array([s.noise_sigma for s in scenarios], dtype=float)
        self.rngs = [np.random.default_rng(s.seed) for s in scenarios]
        self.nu = nu
        self.noisy = np.flatnonzero(self.sigma > 0)
        self.slot = np.full(n, -1)  # row -> its block in self.blocks (noisy rows only)
        self.slot[self.noisy] = np.arange(self.noisy.size)
        self.blocks = np.zeros((self.noisy.size, NOISE_BLOCK, nu))
        self.pos = np.full(n, NOISE_BLOCK)  # next unused draw of each row's block

    def draw(self, ids: np.ndarray) -> np.ndarray:
        """(len(ids), nu) noise for one control period of the rows ``ids`` (0 where sigma 0)."""
        out = np.zeros((len(ids), self.nu))
        if self.noisy.size == 0:
            return out
        mask = self.sigma[ids] > 0
        rows = ids[mask]
        for i in rows[self.pos[rows] == NOISE_BLOCK]:
            self.blocks[self.slot[i]] = self.rngs[i].standard_normal((NOISE_BLOCK, self.nu))
            self.pos[i] = 0
        out[mask] = self.sigma[rows, None] * self.blocks[self.slot[rows], self.pos[rows]]
        self.pos[rows] += 1
        return out


def run_lockstep(
    scenarios: Sequence[Scenario],
    factory: Factory,
    nthread: int = 0,
    max_physics_steps: int | None = None,
    stats: dict[str, float] | None = None,
) -> list[RolloutResult]:
    """Run scenarios of one walker in lockstep; results in scenario order.

    nthread: MuJoCo batch threads (0: one per CPU; results do not depend on it).
    max_physics_steps: stop after this many lockstep physics steps (benchmarks).
    stats: if given, filled with 'physics_steps' (row-steps taken), 'wall_s' and 'loop_s'
        (the stepping loop, without building the plants).
    """
    t0 = time.perf_counter()
    walker = factory(scenarios)
    if hasattr(walker, "run_rows"):  # a compiled row-by-row path (see the module docstring)
        results = walker.run_rows(max_physics_steps, stats)
        if stats is not None:
            stats["wall_s"] = time.perf_counter() - t0
        return results
    models = walker.models
    t_setup = time.perf_counter()
    n = len(scenarios)
    batch = mjbatch.Batch(models[0], n, nthread=nthread, persistent=True)
    batch.set_models(list(models))
    walker.initialize(batch)
    ctrl = batch.bind("ctrl")
    xfrc = batch.bind("xfrc_applied")
    nu = ctrl.shape[1]
    noise = _Noise(scenarios, nu)
    mask = np.asarray(walker.noise_mask, dtype=float)
    dt = np.array([m.opt.timestep for m in models])
    push_step = np.array([s.push.step if s.push else -1 for s in scenarios])
    push_force = np.array([s.push.impulse if s.push else 0.0 for s in scenarios]) / dt
    pushed = push_step < 0
    body = int(walker.push_body)
    every = max(1, int(getattr(walker, "control_every", 1)))
    walker_periods = bool(getattr(walker, "walker_periods", False))
    acc_rows = getattr(walker, "acc_rows", None)
    alive = ~np.asarray(getattr(walker, "initially_done", np.zeros(n, dtype=bool)), dtype=bool)
    k = 0
    row_steps = 0
    step_s = 0.0
    ids = np.flatnonzero(alive)
    unpushed = ids[~pushed[ids]]  # rows whose push is still to come
    while ids.size:
        out = walker.control(batch, ids) if walker_periods or k % every == 0 else None
        if out is not None:
            rows, u = out if walker_periods else (ids, out)
            if rows.size:
                if noise.noisy.size:
                    u = u + noise.draw(rows) * mask
                ctrl[rows] = u
        fire = unpushed
        if fire.size:
            fire = fire[alive[fire]]
            fire = fire[walker.step_count(fire) >= push_step[fire]]
            if fire.size:
                xfrc[fire, body, 0] = push_force[fire]
                pushed[fire] = True
                unpushed = unpushed[~pushed[unpushed]]
        stage = int(getattr(walker, "step_stage", 0))  # e.g. mjSTAGE_VEL: fields of the new state
        nstep = int(getattr(walker, "substeps", 1))
        t_step = time.perf_counter()
        if acc_rows is None:
            calls = [(ids, stage)]
        else:
            acc = np.asarray(acc_rows(ids), dtype=bool)
            calls = [(ids[~acc], stage), (ids[acc], _ACC)]
        failed = False
        for rows, row_stage in calls:
            if rows.size == 0:
                continue
            try:
                batch.step(None if rows.size == n else rows, nstep=nstep, stage=row_stage)
            except mjbatch.SimulationError as exc:
                bad = np.asarray(exc.ids, dtype=int)
                walker.abort(bad, batch.error(int(bad[0])) or str(exc))
                alive[bad] = False
                failed = True
        step_s += time.perf_counter() - t_step
        if failed:
            ids = ids[alive[ids]]
        if fire.size:
            xfrc[fire, body, 0] = 0.0
        row_steps += ids.size * nstep
        finished = np.asarray(walker.after_step(batch, ids), dtype=bool)
        if finished.any():
            alive[ids[finished]] = False
            ids = ids[~finished]
        k += nstep
        if max_physics_steps is not None and k >= max_physics_steps:
            break
    if stats is not None:
        stats["physics_steps"] = float(row_steps)
        stats["wall_s"] = time.perf_counter() - t0
        stats["loop_s"] = time.perf_counter() - t_setup
        stats["step_s"] = step_s  # inside Batch.step
        stats["probe_s"] = float(getattr(walker, "probe_s", 0.0))  # MuJoCo calls of control
        if hasattr(walker, "event_s"):  # the walker's scalar event path (materialized rows)
            stats["event_s"] = float(walker.event_s)
    return walker.results()


def run_single(scenario: Scenario, nthread: int = 1) -> RolloutResult:
    """One scenario through the lockstep path (a batch of one): the reference 'alone' run."""
    if not supports(scenario.walker):
        raise BallwalkError(f"walker '{scenario.walker}' has no lockstep batched path")
    return run_lockstep([scenario], BATCH_WALKERS[scenario.walker], nthread)[0]
