"""Measure what each walker/option lever does to the realizable nonlinear ball-walker plan
(issue: real MuJoCo impacts): one warm-started local solve of gait (33) on the rigid nonlinear
model with the realizability constraints, printed as one JSON line (E, exact, active
constraints, CoP margin achieved, realizability, x0, qc-).

  python scripts/ball_walker_plan_levers.py OUT NAME [FROM] [key=value ...]

OUT: folder for the x0 files (OUT/x_NAME.npy). FROM: a NAME solved before (its x0 is the warm
start); 'uncon' (the default) is the exact UNCONSTRAINED long-sole gait, solved first from the
4-digit x0 of tests/test_ball_walker_contact_forces.py with the 0.01 rad margin it
uses (E ~1e-23). Keys: walker parameters
(l_heel, l_toe, m1, I1, ... replacing the long-sole variant's) and the options nmin
(gait.normal_force_min, N), fu (gait.friction_use), margin (--sole-margin, rad), T (s), speed
(rad/s), maxiter (Gauss-Newton iterations), and the qc-/impulse bounds v_max, approach_max,
rate_max, ldot_max, impulse_max (controllers/ball_walker_lqr.toml [bounds]). x0 box 'sole',
rates +-6 rad/s, bounded qc-.
Runs measured this way (2 shared cores, 4-10 min each): README, ball walker, long-sole stall.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from ballwalk_sim.plant import load_plant
from ballwalk_sim.theory.ball_walker.nonlinear_gait import NonlinearGaitProblem
from ballwalk_sim.theory.ball_walker.params import MODEL, PARAMETERS, BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

UNCON_START = np.array([-0.215, -0.2875, 0.623, -0.0103, 0.2575, -4.043, 3.970, -0.539])
UNCON_MARGIN = 0.01  # rad: the exact unconstrained gait uses the sole to 0.01 rad of both limits
BOUNDS = {"v_max", "approach_max", "rate_max", "ldot_max", "impulse_max"}  # spec [bounds]
OPTIONS = {"nmin", "fu", "margin", "T", "speed", "maxiter", *BOUNDS}


def problem(kv: dict[str, float], realizable: bool) -> NonlinearGaitProblem:
    base = BallWalkerParams.from_model(load_plant(MODEL, PARAMETERS, {}, "long-sole").model)
    p = dataclasses.replace(base, **{k: v for k, v in kv.items() if k not in OPTIONS})
    spec = load_controller_spec()
    gait = dataclasses.replace(
        spec.gait,
        realizable=realizable,
        normal_force_min=kv.get("nmin", spec.gait.normal_force_min),
        friction_use=kv.get("fu", spec.gait.friction_use),
        maxiter=int(kv.get("maxiter", spec.gait.maxiter)),
    )
    bounds = dataclasses.replace(spec.bounds, **{k: v for k, v in kv.items() if k in BOUNDS})
    return NonlinearGaitProblem(
        p,
        dataclasses.replace(spec, gait=gait, bounds=bounds),
        kv.get("speed", 0.2),
        kv.get("T", 0.5),
        True,
        "sole",
        rate_box=6.0,
        sole_margin=kv.get("margin", 0.03),
    )


def main(argv: list[str]) -> int:
    out, name = Path(argv[0]), argv[1]
    rest = argv[2:]
    start = rest.pop(0) if rest and "=" not in rest[0] else "uncon"
    kv = {k: float(v) for k, v in (a.split("=") for a in rest)}
    out.mkdir(parents=True, exist_ok=True)
    uncon = out / "x_uncon.npy"
    if not uncon.is_file():
        o = problem({"margin": UNCON_MARGIN}, False).solve_from(UNCON_START)
        print(f"uncon: E {o.cost:.3g} exact {o.exact}", file=sys.stderr)
        np.save(uncon, o.x0)
    prob = problem(kv, True)
    t0 = time.perf_counter()
    o = prob.solve_warm(np.load(out / f"x_{start}.npy"))
    th1 = prob.theta1_path(o.x0)
    lo, hi = prob.p.theta1_limits
    np.save(out / f"x_{name}.npy", o.x0)
    row = {
        "name": name,
        "from": start,
        "levers": kv,
        "E": o.cost,
        "exact": bool(o.exact),
        "wall_s": time.perf_counter() - t0,
        "active": o.active,
        "sole_margin_achieved": float(min(th1.min() - lo, hi - th1.max())),
        "realizability": prob.realizability(o.x0),
        "x0": o.x0.tolist(),
        "qc_minus": o.qc_minus.tolist(),
    }
    print(json.dumps(row, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
