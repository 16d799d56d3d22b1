"""Contact and kinematic swing on the bounded realizable linear plan with a chosen impact model:
status, steps, mean speed against the plan, post-impact error and MuJoCo's F1 against the
collision model (contact mode), one JSON line per case.

    python scripts/ball_walker_impact_model_table.py --impact-model rigid-lump \
        --variant paper --speed 0.02 --swing contact [--steps 100]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ballwalk_sim.jsonio import dumps
from ballwalk_sim.sim.ball_walker_setup import run_mujoco
from ballwalk_sim.sim.scenario import Scenario


def f1_errors(steps: list[dict]) -> list[float]:
    """|F1 MuJoCo - F1 model| / |F1 model| per step with a measured impact (contact mode)."""
    out = []
    for s in steps:
        meas, model = s.get("impulses"), s.get("impulses_model")
        if meas is None or model is None:
            continue
        a, b = np.asarray(meas["F1"], float), np.asarray(model["F1"], float)
        out.append(float(np.linalg.norm(a - b) / np.linalg.norm(b)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--impact-model", default="rigid-lump")
    ap.add_argument("--variant", default="paper")
    ap.add_argument("--speed", type=float, required=True)
    ap.add_argument("--swing", default="contact")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--starts", type=int, default=30)
    a = ap.parse_args()
    options = {
        "swing": a.swing,
        "bounded": True,
        "starts": a.starts,
        "speed": a.speed,
        "impact_model": a.impact_model,
    }
    t0 = time.perf_counter()
    res = run_mujoco(Scenario("ball-walker", steps=a.steps, options=options, variant=a.variant))
    d = json.loads(dumps(res.to_json()))
    s = d
    f1 = f1_errors(d.get("steps", []))
    row = {
        "variant": a.variant,
        "impact_model": s.get("impact_model"),
        "swing": a.swing,
        "plan_speed": a.speed,
        "status": d.get("status"),
        "message": (d.get("message") or "")[:200],
        "steps": s.get("steps_completed"),
        "mean_speed": s.get("mean_speed"),
        "speed_ratio": None if s.get("mean_speed") is None else s["mean_speed"] / a.speed,
        "post_impact_error_max": s.get("post_impact_error_max"),
        "post_impact_error_median": s.get("post_impact_error_median"),
        "f1_error_median": float(np.median(f1)) if f1 else None,
        "f1_error_max": max(f1) if f1 else None,
        "wall_s": time.perf_counter() - t0,
    }
    print(json.dumps(row))


if __name__ == "__main__":
    main()
