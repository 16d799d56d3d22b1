"""Where an exact, realizable gait (33) cyclic on the rigid nonlinear model exists: the
``--plan-model nonlinear`` plan (the route of ``ball_walker_setup.setup_for``, realizability
on) over variant x plan speed x step time, one JSON line per point and a table.

Each point reports E, whether the gait is exact (E < gait.exact_tol), the largest blend with an
exact gait, the stance normal force minimum and the worst friction ratio along the NONLINEAR
step, the centre-of-pressure margin achieved, the active constraints and the plan's wall time.

  python scripts/nonlinear_gait_map.py --variants paper,long-sole --speeds 0.05,0.1,0.15,0.2 \\
      --step-times 0.4,0.5,0.6 [--plan-box sole --plan-rate-box 6] [--sole-margin 0.03]
"""

from __future__ import annotations

import argparse
import json
import time

from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.sim.scenario import Scenario


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def plan_point(variant: str, speed: float, step_time: float, options: dict) -> dict:
    """Plan one point through the scenario path and summarise the nonlinear plan."""
    scenario = Scenario(
        "ball-walker",
        steps=1,
        variant=variant,
        options={
            "plan_model": "nonlinear",
            "speed": speed,
            "step_time": step_time,
            "bounded": True,
            **options,
        },
    )
    t0 = time.perf_counter()
    plan = setup_for(scenario).theory.plan
    wall = time.perf_counter() - t0
    st = plan.stats
    best = plan.best or (min(plan.optima, key=lambda o: o.cost) if plan.optima else None)
    real = st.get("realizability") or {}
    return {
        "variant": variant,
        "speed": speed,
        "step_time": step_time,
        **options,
        "plan_model": st.get("plan_model", "linear"),
        "exact": plan.best is not None,
        "E": None if best is None else float(best.cost),
        "homotopy_s_exact": st.get("homotopy_s_exact"),
        "min_normal_force_sole": real.get("min_normal_force_sole"),
        "min_normal_force_floor": real.get("min_normal_force_floor"),
        "worst_friction_ratio_sole": real.get("worst_friction_ratio_sole"),
        "sole_margin_achieved": st.get("sole_margin_achieved"),
        "x0": None if best is None else [round(float(v), 6) for v in best.x0],
        "qc_minus": None if best is None else [round(float(v), 4) for v in best.qc_minus],
        "active": None if best is None else best.active,
        "message": plan.message,
        "wall_s": round(wall, 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default="paper,long-sole")
    ap.add_argument("--speeds", default="0.05,0.1,0.15,0.2")
    ap.add_argument("--step-times", default="0.4,0.5,0.6")
    ap.add_argument("--plan-box", default=None, help="x0 box: auto | paper | sole")
    ap.add_argument("--plan-rate-box", type=float, default=None, help="x0 rate bound (rad/s)")
    ap.add_argument("--sole-margin", type=float, default=0.03, help="CoP margin (rad)")
    a = ap.parse_args(argv)
    options: dict = {"sole_margin": a.sole_margin}
    if a.plan_box is not None:
        options["plan_box"] = a.plan_box
    if a.plan_rate_box is not None:
        options["plan_rate_box"] = a.plan_rate_box
    rows = []
    for variant in a.variants.split(","):
        for speed in _floats(a.speeds):
            for T in _floats(a.step_times):
                row = plan_point(variant, speed, T, options)
                print(json.dumps(row), flush=True)
                rows.append(row)
    print(
        f"{'variant':10} {'speed':>5} {'T':>4} {'exact':>5} {'E':>9} {'N1 min':>7} "
        f"{'CoP marg':>8} {'s':>5} {'wall s':>6}"
    )
    for r in rows:
        e = "-" if r["E"] is None else f"{r['E']:.2e}"
        n1 = "-" if r["min_normal_force_sole"] is None else f"{r['min_normal_force_sole']:.0f}"
        m = "-" if r["sole_margin_achieved"] is None else f"{r['sole_margin_achieved']:.3f}"
        s = max(r["homotopy_s_exact"] or [0.0])
        print(
            f"{r['variant']:10} {r['speed']:5.2f} {r['step_time']:4.1f} {r['exact']!s:>5} "
            f"{e:>9} {n1:>7} {m:>8} {s:5.2f} {r['wall_s']:6.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
