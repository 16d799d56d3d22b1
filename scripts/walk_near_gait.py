"""Walk a realizable but NOT exact nonlinear ball-walker gait (a near-gait, E > exact_tol) in
MuJoCo (issue: real MuJoCo impacts): can the Section V swing-leg reset, which re-plans the
swing every step, absorb the plan's residual? One JSON line per run (status, steps survived,
failure message, mean rolling speed vs the plan's, post-impact error).

  python scripts/walk_near_gait.py X0.npy [key=value ...] [--swing kinematic|contact]
      [--reset-model linear|nonlinear] [--no-reset] [--steps N] [--reset-check]

X0.npy: an x0 written by scripts/ball_walker_plan_levers.py (OUT/x_NAME.npy); key=value: the
same levers that solve gave it (walker parameters l_heel, l_toe, ... replacing the long-sole
variant's; nmin, fu, margin). The near-gait is re-scored on this code (E, qc-, impulses,
active constraints) and becomes the plan of the run; plant and controller nominal model are
the long-sole variant with the given walker parameters. --reset-check: no MuJoCo run; Section V
(both reset models) from the plan's own x0 at t = 0 (no tracking error), printing x+ - x0* and
qc- beside the plan's (an exact gait is a fixed point of the nonlinear reset).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ball_walker_plan_levers import OPTIONS, problem

from ballwalk_sim.plant import load_plant
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import Setup, mujoco_rollout
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.gait import GaitPlan
from ballwalk_sim.theory.ball_walker.nominal import build_theory
from ballwalk_sim.theory.ball_walker.params import MODEL, PARAMETERS
from ballwalk_sim.theory.ball_walker.reset import swing_reset

VARIANT = "long-sole"


def near_gait_setup(
    x0: np.ndarray, kv: dict[str, float], swing: str, reset: bool, reset_model: str, steps: int
) -> tuple[Setup, dict]:
    """The MuJoCo setup whose plan is the near-gait x0 (re-scored), and the plan's numbers."""
    prob = problem(kv, True)
    opt = prob.score(np.asarray(x0, float))
    speed, T = kv.get("speed", 0.2), kv.get("T", 0.5)
    plan = GaitPlan([opt], opt, 0.0, 0.0, T, speed, True, prob.p, prob.spec)
    walker = {k: v for k, v in kv.items() if k not in OPTIONS}
    plant = load_plant(MODEL, PARAMETERS, walker, VARIANT)
    scenario = Scenario(
        "ball-walker",
        steps=steps,
        variant=VARIANT,
        options={
            "swing": swing,
            "reset": reset,
            "reset_model": reset_model,
            "plan_model": "nonlinear",
            "bounded": True,
            "speed": speed,
            "step_time": T,
        },
    )
    o = BallWalkerOptions.from_scenario(scenario)
    theory = build_theory(
        prob.p,
        prob.p,
        prob.spec,
        plan,
        step_time=T,
        control_period=float(prob.spec.walk.control_period),
        plan_model="nonlinear",
        reset_model=reset_model,
    )
    th1 = prob.theta1_path(opt.x0)
    lo, hi = prob.p.theta1_limits
    info = {
        "E": opt.cost,
        "exact": bool(opt.exact),
        "active": opt.active,
        "sole_margin_achieved": float(min(th1.min() - lo, hi - th1.max())),
        "realizability": prob.realizability(opt.x0),
        "qc_minus": opt.qc_minus.tolist(),
    }
    return Setup(scenario, o, plant, theory), info


def reset_check(x0: np.ndarray, kv: dict[str, float]) -> list[dict]:
    """Section V from the plan's own x0 at t = 0 with each reset model: x+ - x0*, qc-."""
    rows = []
    for model in ("linear", "nonlinear"):
        th = near_gait_setup(x0, kv, "contact", True, model, 1)[0].theory
        rr = swing_reset(
            th.p_nom, th.x0, 0.0, th.plan, th.K, th.cspec, th.x0, None, th.reset_predictor
        )
        rows.append(
            {
                "reset_model": model,
                "status": rr.status,
                "x_plus_minus_x0": (rr.predicted_x_plus - th.x0).tolist(),
                "qc_minus": rr.qc_minus.tolist(),
                "plan_qc_minus": th.plan.best.qc_minus.tolist(),
                "E": th.plan.best.cost,
            }
        )
    return rows


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("x0")
    ap.add_argument("levers", nargs="*", help="key=value (see doc)")
    ap.add_argument("--swing", default="contact")
    ap.add_argument("--reset-model", default="linear")
    ap.add_argument("--no-reset", action="store_true")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--reset-check", action="store_true", help="Section V at x0*, no MuJoCo")
    a = ap.parse_args(argv)
    kv = {k: float(v) for k, v in (s.split("=") for s in a.levers)}
    if a.reset_check:
        for row in reset_check(np.load(a.x0), kv):
            print(json.dumps(row))
        return 0
    setup, info = near_gait_setup(
        np.load(a.x0), kv, a.swing, not a.no_reset, a.reset_model, a.steps
    )
    t0 = time.perf_counter()
    r = mujoco_rollout(setup)
    s = r.summary
    keys = ("steps_completed", "mean_speed", "post_impact_error_max", "theta1_range")
    row = {
        "x0_file": a.x0,
        "levers": kv,
        "swing": a.swing,
        "reset": not a.no_reset,
        "reset_model": a.reset_model,
        "status": r.status,
        "message": r.message,
        "plan_speed": setup.options.speed,
        **{k: s.get(k) for k in keys},
        "wall_s": time.perf_counter() - t0,
        "plan": info,
        "x0": setup.theory.x0.tolist(),
    }
    print(json.dumps(row, default=lambda v: np.asarray(v).tolist()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
