"""The contact swing on the MuJoCo plan with every reset (off, linear, nonlinear, mujoco,
mujoco-deadbeat), nominal and the paper's cases (a), (b) on the plant only, each beside the
linear and rigid nonlinear models' walks (``analysis.ball_walker_mujoco_reset``). One JSON line
per run, then the markdown table.

  python scripts/contact_mujoco_reset.py [--steps 100] [--nonlinear-steps 10] [--seed 0]
      [--cases nominal,a,b] [--resets off,linear,nonlinear,mujoco,mujoco-deadbeat] [--out F]
      [--variant long-sole] [--speed 0.09] [--step-time 0.6]

The plan: cyclic on the nominal MuJoCo contact step (``--plan-model mujoco``), by default at
long-sole, 0.09 rad/s, T 0.6 s (``MUJOCO_POINT``: a committed warm start).
"""

from __future__ import annotations

import argparse
import json
import time

from ballwalk_sim.analysis.ball_walker_mujoco_reset import (
    MUJOCO_POINT,
    RESETS,
    cases_table,
    point_cases,
)
from ballwalk_sim.analysis.ball_walker_validation import CASES, OperatingPoint
from ballwalk_sim.jsonio import write_json_atomic


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--nonlinear-steps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", default="nominal,a,b")
    ap.add_argument("--resets", default=",".join(r[0] for r in RESETS))
    ap.add_argument("--out", default=None)
    ap.add_argument("--variant", default=MUJOCO_POINT.variant)
    ap.add_argument("--speed", type=float, default=MUJOCO_POINT.speed)
    ap.add_argument("--step-time", type=float, default=MUJOCO_POINT.step_time)
    a = ap.parse_args()
    point = OperatingPoint(a.variant, a.speed, a.step_time, MUJOCO_POINT.starts)
    by_name = {c.name: c for c in CASES}
    cases = tuple(by_name[n] for n in a.cases.split(","))
    resets = tuple(r for r in RESETS if r[0] in a.resets.split(","))
    rows = []
    for case in cases:
        for reset in resets:
            t0 = time.perf_counter()
            row = point_cases(point, (case,), (reset,), a.steps, a.seed, a.nonlinear_steps)[0]
            row["wall_s"] = round(time.perf_counter() - t0, 1)
            print(json.dumps(row), flush=True)
            rows.append(row)
    print(cases_table(rows))
    if a.out:
        write_json_atomic(a.out, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
