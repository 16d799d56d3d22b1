"""What MuJoCo alone allows the biped's lockstep batch: its calls per row-step against raw
open-loop ``mujoco.rollout`` of the same model, with no Python between them.

Prints CPU microseconds per row-step (one physics step of one simulation; CPU time, so a
shared machine's load counts less than in wall time) and the ceilings they put on the
closed-loop ratio closed/raw of ``bench_batch.py``:

  raw        ``mujoco.rollout`` from a walking state (one MjData, one thread)
  step       ``Batch.step(stage=mjSTAGE_VEL)`` of the persistent batch the closed loop uses
  today      step + the controller's two forward probes (torque 0 and 1 N m), each a full
             ``Batch.forward`` (collision included; the single path's skip to the
             acceleration stage, which the batch API cannot)
  held       step at mjSTAGE_ACC (its trailing mj_forward at the held torque as the first
             probe, as the rimless wheel's controller does) + one forward: one probe less

    python bench/bench_batch_ceiling.py [--batch 64] [--rounds 7]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import batch as mjbatch
from mujoco import rollout

from ballwalk_sim.sim import batch_semicircular_biped
from ballwalk_sim.sim.scenario import Scenario

VEL, ACC = mujoco.mjtStage.mjSTAGE_VEL, mujoco.mjtStage.mjSTAGE_ACC


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (best kept)")
    args = ap.parse_args()
    n = args.batch
    scenarios = [
        Scenario("biped", steps=10_000, seed=i, noise_sigma=0.05, options={"tset": 0.7})
        for i in range(n)
    ]
    walker = batch_semicircular_biped.vector_walker(scenarios)
    model = walker.models[0]
    batch = mjbatch.Batch(model, n, nthread=1, persistent=True)
    batch.set_models(walker.models)
    walker.initialize(batch)  # the start states, just after an impact
    ctrl = batch.bind("ctrl")
    start = batch.state.copy()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, batch.get_data(0), state0, spec)
    datas = [mujoco.MjData(model)]
    raw_steps = 20

    def raw() -> None:
        rollout.rollout(model, datas, np.tile(state0, (n, 1)), np.full((n, raw_steps, 1), 0.3))

    def step() -> None:
        batch.step(stage=VEL)

    def today() -> None:
        batch.step(stage=VEL)
        ctrl[:, 0] = 0.0
        batch.forward()
        ctrl[:, 0] = 1.0
        batch.forward()
        ctrl[:, 0] = 0.3

    def held() -> None:
        batch.step(stage=ACC)
        ctrl[:, 0] = 1.3
        batch.forward()
        ctrl[:, 0] = 0.3

    cases = {"raw": (raw, 5, raw_steps), "step": (step, 100, 1)}
    cases |= {"today": (today, 100, 1), "held": (held, 100, 1)}
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(args.rounds):
        for name, (f, reps, per) in cases.items():
            batch.state[:] = start
            batch.forward(stage=VEL)
            t0 = time.process_time()
            for _ in range(reps):
                f()
            best[name] = min(best[name], (time.process_time() - t0) / (reps * per * n) * 1e6)
    print(f"biped, batch {n}, 1 thread, best of {args.rounds} rounds (CPU us per row-step)")
    for name in cases:
        ceiling = best["raw"] / best[name]
        print(f"  {name:6s} {best[name]:7.2f} us   ceiling of closed/raw {ceiling:.3f}")


if __name__ == "__main__":
    main()
