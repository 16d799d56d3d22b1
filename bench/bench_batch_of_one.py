"""Is "the single run path a batch of one" affordable? One scenario through the walker's own loop
(``run_scenario``) against the lockstep path with a batch of one (``sim.batch.run_single``).

Both give bit-identical step logs (checked here and in tests/test_sweep_rimless.py); this prints
the wall time of each, interleaved over ``--repeat`` runs, and the ratio single / batch-of-one
(the batch of one's speed as a fraction of the single loop's).

    python bench/bench_batch_of_one.py [--walker rimless-wheel] [--steps 30] [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from ballwalk_sim import walkers
from ballwalk_sim.jsonio import dumps
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.scenario import Scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walker", default="rimless-wheel", choices=sorted(batch_mod.BATCH_WALKERS))
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    scenario = Scenario(args.walker, steps=args.steps, seed=1, noise_sigma=0.05)
    walker = walkers.get(args.walker)
    single_s, batch_s = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        alone = walker.run_scenario(scenario)
        single_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        one = batch_mod.run_single(scenario)
        batch_s.append(time.perf_counter() - t0)
        if dumps(alone.steps) != dumps(one.steps):
            raise SystemExit("the two paths' step logs differ")
    s, b = statistics.median(single_s), statistics.median(batch_s)
    print(f"{args.walker}, {args.steps} steps, median of {args.repeat}:")
    print(f"  single loop  {s:.3f} s")
    print(f"  batch of one {b:.3f} s")
    print(f"  speed of the batch of one / single loop: {s / b:.2f}")


if __name__ == "__main__":
    main()
