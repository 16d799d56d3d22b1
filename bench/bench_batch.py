"""Batched closed-loop throughput against raw open-loop mujoco.rollout and the single path.

For every walker with a lockstep batched path (sim/batch.py) this prints, in physics steps
per second (one step = one mj_step of one simulation):

  closed      the lockstep closed-loop batch (controller in numpy, events, noise; the ball
              walker's and the rimless wheel's rows in their compiled loops, one row after
              another, each for the same number of physics steps)
  raw         open-loop ``mujoco.rollout`` of the same model, batch size and thread count
  ratio       closed / raw (target >= 0.8)
  single      the walker's own one-scenario path (``run_scenario``), same scenarios
  speed-up    closed / single

    python bench/bench_batch.py [--batch 64] [--threads 2] [--steps 4000] [--walker NAME]
                                [--clock wall|cpu]

The biped's batch is its compiled single loop run row by row (``biped_rows``: one thread,
10400 steps = two impacts per row; the closed-loop rate against ``mujoco.rollout`` of as many
physics steps per row).

The ball walker runs its sweeps' walking configuration (kinematic swing, the paper-literal plan,
speed correction) for 5000 lockstep steps (two steps of T = 0.5 s: two support exchanges with
the Section V reset per row); its rows run in its compiled stance loop, row by row each step
(sim/batch_ball_walker.py, no mujoco.batch). Its raw rollout replays the closed loop's own
control periods (each from its recorded state and warm start, ctrl and eq_active held for the
period, on the row's model): the same physics steps, open loop (from the start state with a
held control the walker falls, into a costlier contact state than walking). Its single path
is ``BallWalkerRun.run`` timed alone (``mujoco_rollout`` of a prepared setup). It prints the
Section V resets' share of the loop (Python QPs, once per step and row).

A controller that evaluates MuJoCo's forward dynamics itself (the rimless wheel's two
forward probes whenever it recomputes the torque) costs physics time that raw open-loop
stepping does not spend; the script prints the share of the loop spent inside MuJoCo and the
ratio with the probes' time taken out, i.e. the overhead of the batching machinery alone.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: avoid thread contention
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import time
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout

from ballwalk_sim import walkers
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.scenario import Scenario

SCENARIO_OPTIONS = {
    "rimless-wheel": {"tset": 0.7},
    "biped": {"tset": 0.7},
    # the walking configuration of scripts/sweeps/ball_walker_*.toml
    "ball-walker": {"swing": "kinematic", "bounded": False, "speed_correction": True},
}
# lockstep physics steps per walker unless --steps: the ball walker's 5000 are two steps of
# T = 0.5 s (two support exchanges with the Section V reset, as often as in its sweeps)
DEFAULT_STEPS = {"ball-walker": 5000, "biped": 10_400}  # the biped's: two impacts (T_set 0.7 s)


def scenarios_for(walker: str, n: int, steps: int) -> list[Scenario]:
    opts = SCENARIO_OPTIONS.get(walker, {})
    return [
        Scenario(walker, steps=steps, seed=i, noise_sigma=0.05, options=dict(opts))
        for i in range(n)
    ]


# the clock of every rate: wall time, or with --clock cpu this process's CPU time (with
# --threads 1 all the work is this thread's; on a loaded machine it leaves out the waits)
CLOCK = time.perf_counter


def closed_loop(scenarios: list[Scenario], nthread: int, iters: int) -> dict[str, float]:
    """Lockstep closed loop for ``iters`` physics steps; throughput of the loop (no setup),
    and the walker's own ``timings`` (s, wall) where it keeps them."""
    stats: dict[str, float] = {}
    made = []
    setup = [0.0]

    def factory(group):
        t0 = CLOCK()
        made.append(batch_mod.BATCH_WALKERS[scenarios[0].walker](group))
        setup[0] += CLOCK() - t0
        return made[-1]

    t0 = CLOCK()
    batch_mod.run_lockstep(
        scenarios, factory, nthread=nthread, max_physics_steps=iters, stats=stats
    )
    loop = stats["loop_s"] if CLOCK is time.perf_counter else CLOCK() - t0 - setup[0]
    stats["rate"] = stats["physics_steps"] / loop
    stats.update(getattr(made[0], "timings", {}))
    return stats


# walkers whose raw rollout replays the closed loop's own control periods (the ball walker:
# open-loop stepping from its start state would fall, a costlier contact state than walking)
REPLAY = {"ball-walker"}
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_INPUT = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE


def _components(model: mujoco.MjModel, spec: int, part: int) -> np.ndarray:
    """Indices of the components ``part`` inside a state vector of ``spec`` (mj_getState
    orders the components by their bit)."""
    idx, pos = [], 0
    for comp in sorted(int(c) for c in mujoco.mjtState.__members__.values()):
        if comp & (comp - 1) or not spec & comp:
            continue  # a combination, or not in spec
        size = mujoco.mj_stateSize(model, comp)
        if part & comp:
            idx.extend(range(pos, pos + size))
        pos += size
    return np.array(idx, dtype=int)


def recorded_periods(scenarios: list[Scenario], iters: int) -> dict[str, Any]:
    """The ball walker's control periods over its first ``iters`` physics steps per row: each
    period's state at its start (mjSTATE_FULLPHYSICS and the warm start), its input (the
    period's ctrl and eq_active) and its model, for an open-loop replay of the same physics
    steps (``replay_rollout``). Recorded on the per-period Python API
    (``BallWalkerRun.control_period``: the compiled loop's physics, bit for bit)."""
    from ballwalk_sim.sim.ball_walker import BallWalkerRun
    from ballwalk_sim.sim.ball_walker_setup import setup_for

    rows: dict[str, list] = {"state": [], "warmstart": [], "input": [], "model": []}
    nstep = 1
    for s in scenarios:
        su = setup_for(s)
        run = BallWalkerRun(su.plant, su.theory, su.options)
        m, d, nstep = run.m, run.d, run.nsub
        full = np.empty(mujoco.mj_stateSize(m, _FULL))
        inp = np.empty(mujoco.mj_stateSize(m, _INPUT))
        x, steps, i = run.begin(), 0, 0
        while steps < iters:
            st = run.start_step(i, x)
            run.monitor.start(float(d.time))
            for k in range(run.n_ctrl):
                mujoco.mj_getState(run.m, d, full, _FULL)
                warm = d.qacc_warmstart.copy()
                if run.control_period(i, k, (k + 1) / run.n_ctrl) is not None:
                    break
                mujoco.mj_getState(run.m, d, inp, _INPUT)
                rows["state"].append(full.copy())
                rows["warmstart"].append(warm)
                rows["input"].append(inp.copy())
                rows["model"].append(run.m)
                steps += nstep
            else:
                mujoco.mj_step1(run.m, d)
                rec, end = run.finish_step(st)
                i += 1
                if end is None:
                    x = rec.x_plus
                    continue
            break
    out: dict[str, Any] = {k: [np.array(rows[k])] for k in ("state", "warmstart", "input")}
    out.update(model=rows["model"], nstep=nstep)
    return out


def replay_rollout(periods: dict[str, Any], nthread: int) -> float:
    """Open-loop ``mujoco.rollout`` of the recorded control periods: each from its state and
    warm start, its input held for the period's physics steps, on its row's model (its swing
    targets, eq_data, as the run left them); physics steps per second."""
    models, nstep = periods["model"], periods["nstep"]
    state0 = np.concatenate(periods["state"])
    control = np.concatenate(periods["input"])[:, None, :]
    warm = np.concatenate(periods["warmstart"])
    datas = [mujoco.MjData(models[0]) for _ in range(max(1, nthread))]
    out = np.empty((len(models), nstep, mujoco.mj_stateSize(models[0], _FULL)))
    kw: dict[str, Any] = {"control_spec": int(_INPUT), "nstep": nstep}
    rollout.rollout(  # warm up the pool
        models[:10], datas, state0[:10], control[:10], initial_warmstart=warm[:10], **kw
    )
    t0 = CLOCK()
    rollout.rollout(models, datas, state0, control, initial_warmstart=warm, state=out, **kw)
    return len(models) * nstep / (CLOCK() - t0)


def start_state(walker) -> np.ndarray:
    """mjSTATE_FULLPHYSICS of the first row's start (the raw rollout starts there)."""
    model = walker.models[0]
    state0 = np.zeros(mujoco.mj_stateSize(model, _FULL))
    if hasattr(walker, "run_rows"):  # the rimless wheel's rows: its post-impact start
        from ballwalk_sim.sim.rimless_wheel_rollout import wheel_sim

        _, plant, controller, start = walker.parts[0]
        sim = wheel_sim(plant, controller)
        sim.set_post_impact(start)
        mujoco.mj_getState(model, sim.data, state0, _FULL)
        return state0
    b = mujoco.batch.Batch(model, 1, nthread=0, persistent=True)
    b.set_models([model])
    walker.initialize(b)
    mujoco.mj_getState(model, b.get_data(0), state0, _FULL)
    return state0


def raw_rollout(
    model: mujoco.MjModel, n: int, nthread: int, iters: int, state0: np.ndarray
) -> float:
    datas = [mujoco.MjData(model) for _ in range(max(1, nthread))]
    control = np.zeros((n, iters, model.nu))
    initial = np.tile(state0, (n, 1))
    rollout.rollout(model, datas, initial, control[:, :10])  # warm up the pool
    t0 = CLOCK()
    rollout.rollout(model, datas, initial, control)
    return n * iters / (CLOCK() - t0)


def single_path(scenarios: list[Scenario], sim_time: float) -> float:
    """Physics steps per second of the walker's own one-scenario loop.

    Rimless wheel: ``WheelSim.run`` timed alone (the start speed, a scipy fixed point, is
    computed once outside the timing); biped: ``BipedSim.run`` timed alone (set up by the
    rollout's own parts); other walkers: ``run_scenario`` as a whole.
    """
    name = scenarios[0].walker
    if name == "biped":
        from ballwalk_sim.sim import semicircular_biped_rollout as br

        steps, wall = 0.0, 0.0
        for s in scenarios:
            _, plant, controller, start = br.scenario_parts(s)
            sim = br.biped_sim(plant, controller, False, s.noise_sigma, s.seed, s.push)
            br.start_sim(sim, start)
            t0 = CLOCK()
            sim.run(s.steps)
            wall += CLOCK() - t0
            steps += sim.k
        return steps / wall
    if name == "rimless-wheel":
        from ballwalk_sim.control.rimless_wheel import load_controller_spec
        from ballwalk_sim.params import rimless_wheel as rw
        from ballwalk_sim.sim.rimless_wheel_rollout import build_sim
        from ballwalk_sim.theory.rimless_wheel_reference import start_speed

        nominal = rw.load()
        spec = load_controller_spec(None, None, scenarios[0].options.get("tset"))
        v = start_speed(rw.wheel_params(nominal), spec.tset)
        steps, wall = 0.0, 0.0
        for s in scenarios:
            sim = build_sim(nominal, spec, noise_sigma=s.noise_sigma, seed=s.seed)
            sim.set_post_impact(v)
            t0 = CLOCK()
            sim.run(s.steps)
            wall += CLOCK() - t0
            steps += sim.data.time / nominal.model.opt.timestep
        return steps / wall
    if name == "ball-walker":
        from ballwalk_sim.sim.ball_walker_setup import mujoco_rollout, setup_for

        steps, wall = 0.0, 0.0
        for s in scenarios:
            setup = setup_for(s)  # plant, K and the plan: outside the timing
            t0 = CLOCK()
            res = mujoco_rollout(setup)  # BallWalkerRun.run
            wall += CLOCK() - t0
            steps += res.summary["physics_steps"]
        return steps / wall
    module = walkers.get(name)
    steps, wall = 0.0, 0.0
    for s in scenarios:
        t0 = CLOCK()
        res = module.run_scenario(s)
        dt = CLOCK() - t0
        if "physics_steps" in res.summary:
            steps += res.summary["physics_steps"]
            wall += dt
            continue
        last = res.steps[-1].to_json() if res.steps else {}
        if res.status != "ok" or "t_impact" not in last:
            continue  # a failed run's length is unknown here: leave it out
        steps += last["t_impact"] / module.make_plant(s).model.opt.timestep
        wall += dt
    return steps / wall if wall else float("nan")


def biped_rows(args: argparse.Namespace) -> None:
    """The biped's batch runs its compiled single loop row by row on one thread
    (sim/batch_semicircular_biped.py) against ``mujoco.rollout`` of as many physics steps
    per row from the first row's start state, one thread."""
    from ballwalk_sim.sim import semicircular_biped_rollout as br

    iters = args.steps or DEFAULT_STEPS["biped"]
    scen = scenarios_for("biped", args.batch, steps=10_000)
    _, plant, controller, start = batch_mod.BATCH_WALKERS["biped"](scen[:1]).parts[0]
    sim = br.biped_sim(plant, controller, False, 0.0, 0, None)
    br.start_sim(sim, start)
    state0 = np.zeros(mujoco.mj_stateSize(plant.model, _FULL))
    mujoco.mj_getState(plant.model, sim.d, state0, _FULL)
    closed, raw = 0.0, 0.0
    for _ in range(args.rounds):  # interleaved rounds, best of each
        closed = max(closed, closed_loop(scen, 1, iters)["rate"])
        raw = max(raw, raw_rollout(plant.model, args.batch, 1, iters, state0))
    print(
        f"biped: batch {args.batch}, 1 thread, {iters} steps (two impacts per row), "
        f"best of {args.rounds} interleaved rounds, {args.clock} clock"
    )
    print(f"  closed loop, row by row {closed:11.0f} steps/s   (the compiled single loop)")
    print(f"  raw mujoco.rollout     {raw:12.0f} steps/s")
    print(f"  ratio closed/raw       {closed / raw:12.3f}   (target >= 0.8)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=None, help="lockstep physics steps (4000)")
    ap.add_argument("--single", type=int, default=2, help="scenarios for the single path")
    ap.add_argument("--walker", default=None)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved repetitions (best kept)")
    ap.add_argument(
        "--clock", choices=("wall", "cpu"), default="wall", help="cpu: process CPU time"
    )
    args = ap.parse_args()
    if args.clock == "cpu":
        global CLOCK
        CLOCK = time.process_time
    names = [args.walker] if args.walker else list(walkers.available())
    for name in names:
        if not batch_mod.supports(name):
            rates = [
                single_path(scenarios_for(name, args.single, steps=3), 3.0)
                for _ in range(args.rounds)
            ]
            single = max((r for r in rates if r == r), default=float("nan"))
            rate = "n/a (its runs did not finish)" if single != single else f"{single:.0f} steps/s"
            print(f"{name}: no lockstep batched path; single-rollout path {rate}")
            continue
        if name == "biped":
            biped_rows(args)
            continue
        iters = args.steps or DEFAULT_STEPS.get(name, 4000)
        scen = scenarios_for(name, args.batch, steps=10_000)
        periods = recorded_periods(scen, iters) if name in REPLAY else None
        if periods is None:
            walker = batch_mod.BATCH_WALKERS[name](scen[:1])
            model = walker.models[0]
            state0 = start_state(walker)
        # interleaved rounds, best of each: the machine is shared, load comes and goes
        best: dict[str, Any] = {"closed": None, "raw": 0.0, "single": 0.0}
        for _ in range(args.rounds):
            st = closed_loop(scen, args.threads, iters)
            if best["closed"] is None or st["rate"] > best["closed"]["rate"]:
                best["closed"] = st
            raw = (
                replay_rollout(periods, args.threads)
                if periods is not None
                else raw_rollout(model, args.batch, args.threads, iters, state0)
            )
            best["raw"] = max(best["raw"], raw)
            best["single"] = max(
                best["single"], single_path(scenarios_for(name, args.single, steps=3), 3.0)
            )
        st, raw, single = best["closed"], best["raw"], best["single"]
        closed = st["rate"]
        loop, step_s, probe_s = st["loop_s"], st.get("step_s", 0.0), st.get("probe_s", 0.0)
        print(
            f"{name}: batch {args.batch}, {args.threads} thread(s), {iters} steps, "
            f"best of {args.rounds} interleaved rounds, {args.clock} clock"
        )
        print(f"  closed-loop lockstep   {closed:12.0f} steps/s")
        print(f"  raw mujoco.rollout     {raw:12.0f} steps/s")
        print(f"  single-rollout path    {single:12.0f} steps/s")
        print(f"  ratio closed/raw       {closed / raw:12.3f}   (target >= 0.8)")
        if step_s > 0:
            print(
                f"  time inside MuJoCo     {(step_s + probe_s) / loop:12.3f}   (Batch.step "
                f"{step_s / loop:.3f} + the controller's forward probes {probe_s / loop:.3f})"
            )
            print(
                f"  ratio without probes   {closed / raw * loop / (loop - probe_s):12.3f}   "
                "(closed/raw with the probes' physics time taken out)"
            )
        else:
            print("  rows stepped by the walker's own compiled loop (no mujoco.batch)")
        if "event_s" in st:
            print(
                f"  walker's own events    {st['event_s'] / loop:12.3f}   (rows materialized "
                "with get_data for the single path's event code; the rest is numpy and engine)"
            )
        print(f"  speed-up vs single     {closed / single:12.2f}x")
        if "reset_s" in st:  # the walker's own timings: the Section V resets' share
            print(f"  Section V resets       {st['reset_s'] / loop:12.3f}   of the loop (wall)")


if __name__ == "__main__":
    main()
