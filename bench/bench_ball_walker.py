"""Ball walker in MuJoCo: throughput with the full controller against raw mj_step, and the
time of one Section V reset.

Prints physics steps per second of a kinematic-swing rollout (observer, LQR, monitor, impacts
every T) and of raw ``mj_step`` on the same compiled model from the same initial state
(constant static-support ctrl, C loop ``mj_step(m, d, n)``), their ratio (target >= 0.5), and
the wall time of one reset (IK + QP (41)) when the theory module provides it.

    python bench/bench_ball_walker.py [--steps 10] [--swing kinematic|contact]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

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
    args = ap.parse_args()
    # kinematic swing on the paper-literal plan (the bounded plan falls in step 0, see README)
    scenario = Scenario(
        "ball-walker",
        steps=args.steps,
        options={"swing": args.swing, "bounded": args.swing == "contact"},
    )
    setup = setup_for(scenario)
    opts, plant, theory = setup.options, setup.plant, setup.theory
    if theory.x0 is None:
        raise SystemExit("no exact gait in the plan: nothing to benchmark")
    full, raw, resets = [], [], []
    for _ in range(args.repeat):
        run = BallWalkerRun(plant, theory, opts)
        t0 = time.perf_counter()
        res = run.run()
        wall = time.perf_counter() - t0
        n = res.summary["physics_steps"]
        full.append(n / wall)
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
            t0 = time.perf_counter()
            mujoco.mj_step(base.m, base.d, chunk)
            elapsed += time.perf_counter() - t0
            ncon.append(base.d.ncon)
        raw.append(max(1, n // chunk) * chunk / elapsed)
    f, r = float(np.median(full)), float(np.median(raw))
    print(f"status of the benchmarked rollout: {res.status} ({len(res.steps)} steps)")
    print(f"full controller: {f:,.0f} physics steps/s")
    print(f"raw mj_step:     {r:,.0f} physics steps/s (contacts at chunk end: {ncon[-1]})")
    print(f"ratio full/raw:  {f / r:.3f}  (target >= 0.5)")
    if resets:
        print(
            f"one reset (IK + QP (41)): median {1e3 * float(np.median(resets)):.2f} ms "
            f"over {len(resets)} resets"
        )
    else:
        print("one reset: not run (reset off or unavailable)")


if __name__ == "__main__":
    main()
