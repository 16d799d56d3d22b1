"""The ball walker's plans cyclic on the nominal MuJoCo contact step (``--plan-model mujoco``)
at operating points, each walked in the contact swing (reset off, nominal): the plan's report
(walk-cycle residual, one-step-from-rest residual, stance normal force, sole margin, the rigid
models' step from its x0 with its qc-) and the 100-step walk (status, speed against the plan,
post-impact error, MuJoCo's F1 impulse against the rigid-lump and the paper collision maps on
the measured pre-impact state). One JSON line per point, then the markdown table.

  python scripts/mujoco_plan_points.py [--points long-sole:0.09:0.6,paper:0.05:0.5] [--steps 100]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ballwalk_sim.analysis.ball_walker_contact_points import impulse_relative_errors
from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.formatting import cell
from ballwalk_sim.sim.ball_walker_setup import mujoco_plan, mujoco_rollout, setup_for
from ballwalk_sim.sim.scenario import Scenario

COLUMNS = (
    "variant | T (s) | plan speed | plan: cycle residual, from rest | MuJoCo: status, steps, "
    "speed | of plan | x+ err max / median | F1 rel. err median: rigid-lump, paper | "
    "min normal force (N), sole margin (rad) | nonlinear model: max abs(G(x0) - x0) paper / "
    "rigid-lump map, speed | linear model: the same | single support vs MuJoCo's x-: nonlinear, "
    "linear | rigid-lump map vs MuJoCo's x+"
)


def walk(variant: str, speed: float, step_time: float, steps: int, impact_model: str):
    """The contact walk of the MuJoCo plan (reset off, nominal) and its setup."""
    options = {
        "swing": "contact",
        "plan_model": "mujoco",
        "reset": False,
        "speed": speed,
        "step_time": step_time,
        "impact_model": impact_model,
    }
    setup = setup_for(Scenario("ball-walker", steps=steps, variant=variant, options=options))
    return mujoco_rollout(setup), setup


def model_gaps(result, setup) -> dict:
    """Per rigid model, what separates it from MuJoCo over the walk's steps (max-norm): its
    single-support end state from each step's measured start against MuJoCo's x-, and the
    collision model (the run's impact map) on MuJoCo's measured x- and qc- against MuJoCo's x+."""
    th = setup.theory
    steps = [s for s in result.steps if s.x_plus is not None and s.impact is not None]
    out = {
        f"{name}_x_minus_error_max": float(
            max(np.max(np.abs(f(np.asarray(s.x0)) - s.x_minus)) for s in steps)
        )
        for name, f in (("nonlinear", th.end_state), ("linear", lambda x: th.phi_T @ x))
    }
    out["collision_x_plus_error_max"] = float(
        max(np.max(np.abs(s.impact.x_plus_collision - s.x_plus)) for s in steps)
    )
    return out


def point(variant: str, speed: float, step_time: float, steps: int) -> dict:
    t0 = time.perf_counter()
    try:
        _, _, rep = mujoco_plan(variant, speed, step_time)
    except NoGaitError as exc:
        return {"variant": variant, "speed": speed, "step_time": step_time, "no_gait": str(exc)}
    out = {"variant": variant, "speed": speed, "step_time": step_time, "plan": rep}
    for model in ("rigid-lump", "paper"):
        r, setup = walk(variant, speed, step_time, steps if model == "rigid-lump" else 10, model)
        rel = impulse_relative_errors(r.to_json()["steps"])
        out[model] = {
            **model_gaps(r, setup),
            "status": r.status,
            "message": r.message,
            "steps": len(r.steps),
            "mean_speed": r.summary.get("mean_speed"),
            "post_impact_error_max": r.summary.get("post_impact_error_max"),
            "post_impact_error_median": r.summary.get("post_impact_error_median"),
            "f1_rel_median": float(np.median(rel)) if rel.size else None,
        }
    out["wall_s"] = time.perf_counter() - t0
    return out


def row(p: dict) -> str:
    head = f"| {p['variant']} | {p['step_time']} | {p['speed']} | "
    if "no_gait" in p:
        return head + f"no gait: {p['no_gait']} |" + " |" * 10
    rep, w, pw = p["plan"], p["rigid-lump"], p["paper"]
    ratio = w["mean_speed"] / p["speed"] if w["mean_speed"] else None
    nl, lin = rep["nonlinear_model"], rep["linear_model"]
    return head + (
        f"{cell(rep['cycle_residual_max'], '.2g')}, "
        f"{cell(rep['step_from_rest_residual_max'], '.2g')} | "
        f"{w['status']}, {w['steps']}, {cell(w['mean_speed'], '.4f')} | {cell(ratio, '.3f')} | "
        f"{cell(w['post_impact_error_max'], '.3g')} / {cell(w['post_impact_error_median'], '.3g')}"
        f" | {cell(w['f1_rel_median'], '.3f')}, {cell(pw['f1_rel_median'], '.2f')} | "
        f"{cell(rep['stance_normal_force_min'], '.0f')}, "
        f"{cell(rep['sole_margin_achieved'], '.3f')} | "
        f"{cell(nl['residual_max'], '.3g')} / {cell(nl['residual_max_rigid_lump'], '.3g')}, "
        f"{cell(nl['speed'], '.4f')} | "
        f"{cell(lin['residual_max'], '.3g')} / {cell(lin['residual_max_rigid_lump'], '.3g')}, "
        f"{cell(lin['speed'], '.4f')} | "
        f"{cell(w['nonlinear_x_minus_error_max'], '.2f')}, "
        f"{cell(w['linear_x_minus_error_max'], '.2f')} | "
        f"{cell(w['collision_x_plus_error_max'], '.2f')} |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", default="long-sole:0.09:0.6")
    ap.add_argument("--steps", type=int, default=100)
    a = ap.parse_args()
    points = []
    for text in a.points.split(","):
        variant, speed, step_time = text.split(":")
        p = point(variant, float(speed), float(step_time), a.steps)
        print(json.dumps(p, default=lambda v: np.asarray(v).tolist()), flush=True)
        points.append(p)
    print("| " + COLUMNS + " |")
    print("|" + "---|" * (COLUMNS.count("|") + 1))
    for p in points:
        print(row(p))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
