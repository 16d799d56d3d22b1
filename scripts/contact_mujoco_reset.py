"""The contact swing on a MuJoCo orbit with every reset (off, linear, nonlinear, mujoco,
mujoco-deadbeat), nominal and the paper's cases (a), (b) on the plant only, each beside the
linear and rigid nonlinear models' walks (``analysis.ball_walker_mujoco_reset``). One JSON line
per run, then the markdown table.

  python scripts/contact_mujoco_reset.py [--steps 100] [--nonlinear-steps 10] [--seed 0]
      [--cases nominal,a,b] [--resets off,linear,nonlinear,mujoco,mujoco-deadbeat] [--out F]

The orbit: the contact step map's fixed point with the bounded linear plan (long-sole, 0.1
rad/s, T 0.6 s) held (``development_orbit``).
"""

from __future__ import annotations

import argparse
import json
import time

from ballwalk_sim.analysis.ball_walker_mujoco_reset import (
    RESETS,
    cases_table,
    development_orbit,
    orbit_cases,
)
from ballwalk_sim.analysis.ball_walker_validation import CASES
from ballwalk_sim.jsonio import write_json_atomic


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--nonlinear-steps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", default="nominal,a,b")
    ap.add_argument("--resets", default=",".join(r[0] for r in RESETS))
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    t0 = time.perf_counter()
    orbit = development_orbit()
    print(
        json.dumps(
            {
                "orbit": orbit.label,
                "x0": orbit.x0.tolist(),
                "qc": orbit.qc.tolist(),
                "speed": orbit.speed,
                "residual": orbit.residual,
                "wall_s": round(time.perf_counter() - t0, 1),
            }
        ),
        flush=True,
    )
    by_name = {c.name: c for c in CASES}
    cases = tuple(by_name[n] for n in a.cases.split(","))
    resets = tuple(r for r in RESETS if r[0] in a.resets.split(","))
    rows = []
    for case in cases:
        for reset in resets:
            t0 = time.perf_counter()
            row = orbit_cases(
                orbit,
                cases=(case,),
                resets=(reset,),
                steps=a.steps,
                seed=a.seed,
                nonlinear_steps=a.nonlinear_steps,
            )[0]
            row["wall_s"] = round(time.perf_counter() - t0, 1)
            print(json.dumps(row), flush=True)
            rows.append(row)
    print(cases_table(rows))
    if a.out:
        write_json_atomic(a.out, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
