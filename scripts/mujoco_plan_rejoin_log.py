"""Print the contact swing's support exchange physics step by physics step for two nearby
starts of a MuJoCo plan (``analysis.ball_walker_rejoin``): the new / old stance soles' cylinder
contacts (count, deepest penetration) and the new leg's rates, side by side, and x+.

    python scripts/mujoco_plan_rejoin_log.py --speed 0.0925 --x0 ... --qc ... --delta -1e-5

--x0 / --qc: the plan (default: the MuJoCo plan at --variant, --speed, --step-time); the second
start adds --delta (rad/s) to the first one's theta1dot; --steps: the exchange logged is the
last of that many steps.
"""

from __future__ import annotations

import argparse

import numpy as np

from ballwalk_sim.analysis.ball_walker_rejoin import exchange_log
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker_setup import mujoco_plan, setup_for
from ballwalk_sim.sim.ball_walker_step_map import ContactStepMap
from ballwalk_sim.sim.scenario import Scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default="long-sole")
    ap.add_argument("--speed", type=float, default=0.09, help="rad/s")
    ap.add_argument("--step-time", type=float, default=0.6, help="s")
    ap.add_argument("--x0", type=float, nargs=8, default=None)
    ap.add_argument("--qc", type=float, nargs=5, default=None)
    ap.add_argument("--start-offset", type=float, default=0.0, help="rad/s on theta1dot")
    ap.add_argument("--delta", type=float, default=-1e-5, help="rad/s on theta1dot")
    ap.add_argument("--steps", type=int, default=2)
    a = ap.parse_args()
    if a.x0 is None or a.qc is None:
        x0, qc, _ = mujoco_plan(a.variant, a.speed, a.step_time)
    else:
        x0, qc = np.array(a.x0), np.array(a.qc)
    opts = {"swing": "contact", "bounded": True, "speed": a.speed, "step_time": a.step_time}
    th = setup_for(Scenario("ball-walker", steps=1, variant=a.variant, options=opts)).theory
    sm = ContactStepMap(
        x0, {}, a.speed, a.step_time, variant=a.variant, prediction="nonlinear", cspec=th.cspec
    )
    runs = []
    for d in (0.0, a.delta):
        s = x0.copy()
        s[5] += a.start_offset + d
        runs.append(exchange_log(sm, x0, qc, s, a.steps))
    print("phase      t (s)     | new sole: n, depth (um); old sole: n, depth; rates x[4:8]")
    for r0, r1 in zip(runs[0][1], runs[1][1], strict=False):
        for tag, r in (("A", r0), ("B", r1)):
            print(
                f"{tag} {r.phase:9s} {r.time:.6f} | {r.new_contacts} {r.new_depth * 1e6:6.2f}; "
                f"{r.old_contacts} {r.old_depth * 1e6:6.2f} | {np.round(r.rates, 5)}"
            )
    for tag, (res, _) in zip("AB", runs, strict=True):
        print(tag, res.status, "x+", np.round(res.steps[-1].x_plus, 5))
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except BallwalkError as exc:  # no gait, bad variant: one line, no traceback
        raise SystemExit(f"mujoco_plan_rejoin_log: {exc}") from None
