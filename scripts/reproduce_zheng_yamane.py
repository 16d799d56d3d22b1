#!/usr/bin/env python
"""Every Zheng & Yamane (seed 000) figure this testbed reproduces, into one folder.

Fig. 4-5: optimal initial states of the cyclic-gait optimization coloured by cost and by energy
(`ballwalk plan ball-walker --out`). The walks of Fig. 7-9 (nominal, the paper's disturbance
cases (a) and (b)) are run on the linear model and in MuJoCo (`ballwalk rollout ball-walker
[--linear] --out`); for each, the per-step rolling speed of both is plotted against the desired
speed, and any figures the rollouts write are collected. The data behind each PNG is beside it.
MuJoCo's side of Fig. 7-9(a), the cylinder-roll phase portrait (first step red, last steps
blue/green, each step from a dot to a square), is drawn from the saved trace. (The linear
model's portraits and panels (b)-(d) need per-step state trajectories, which the ball-walker
rollout does not save yet; ``ballwalk_sim.plots.phase_portrait`` draws them once it does.)

    python scripts/reproduce_zheng_yamane.py [--out figures/zheng_yamane] [--steps 100]
        [--no-mujoco]
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

from ballwalk_sim import walkers
from ballwalk_sim.cli import main as ballwalk
from ballwalk_sim.plots import new_figure, plot_per_step, save_figure, trace_phase_portrait
from ballwalk_sim.sim.rundir import load_run
from ballwalk_sim.walkers.ball_walker import DEFAULT_STEP_TIME

STEP_TIME = DEFAULT_STEP_TIME  # s, the rollouts' step time T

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


def speed_figure(
    runs: Path, fig: str, name: str, speed: float, step_time: float, out: Path
) -> Path | None:
    """Rolling speed per step (roll / step duration) of the linear model and MuJoCo."""
    series = {}
    for sim, label in (("linear", "linear model"), ("mujoco", "MuJoCo")):
        result = runs / f"{fig}_{name}_{sim}" / "result.json"
        if result.is_file():
            steps = json.loads(result.read_text())["steps"]
            series[label] = [s["roll"] / s.get("duration", step_time) for s in steps]
    if not series:
        return None
    f, ax = new_figure()
    plot_per_step(ax, series, target=speed, ylabel="rolling speed per step (rad/s)")
    ax.set_title(f"ball walker, {name.replace('_', ' ')}: rolling speed per step")
    return save_figure(f, out / f"{fig}_{name}_speed_per_step.png", series)


def roll_portrait(runs: Path, fig: str, name: str, out: Path) -> Path | None:
    """Cylinder roll vs roll rate per step from a saved MuJoCo run (Fig. 7-9 (a))."""
    run = runs / f"{fig}_{name}_mujoco"
    if not (run / "trace.npz").is_file():
        return None
    scenario, result, trace = load_run(run)
    model = walkers.get(scenario.walker).make_plant(scenario).model
    title = f"ball walker, {name.replace('_', ' ')}, MuJoCo ({result['status']})"
    return trace_phase_portrait(
        model, trace, "cyl_rot", out / f"{fig}_{name}_roll_phase.png", title
    )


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
    for name, fig, extra in CASES:
        speed = float(extra[extra.index("--speed") + 1])
        figures += speed_figure(runs, fig, name, speed, STEP_TIME, args.out) is not None
        figures += roll_portrait(runs, fig, name, args.out) is not None
    print(f"{figures} figures in {args.out}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
