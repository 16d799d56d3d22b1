#!/usr/bin/env python
"""Every Asano (seed 002) figure this testbed reproduces, into one folder.

Rimless wheel with torso: Fig. 4 (Q-bar vs T_set) and Fig. 5 (equilibrium pre-impact speed vs
T_set); semicircular-foot biped: Fig. 8 (Q-bar vs T_set) and Fig. 7 (energy over a few steps,
nonlinear vs linearized). Each plot puts analytic, linear, nonlinear and (with MuJoCo, the
default) MuJoCo on one axis; the data behind each PNG is saved beside it.

    python scripts/reproduce_asano.py [--out figures/asano] [--no-mujoco]
        [--tset-wheel 0.3:1.5:25] [--tset-biped START:STOP:N]
"""

import argparse
import shutil
import sys
from pathlib import Path

from ballwalk_sim.cli import main as ballwalk


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("figures/asano"))
    ap.add_argument("--no-mujoco", action="store_true", help="theory and references only")
    ap.add_argument("--tset-wheel", default=None, help="T_set grid START:STOP:N (s)")
    ap.add_argument("--tset-biped", default=None, help="T_set grid START:STOP:N (s)")
    args = ap.parse_args()
    failed = []
    for walker, grid in (("rimless-wheel", args.tset_wheel), ("biped", args.tset_biped)):
        work = args.out / "runs" / walker
        cmd = ["stability", walker, "--out", str(work)]
        cmd += [] if args.no_mujoco else ["--mujoco"]
        cmd += ["--tset", grid] if grid else []
        print(f"ballwalk {' '.join(cmd)}", file=sys.stderr)
        if ballwalk(cmd) != 0:
            failed.append(walker)
            continue
        for path in sorted(work.iterdir()):  # the figures (and their data) into one folder
            if path.suffix in (".png", ".json", ".csv"):
                shutil.copy2(path, args.out / f"{walker}_{path.name}")
    print(f"figures in {args.out}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
