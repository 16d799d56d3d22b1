"""Ball walker in MuJoCo: throughput with the full controller against raw mj_step, and the
time of one Section V reset.

Prints physics steps per second of a rollout with the full controller (either swing mode:
the single support is one compiled loop a step, ``sim.ball_walker_loop`` (kinematic) or
``sim.ball_walker_contact_loop`` (contact: observer, LQR, monitor, swing servo, touchdown
detection); the support exchange, the reset and the touchdown location in Python), of raw
``mj_step`` on the same compiled model from the same initial state (constant static-support
ctrl, C loop ``mj_step(m, d, n)``) and of open-loop ``mujoco.rollout`` (one thread) of the
same chunks, measured in the same run; the ratios (target >= 0.5 of raw ``mj_step``), the
single support's own rate (the exchanges' time left out) and the wall time of one reset
(IK + QP (41)).

The kinematic swing walks the paper's walker on the paper-literal plan (the bounded plan
falls in step 0, see README); the contact swing its operating point
(``analysis.ball_walker_validation.CONTACT_POINT``: long-sole, 0.1 rad/s, T 0.6 s, bounded
plan, reset on), nominal.

    python bench/bench_ball_walker.py [--steps 10] [--swing kinematic|contact] [--clock cpu]

``--clock cpu`` times with this process's CPU time (all the work is one thread's): on a loaded
machine it leaves out the waits for a core.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one thread: the CPU clock is its time
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout

from ballwalk_sim.analysis.ball_walker_validation import CASES, CONTACT_POINT, point_scenario
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.sim.scenario import Scenario


def raw_start(plant, theory, opts) -> BallWalkerRun:
    """A run placed at the plan's initial state with the static leg force (no controller):
    the state raw ``mj_step`` is timed from (same model, contacts and locks as the rollout)."""
    base = BallWalkerRun(plant, theory, opts)
    base.hip_lock = 0.0
    base.set_stance(0)
    base.place(0, theory.x0, np.array([0.0, theory.p_plant.r0]), 0.0)
    base.lqr.apply(base.d, 0, np.zeros(2))
    return base


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--swing", default="kinematic")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    args = ap.parse_args()
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    if args.swing == "contact":
        scenario = point_scenario(CONTACT_POINT, CASES[0], True, args.steps)
    else:  # the paper-literal plan (the bounded plan falls in step 0, see README)
        scenario = Scenario(
            "ball-walker", steps=args.steps, options={"swing": "kinematic", "bounded": False}
        )
    setup = setup_for(scenario)
    opts, plant, theory = setup.options, setup.plant, setup.theory
    if theory.x0 is None:
        raise SystemExit("no exact gait in the plan: nothing to benchmark")
    full, raw, roll, stance, resets = [], [], [], [], []
    _FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
    _INPUT = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE
    for _ in range(args.repeat):
        run = BallWalkerRun(plant, theory, opts)
        stance_s = [0.0]
        owner = run.contact if args.swing == "contact" else run
        name = "phase" if args.swing == "contact" else "stance_phase"
        phase = getattr(owner, name)

        def timed(step, phase=phase, acc=stance_s):
            t = clock()
            out = phase(step)
            acc[0] += clock() - t
            return out

        setattr(owner, name, timed)
        t0 = clock()
        res = run.run()
        wall = clock() - t0
        n = res.summary["physics_steps"]
        full.append(n / wall)
        stance.append(n / stance_s[0])
        resets += [w for s in res.timing_json()["steps"] if (w := s.get("reset_wall_s"))]
        # raw mj_step on the same model, same contacts and locks: from the plan's initial
        # state with the static leg force, in 0.1 s chunks (before the uncontrolled walker
        # drifts off its contacts), restarting each chunk from that state
        base = raw_start(plant, theory, opts)
        q0, v0, chunk = base.d.qpos.copy(), base.d.qvel.copy(), 500
        ncon = []
        elapsed = 0.0
        for _ in range(max(1, n // chunk)):
            base.d.qpos[:], base.d.qvel[:] = q0, v0
            base.d.time = 0.0
            mujoco.mj_forward(base.m, base.d)
            t0 = clock()
            mujoco.mj_step(base.m, base.d, chunk)
            elapsed += clock() - t0
            ncon.append(base.d.ncon)
        raw.append(max(1, n // chunk) * chunk / elapsed)
        # the same chunks through mujoco.rollout (one thread, open loop, ctrl and eq_active
        # held)
        nchunk = max(1, n // chunk)
        base.d.qpos[:], base.d.qvel[:] = q0, v0
        base.d.time = 0.0
        mujoco.mj_forward(base.m, base.d)
        s0 = np.empty(mujoco.mj_stateSize(base.m, _FULL))
        u0 = np.empty(mujoco.mj_stateSize(base.m, _INPUT))
        mujoco.mj_getState(base.m, base.d, s0, _FULL)
        mujoco.mj_getState(base.m, base.d, u0, _INPUT)
        init = np.tile(s0, (nchunk, 1))
        ctrl = np.tile(u0, (nchunk, chunk, 1))
        kw = {"control_spec": int(_INPUT)}
        datas = [mujoco.MjData(base.m)]
        rollout.rollout(base.m, datas, init[:1], ctrl[:1, :10], **kw)  # warm up
        t0 = clock()
        rollout.rollout(base.m, datas, init, ctrl, **kw)
        roll.append(nchunk * chunk / (clock() - t0))
    f, r = float(np.median(full)), float(np.median(raw))
    ro, sl = float(np.median(roll)), float(np.median(stance))
    print(f"swing {args.swing}, variant {scenario.variant}, {args.steps} steps")
    print(f"status of the benchmarked rollout: {res.status} ({len(res.steps)} steps)")
    print(f"clock: {args.clock}, median of {args.repeat} repeats")
    print(f"full controller:  {f:,.0f} physics steps/s")
    print(f"single support:   {sl:,.0f} physics steps/s (the support exchanges left out)")
    print(f"raw mj_step:      {r:,.0f} physics steps/s (contacts at chunk end: {ncon[-1]})")
    print(f"mujoco.rollout:   {ro:,.0f} physics steps/s (the same chunks, one thread)")
    print(f"ratio full/raw:   {f / r:.3f}  (target >= 0.5); full/rollout {f / ro:.3f}")
    print(f"ratio stance/raw: {sl / r:.3f}")
    if resets:
        print(
            f"one reset (IK + QP (41)): median {1e3 * float(np.median(resets)):.2f} ms "
            f"over {len(resets)} resets"
        )
    else:
        print("one reset: not run (reset off or unavailable)")


if __name__ == "__main__":
    main()
