#!/usr/bin/env python
"""Semicircular-foot biped (Asano, sec. V): one MuJoCo rollout, saved, rendered to webm.

    python scripts/rollout_biped.py [--tset 0.7] [--steps 30] [--passive]
        [--param slope=0.05] [--out runs/biped] [--ghost linear|nonlinear|none]

Re-render the saved run later without simulating: ``ballwalk render runs/biped``.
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
    ap.add_argument("--tset", type=float, default=0.7, help="hip-angle settling time T_set (s)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument(
        "--passive", action="store_true", help="u = 0 (passive compass gait; use a slope)"
    )
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--out", type=Path, default=Path("runs/biped"))
    add_ghost_option(ap)
    args = ap.parse_args()
    options = {"passive": True} if args.passive else {"tset": args.tset}
    scenario = Scenario(
        walker="biped", steps=args.steps, params=parse_param_overrides(args.param), options=options
    )
    print(render_cli.simulate_save_render(scenario, args.out, args.ghost))


if __name__ == "__main__":
    main()
