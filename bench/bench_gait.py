"""Gait-optimizer wall time: 100 random starts of (33) at T = 0.5 s, 0.2 rad/s, bounded and
unbounded, on ``--workers`` processes (default 2). Target: < 10 s per 100 starts.

Prints the wall time per plan, its ratio to the 10 s target, and the ratio of the joint
Gauss-Newton formulation to SLSQP on the same starts (``--compare N`` starts, 0 to skip).
"""

from __future__ import annotations

import argparse
import time

from ballwalk_sim.theory.ball_walker.gait import GaitProblem, plan_gait
from ballwalk_sim.theory.ball_walker.gait_sqp import random_starts
from ballwalk_sim.theory.ball_walker.params import nominal_params
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

TARGET_S = 10.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--starts", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--compare", type=int, default=4, help="starts for the SLSQP comparison")
    args = ap.parse_args()
    p = nominal_params()
    spec = load_controller_spec()
    for bounded in (True, False):
        t0 = time.perf_counter()
        plan = plan_gait(p, 0.2, 0.5, args.starts, 0, args.workers, bounded, spec)
        wall = time.perf_counter() - t0
        st = plan.stats
        print(
            f"{'bounded' if bounded else 'unbounded':9s}: {args.starts} starts on "
            f"{args.workers} workers: {wall:.2f} s (target {TARGET_S:.0f} s, ratio "
            f"{wall / TARGET_S:.2f}); exact {plan.fraction_exact:.2f}, below 1e-8 "
            f"{st['fraction_below_1e-8']:.2f}, below 1e-12 {st['fraction_below_1e-12']:.2f}, "
            f"distinct exact minima {st['distinct_exact']}"
        )
    if args.compare > 0:
        for bounded in (True, False):
            times = {}
            for method in ("gn", "slsqp"):
                pr = GaitProblem(p, spec, 0.2, 0.5, bounded, method=method)
                xs = random_starts(pr.lo, pr.hi, args.compare, 0)
                t0 = time.perf_counter()
                costs = [pr.solve_from(x).cost for x in xs]
                times[method] = time.perf_counter() - t0
                print(
                    f"  {method:5s} ({'bounded' if bounded else 'unbounded'}), "
                    f"{args.compare} starts serial: {times[method]:.2f} s, costs "
                    + ", ".join(f"{c:.1e}" for c in costs)
                )
            print(f"  speed-up Gauss-Newton over SLSQP: {times['slsqp'] / times['gn']:.1f}x")


if __name__ == "__main__":
    main()
