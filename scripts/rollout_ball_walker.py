#!/usr/bin/env python
"""Ball walker (Zheng & Yamane): one MuJoCo rollout, saved as a run folder, rendered to webm.

    python scripts/rollout_ball_walker.py [--speed 0.2] [--steps 20] [--swing kinematic|contact]
        [--noise 0.2] [--param m2=70 --param I2=15] [--no-reset] [--out runs/ball_walker]
        [--ghost linear|nonlinear|none]

Re-render the saved run later without simulating: ``ballwalk render runs/ball_walker``.
"""

from ballwalk_sim import glselect

glselect.select_gl()  # MUJOCO_GL must be chosen before anything imports mujoco

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

from ballwalk_sim import render_cli  # noqa: E402
from ballwalk_sim.cli_common import add_ghost_option  # noqa: E402
from ballwalk_sim.plant import parse_param_overrides  # noqa: E402
from ballwalk_sim.sim.scenario import Scenario  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=0.2, help="planned rolling speed (rad/s)")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--swing", choices=("kinematic", "contact"), default="kinematic")
    ap.add_argument("--noise", type=float, default=0.0, help="ankle-torque noise sigma (N m)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-reset", action="store_true", help="Section V swing-leg reset off")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--out", type=Path, default=Path("runs/ball_walker"))
    add_ghost_option(ap)
    args = ap.parse_args()
    # the kinematic swing walks the paper-literal plan, the contact swing needs the bounded one
    options = {
        "speed": args.speed,
        "reset": not args.no_reset,
        "swing": args.swing,
        "bounded": args.swing == "contact",
    }
    scenario = Scenario(
        walker="ball-walker",
        steps=args.steps,
        seed=args.seed,
        noise_sigma=args.noise,
        params=parse_param_overrides(args.param),
        options=options,
    )
    print(render_cli.simulate_save_render(scenario, args.out, args.ghost))


if __name__ == "__main__":
    main()
