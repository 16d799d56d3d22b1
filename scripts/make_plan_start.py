"""Write a committed warm start of the nonlinear ball-walker plan (theory/ball_walker/
plan_starts/NAME.json), so that runs and tests plan that gait in seconds.

Route (slow: minutes to tens of minutes on 2 cores), every stage on the rigid nonlinear model:
  1. the exact gait (33) without the realizability constraints, on the first stage's walker,
     from the linear problem's optima with the x0 rate box widened, continued linear ->
     nonlinear (``linear_starts_widened`` + ``continue_to_nonlinear``), the route of
     tests/test_ball_walker_nonlinear_plan.py::test_a_longer_sole_admits_an_exact_nonlinear_gait;
  2. then each --stage in turn, warm-started from the previous stage's optimum, with the
     realizability constraints on: a stage is 'name=value,...' of walker parameters
     (l_heel, l_toe, m1, I1, ...: replacing the variant's) and of the options
     nmin (gait.normal_force_min, N), margin (--sole-margin, rad), fu (gait.friction_use).
With --from-plan instead: the x0 of the CLI's own plan for these inputs (``--plan-model
nonlinear --plan-box B --plan-rate-box R --sole-margin M``: ``get_widened_nonlinear_plan``,
realizability on), so that runs with the start walk the gait the CLI plans without it.
The last stage (or the plan) must give an exact gait (E < gait.exact_tol) with its walker
equal to the variant's (the file is refused otherwise); its inputs are what `find_start`
matches.

Example (the long-sole-plus variant):
  python scripts/make_plan_start.py --variant long-sole-plus --stage l_heel=0.15,l_toe=0.20 \\
      --stage l_heel=0.20,l_toe=0.25
  python scripts/make_plan_start.py --variant long-sole --from-plan --speed 0.1 \\
      --step-time 0.6 --name long-sole-0.1-0.6
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time

import numpy as np

from ballwalk_sim.plant import load_plant
from ballwalk_sim.theory.ball_walker.nonlinear_gait import (
    NonlinearGaitProblem,
    continue_to_nonlinear,
    get_widened_nonlinear_plan,
    linear_starts_widened,
)
from ballwalk_sim.theory.ball_walker.params import MODEL, PARAMETERS, BallWalkerParams
from ballwalk_sim.theory.ball_walker.plan_starts import STARTS_DIR, PlanInputs, write_start
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

OPTION_KEYS = {"nmin": "normal_force_min", "fu": "friction_use"}


def _stage(text: str) -> tuple[dict[str, float], dict[str, float]]:
    params, options = {}, {}
    for item in filter(None, text.split(",")):
        k, v = item.split("=")
        (options if k in (*OPTION_KEYS, "margin") else params)[k] = float(v)
    return params, options


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", required=True)
    ap.add_argument("--stage", action="append", default=[], help="name=value,... (see doc)")
    ap.add_argument("--speed", type=float, default=0.2)
    ap.add_argument("--step-time", type=float, default=0.5)
    ap.add_argument("--plan-box", default="sole")
    ap.add_argument("--plan-rate-box", type=float, default=6.0)
    ap.add_argument("--sole-margin", type=float, default=0.03)
    ap.add_argument("--name", default=None, help="file name (default: the variant's)")
    ap.add_argument("--from-plan", action="store_true", help="the CLI's plan's x0 (see doc)")
    ap.add_argument("--maxiter", type=int, default=200, help="Gauss-Newton iterations per stage")
    a = ap.parse_args(argv)
    p_var = BallWalkerParams.from_model(load_plant(MODEL, PARAMETERS, {}, a.variant).model)
    base = load_controller_spec()
    stages = [_stage(s) for s in a.stage] or [({}, {})]
    t0 = time.perf_counter()

    def problem(params, options, realizable):
        p = dataclasses.replace(p_var, **params)
        g = dataclasses.replace(
            base.gait,
            realizable=realizable,
            maxiter=a.maxiter if realizable else base.gait.maxiter,
            **{OPTION_KEYS[k]: v for k, v in options.items() if k in OPTION_KEYS},
        )
        spec = dataclasses.replace(base, gait=g)
        margin = options.get("margin", a.sole_margin)
        prob = NonlinearGaitProblem(
            p,
            spec,
            a.speed,
            a.step_time,
            True,
            a.plan_box,
            rate_box=a.plan_rate_box,
            sole_margin=margin,
        )
        return p, spec, margin, prob

    if a.from_plan:
        return _from_plan(
            a,
            p_var,
            dataclasses.replace(base, gait=dataclasses.replace(base.gait, realizable=True)),
            t0,
        )
    p, spec, _, prob = problem(*stages[0], False)
    starts = linear_starts_widened(
        p, spec, a.speed, a.step_time, True, a.plan_box, a.plan_rate_box, n=1
    )
    if not starts:
        print("no exact widened linear optimum to start from", file=sys.stderr)
        return 1
    o, s = continue_to_nonlinear(prob, starts[0])
    print(f"unconstrained: blend {s}, E {o.cost:.3g}, x0 {np.round(o.x0, 4)}", flush=True)
    x = o.x0
    for params, options in stages:
        p, spec, margin, prob = problem(params, options, True)
        o = prob.solve_warm(x)
        rz = prob.realizability(o.x0)
        print(
            f"stage {params} {options}: E {o.cost:.3g} exact {o.exact} active {o.active}; "
            f"N1 >= {rz['min_normal_force_sole']:.0f} N; "
            f"t {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
        x = o.x0
    if not o.exact or p != p_var:
        print("last stage: no exact gait on the variant's walker; nothing written")
        return 1
    inputs = PlanInputs.of(p, spec, a.speed, a.step_time, True, a.plan_box, a.plan_rate_box, margin)
    _write(a, inputs, x, {"E": float(o.cost), "realizability": rz}, t0)
    return 0


def _write(a: argparse.Namespace, inputs: PlanInputs, x: np.ndarray, info: dict, t0: float) -> None:
    name = (a.name or a.variant).replace("-", "_")
    cmd = "python scripts/make_plan_start.py " + " ".join(shlex.quote(v) for v in sys.argv[1:])
    write_start(STARTS_DIR / f"{name}.json", a.variant, inputs, x, {**info, "command": cmd})
    print(f"wrote {STARTS_DIR / f'{name}.json'} ({time.perf_counter() - t0:.0f} s)")


def _from_plan(a: argparse.Namespace, p: BallWalkerParams, spec, t0: float) -> int:
    """Write the x0 of the CLI's widened nonlinear plan (``--from-plan``)."""
    plan = get_widened_nonlinear_plan(
        p, spec, a.speed, a.step_time, True, a.plan_box, a.plan_rate_box, a.sole_margin
    )
    if plan.best is None:
        print(f"no exact gait: {plan.message}; nothing written")
        return 1
    b = plan.best
    print(f"plan: E {b.cost:.3g}, x0 {np.round(b.x0, 4)} ({time.perf_counter() - t0:.0f} s)")
    inputs = PlanInputs.of(
        p, spec, a.speed, a.step_time, True, a.plan_box, a.plan_rate_box, a.sole_margin
    )
    info = {"E": float(b.cost), "realizability": plan.stats["realizability"]}
    _write(a, inputs, b.x0, info, t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
