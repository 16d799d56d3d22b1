"""The ball walker's contact swing mode at an operating point: the nominal case and the
paper's cases (a) (m2 = 70, I2 = 15, sigma 0.2 N m) and (b) (m2 = 80, I2 = 20, sigma 0.5) on
the plant only, at the point's plan speed (not (b)'s 0.4 rad/s), reset on and off, each beside
the linear model's walk (same plan, bounds, noise and seed) and the rigid nonlinear model's
(same plan and bounds; no noise). One JSON line per run, then the markdown table.

  python scripts/contact_operating_point.py [--variant long-sole] [--speed 0.02]
      [--step-time 0.6] [--steps 100] [--nonlinear-steps 100] [--cases nominal,a,b] [--out F]
      [--impact-model paper|rigid-lump] [--reset-model linear|nonlinear]
      [--swing-mass none|lumped] [--swing-compensation none|actuated] [--resets on,off]

Defaults: the validation's CONTACT_POINT. --out: the runs as JSON (validate's mujoco_runs.json
format).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ballwalk_sim.analysis.ball_walker_contact_points import impulse_relative_errors
from ballwalk_sim.analysis.ball_walker_validation import (
    CASES,
    CONTACT_POINT,
    OperatingPoint,
    comparison_table,
    point_case,
    point_scenario,
    run_with_predictions,
)
from ballwalk_sim.control.ball_walker_swing_reaction import SWING_COMPENSATIONS
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.theory.ball_walker.collision import IMPACT_MODELS
from ballwalk_sim.theory.ball_walker.params import SWING_MASS_MODELS
from ballwalk_sim.theory.ball_walker.reset import RESET_MODELS


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default=CONTACT_POINT.variant)
    ap.add_argument("--speed", type=float, default=CONTACT_POINT.speed)
    ap.add_argument("--step-time", type=float, default=CONTACT_POINT.step_time)
    ap.add_argument("--starts", type=int, default=CONTACT_POINT.starts)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--nonlinear-steps", type=int, default=100)
    ap.add_argument("--cases", default="nominal,a,b")
    ap.add_argument("--out", default=None)
    ap.add_argument("--impact-model", choices=IMPACT_MODELS, default=None)
    ap.add_argument("--reset-model", choices=RESET_MODELS, default="linear")
    ap.add_argument("--swing-mass", choices=SWING_MASS_MODELS, default="none")
    ap.add_argument("--swing-compensation", choices=SWING_COMPENSATIONS, default="none")
    ap.add_argument("--resets", default="on,off", help="reset on, off or both")
    a = ap.parse_args()
    options = {"reset_model": a.reset_model, "swing_mass": a.swing_mass}
    if a.impact_model is not None:
        options["impact_model"] = a.impact_model
    if a.swing_compensation != "none":
        options["swing_compensation"] = a.swing_compensation
    point = OperatingPoint(a.variant, a.speed, a.step_time, a.starts)
    by_name = {c.name: c for c in CASES}
    runs = []
    for name in a.cases.split(","):
        for reset in [r == "on" for r in a.resets.split(",")]:
            t0 = time.perf_counter()
            sc = point_scenario(point, by_name[name], reset, a.steps, **options)
            mj, lin, nl = run_with_predictions(sc, a.nonlinear_steps)
            label = (
                f"{point.label} / {name} / contact / reset {'on' if reset else 'off'} / "
                f"impact {mj.summary.get('impact_model')} / reset model {a.reset_model} / "
                f"swing mass {a.swing_mass} / swing compensation {a.swing_compensation}"
            )
            rel = impulse_relative_errors(mj.to_json()["steps"])
            case = point_case(by_name[name], point)
            run = {
                "label": label,
                "variant": point.variant,
                "case": name,
                "speed": case.speed,
                "step_time": point.step_time,
                "swing": "contact",
                "reset": reset,
                "impact_model": mj.summary.get("impact_model"),
                "reset_model": a.reset_model,
                "swing_mass": a.swing_mass,
                "mujoco": mj.to_json(),
                "linear": lin.to_json(),
                "nonlinear": nl,
            }
            runs.append(run)
            m = mj.summary
            line = {
                "label": label,
                "mujoco": [mj.status, m.get("steps_completed"), m.get("mean_speed"), mj.message],
                "linear": [lin.status, lin.summary.get("steps_completed")],
                "linear_speed": lin.summary.get("mean_speed"),
                "speed_ratio": (m.get("mean_speed") or 0.0) / case.speed,
                "nonlinear": nl,
                "post_impact_error_max": m.get("post_impact_error_max"),
                "post_impact_error_median": m.get("post_impact_error_median"),
                "impulse_rel_error_median": float(np.median(rel)) if rel.size else None,
                "sole_use": [m.get("sole_use_heel"), m.get("sole_use_toe")],
                "theta1": [m.get("theta1_min"), m.get("theta1_max")],
                "wall_s": round(time.perf_counter() - t0, 1),
            }
            print(json.dumps(line), flush=True)
    print(comparison_table(runs))
    if a.out:
        write_json_atomic(a.out, runs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
