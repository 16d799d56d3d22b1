"""Wall time of the nonlinear-model plan (gait (33) cyclic on the rigid nonlinear single-support
model, realizability constraints on): seeded linear starts with the x0 rate box widened, then
the linear -> nonlinear continuation, single process, no plan cache. Target: < 300 s.

Prints the two phases' wall times, the ratio of the total to the target, and what the plan
found (E, the sole margin achieved, the minimum stance normal force, qc-).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from ballwalk_sim.plant import load_plant
from ballwalk_sim.theory.ball_walker.lqr import design_lqr
from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow
from ballwalk_sim.theory.ball_walker.nonlinear_gait import (
    SOLE_MARGIN,
    SUBSTEPS,
    linear_starts_widened,
    plan_gait_nonlinear,
)
from ballwalk_sim.theory.ball_walker.params import MODEL, PARAMETERS, BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

TARGET_S = 300.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--variant", default="long-sole", help="the plan's nominal model")
    ap.add_argument("--heel", type=float, default=None, help="l_heel replacing the variant's (m)")
    ap.add_argument("--toe", type=float, default=None, help="l_toe replacing the variant's (m)")
    ap.add_argument("--rate-box", type=float, default=6.0, help="x0 rate bound (rad/s)")
    ap.add_argument("--sole-margin", type=float, default=SOLE_MARGIN, help="rad")
    ap.add_argument("--box", default="sole", choices=("auto", "paper", "sole"))
    ap.add_argument("--speed", type=float, default=0.2)
    ap.add_argument("--step-time", type=float, default=0.5)
    args = ap.parse_args()
    p = BallWalkerParams.from_model(load_plant(MODEL, PARAMETERS, {}, args.variant).model)
    sole = {"l_heel": args.heel, "l_toe": args.toe}
    p = dataclasses.replace(p, **{k: v for k, v in sole.items() if v is not None})
    base = load_controller_spec()  # realizability on, as every plan walked in MuJoCo
    spec = dataclasses.replace(base, gait=dataclasses.replace(base.gait, realizable=True))
    K = design_lqr(p, spec)
    x_probe = np.zeros(8)
    step_flow(p, K, x_probe, args.step_time, spec.walk.control_period, SUBSTEPS)  # compile
    tf = time.perf_counter()
    for _ in range(10):
        step_flow(p, K, x_probe, args.step_time, spec.walk.control_period, SUBSTEPS)
    flow_ms = (time.perf_counter() - tf) / 10 * 1e3
    t0 = time.perf_counter()
    starts = linear_starts_widened(
        p,
        spec,
        args.speed,
        args.step_time,
        True,
        args.box,
        args.rate_box,
        sole_margin=args.sole_margin,
    )
    t1 = time.perf_counter()
    plan = plan_gait_nonlinear(
        p,
        spec,
        args.speed,
        args.step_time,
        starts,
        True,
        args.box,
        args.rate_box,
        args.sole_margin,
    )
    t2 = time.perf_counter()
    total = t2 - t0
    print(
        f"nonlinear plan ({args.variant}, heel {p.l_heel:.3f} m, toe {p.l_toe:.3f} m, "
        f"rates +-{args.rate_box} rad/s, "
        f"sole margin {args.sole_margin} rad): linear starts {t1 - t0:.1f} s, continuation "
        f"{t2 - t1:.1f} s, total {total:.1f} s (target {TARGET_S:.0f} s, ratio "
        f"{total / TARGET_S:.2f}); one nonlinear step with its complex-step Jacobian "
        f"{flow_ms:.1f} ms"
    )
    if plan.best is None:
        print(f"  {plan.message}")
        return
    b, r = plan.best, plan.stats["realizability"]
    print(
        f"  E {b.cost:.2e}; sole margin achieved {plan.stats['sole_margin_achieved']:.4f} rad; "
        f"min stance normal force {r['min_normal_force_sole']:.1f} N; worst sole friction "
        f"ratio {r['worst_friction_ratio_sole']}; |qc-| max {np.max(np.abs(b.qc_minus)):.2f}"
    )


if __name__ == "__main__":
    main()
