#!/usr/bin/env python
"""Every Zheng & Yamane (seed 000) figure this testbed reproduces, into one folder.

Fig. 4-5: optimal initial states of the cyclic-gait optimization coloured by cost and by energy
(`ballwalk plan ball-walker --out`). Fig. 7-9: phase portraits of the walking cycles (first step
red, last steps blue/green), nominal and the paper's disturbance cases (a) and (b), the linear
model's prediction beside MuJoCo, and the per-step rolling speed against the desired speed
(`ballwalk rollout ball-walker [--linear] --out`). The data behind each PNG is saved beside it.

    python scripts/reproduce_zheng_yamane.py [--out figures/zheng_yamane] [--steps 100]
        [--no-mujoco]
"""

import argparse
import shutil
import sys
from pathlib import Path

from ballwalk_sim.cli import main as ballwalk

# The paper's cases: (name, figure, extra rollout arguments).
CASES = (
    ("nominal", "fig7", ["--speed", "0.2"]),
    (
        "case_a",
        "fig8",
        ["--speed", "0.2", "--param", "m2=70", "--param", "I2=15", "--noise", "0.2"],
    ),
    (
        "case_b",
        "fig9",
        ["--speed", "0.4", "--param", "m2=80", "--param", "I2=20", "--noise", "0.5"],
    ),
)


def collect(work: Path, out: Path, prefix: str) -> int:
    """Copy the PNGs a command wrote (and their CSV/JSON data) into ``out``, prefixed."""
    n = 0
    for path in sorted(work.glob("*.png")):
        for src in (path, path.with_suffix(".json"), path.with_suffix(".csv")):
            if src.is_file():
                shutil.copy2(src, out / f"{prefix}_{src.name}")
        n += 1
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("figures/zheng_yamane"))
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--starts", type=int, default=100, help="random starts of the optimizer")
    ap.add_argument("--no-mujoco", action="store_true", help="linear model only")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    runs = args.out / "runs"
    commands = [("fig4_5_plan", ["plan", "ball-walker", "--starts", str(args.starts)])]
    for name, fig, extra in CASES:
        base = ["rollout", "ball-walker", "--steps", str(args.steps), "--seed", "0", *extra]
        commands.append((f"{fig}_{name}_linear", [*base, "--linear"]))
        if not args.no_mujoco:
            commands.append((f"{fig}_{name}_mujoco", base))
    failed, figures = [], 0
    for prefix, cmd in commands:
        work = runs / prefix
        cmd = [*cmd, "--out", str(work)]
        print(f"ballwalk {' '.join(cmd)}", file=sys.stderr)
        if ballwalk(cmd) != 0:
            failed.append(prefix)
        figures += collect(work, args.out, prefix) if work.is_dir() else 0
    print(f"{figures} figures in {args.out}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
