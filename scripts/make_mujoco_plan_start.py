"""Write the committed warm start of a ball-walker plan cyclic on MuJoCo's contact step
(``--plan-model mujoco``) into src/ballwalk_sim/sim/mujoco_plan_starts.json: plans by the
continuation (minutes) and stores its z = [x0, alphadot-, theta2dot-, ldot-] under the plan's
inputs, so later plans for exactly those inputs start there (seconds).

    python scripts/make_mujoco_plan_start.py --variant long-sole --speed 0.09 --step-time 0.6
        [--seed-speed 0.12 | --from-speed 0.09]

--seed-speed: seed the continuation with the bounded linear plan at that speed instead of the
target's (the route matters: from some seeds the continuation stalls or the seed's walk falls).
--from-speed: continue from the committed MuJoCo start at that speed (same variant and T).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.sim.ball_walker_mujoco_plan import (
    STARTS_FILE,
    find_start,
    plan_on_mujoco,
    read_starts,
    start_inputs,
)
from ballwalk_sim.sim.ball_walker_setup import mujoco_plan, nominal_params, setup_for
from ballwalk_sim.sim.ball_walker_step_map import SERVO_QC, ContactStepMap
from ballwalk_sim.sim.scenario import Scenario


def plan_from_seed(variant: str, speed: float, step_time: float, seed_speed: float, start=None):
    """The MuJoCo plan at ``speed`` by the continuation from the bounded realizable linear plan
    at ``seed_speed`` (rad/s), or from ``start`` (a z near the answer) with that seed:
    (x0, qc-, report)."""
    options = {"swing": "contact", "bounded": True, "speed": seed_speed, "step_time": step_time}
    th = setup_for(Scenario("ball-walker", steps=1, variant=variant, options=options)).theory
    if th.x0 is None or th.qc_minus is None:
        raise NoGaitError(f"no bounded linear plan at {seed_speed} rad/s")
    sm = ContactStepMap(
        th.x0, {}, speed, step_time, variant=variant, prediction="nonlinear", cspec=th.cspec
    )
    mp = plan_on_mujoco(sm, th.x0, th.qc_minus, speed, th.cspec, start)
    return mp.x0, mp.qc_minus, mp.report


def plan_from_start(variant: str, speed: float, step_time: float, from_speed: float):
    """The MuJoCo plan at ``speed`` by the continuation from the committed start at
    ``from_speed`` (rad/s), seeded as the CLI seeds ``speed`` (its bounded linear plan):
    (x0, qc-, report)."""
    p = nominal_params(Scenario("ball-walker", variant=variant))
    start = find_start(start_inputs(variant, p, from_speed, step_time))
    if start is None:
        raise NoGaitError(f"no committed start at {from_speed} rad/s, T {step_time} s")
    return plan_from_seed(variant, speed, step_time, speed, start)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default="long-sole")
    ap.add_argument("--speed", type=float, required=True, help="rad/s")
    ap.add_argument("--step-time", type=float, required=True, help="s")
    ap.add_argument("--seed-speed", type=float, default=None, help="rad/s (default: --speed)")
    ap.add_argument("--from-speed", type=float, default=None, help="rad/s, a committed start")
    a = ap.parse_args()
    try:
        if a.from_speed is not None:
            x0, qc, rep = plan_from_start(a.variant, a.speed, a.step_time, a.from_speed)
        elif a.seed_speed is None:
            x0, qc, rep = mujoco_plan(a.variant, a.speed, a.step_time)
            if rep.get("start") == "committed warm start":
                print("already committed:", json.dumps(rep["start"]))
                return 0
        else:
            x0, qc, rep = plan_from_seed(a.variant, a.speed, a.step_time, a.seed_speed)
    except NoGaitError as exc:
        print(f"error: {exc}")
        return 1
    p = nominal_params(Scenario("ball-walker", variant=a.variant))
    inputs = start_inputs(a.variant, p, a.speed, a.step_time)
    z = np.r_[x0, qc[list(SERVO_QC)]].tolist()
    entries = [e for e in read_starts() if e["inputs"] != inputs]
    entries.append(
        {
            "inputs": inputs,
            "z": z,
            "cycle_residual_max": rep["cycle_residual_max"],
            "seed_speed": a.speed if a.seed_speed is None else a.seed_speed,
            **({} if a.from_speed is None else {"from_start_speed": a.from_speed}),
        }
    )
    write_json_atomic(STARTS_FILE, entries)
    print(f"wrote {STARTS_FILE} ({len(entries)} starts)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
