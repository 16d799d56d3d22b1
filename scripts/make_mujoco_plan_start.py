"""Write the committed warm start of a ball-walker plan cyclic on MuJoCo's contact step
(``--plan-model mujoco``) into src/ballwalk_sim/sim/mujoco_plan_starts.json: plans by the
continuation (minutes) and stores its z = [x0, alphadot-, theta2dot-, ldot-] under the plan's
inputs, so later plans for exactly those inputs start there (seconds).

    python scripts/make_mujoco_plan_start.py --variant long-sole --speed 0.09 --step-time 0.6
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.sim.ball_walker_mujoco_plan import STARTS_FILE, read_starts, start_inputs
from ballwalk_sim.sim.ball_walker_setup import mujoco_plan, nominal_params
from ballwalk_sim.sim.ball_walker_step_map import SERVO_QC
from ballwalk_sim.sim.scenario import Scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default="long-sole")
    ap.add_argument("--speed", type=float, required=True, help="rad/s")
    ap.add_argument("--step-time", type=float, required=True, help="s")
    a = ap.parse_args()
    x0, qc, rep = mujoco_plan(a.variant, a.speed, a.step_time)
    if rep.get("start") == "committed warm start":
        print("already committed:", json.dumps(rep["start"]))
        return 0
    p = nominal_params(Scenario("ball-walker", variant=a.variant))
    inputs = start_inputs(a.variant, p, a.speed, a.step_time)
    z = np.r_[x0, qc[list(SERVO_QC)]].tolist()
    entries = [e for e in read_starts() if e["inputs"] != inputs]
    entries.append({"inputs": inputs, "z": z, "cycle_residual_max": rep["cycle_residual_max"]})
    write_json_atomic(STARTS_FILE, entries)
    print(f"wrote {STARTS_FILE} ({len(entries)} starts)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
