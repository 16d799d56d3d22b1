"""Shared CLI pieces: common options, scenario from arguments, output of results."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ballwalk_sim.analysis.stability_table import tset_grid
from ballwalk_sim.control.spec import read_toml
from ballwalk_sim.errors import BallwalkError, NoGaitError
from ballwalk_sim.formatting import cell
from ballwalk_sim.jsonio import dumps
from ballwalk_sim.plant import parse_param_overrides
from ballwalk_sim.render import Filmable, render_result_video
from ballwalk_sim.scenario_check import check_model, check_scenario
from ballwalk_sim.sim.prediction import GHOST_CHOICES
from ballwalk_sim.sim.result import NO_GAIT, RolloutResult
from ballwalk_sim.sim.rundir import check_run_dir_target, check_writable, save_run
from ballwalk_sim.sim.scenario import Scenario, parse_push
from ballwalk_sim.variants import PAPER, known_variants, load_variant


def parse_range(text: str) -> list[float]:
    """``START:STOP:N`` -> N evenly spaced values (inclusive); a single number -> [number]."""

    parts = text.split(":")
    try:
        if len(parts) == 1:
            value = float(parts[0])
            if not math.isfinite(value):
                raise ValueError
            return [value]
        if len(parts) == 3:
            start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or n > MAX_RANGE or not (math.isfinite(start) and math.isfinite(stop)):
                raise ValueError
            if stop < start:
                raise BallwalkError(
                    f"range '{text}' descends: give START <= STOP (values are listed ascending)"
                )
            if n == 1:
                return [start]
            return [start + (stop - start) * i / (n - 1) for i in range(n)]
    except ValueError:
        pass
    raise BallwalkError(
        f"expected START:STOP:N (finite numbers, 1 <= N <= {MAX_RANGE}) or a number, got '{text}'"
    )


MAX_RANGE = 10_000  # values of one command-line range


def check_args(args: argparse.Namespace) -> None:
    """Checks every command's common flags before its handler runs (so nothing is simulated or
    written on bad input): counts >= 1, seed >= 0, finite noise >= 0, a push within the run,
    a --model with the walker's bodies, joints and actuators, a readable --controller, and
    --out / --video / --still places that can be written."""
    from ballwalk_sim import walkers  # at call time: the walker modules import this module

    for flag in ("steps", "workers", "batch_size", "threads", "starts", "max_cases"):
        value = getattr(args, flag, None)
        if value is not None and value < 1:
            raise BallwalkError(f"--{flag.replace('_', '-')} must be >= 1, got {value}")
    if getattr(args, "seed", None) is not None and args.seed < 0:
        raise BallwalkError(f"--seed must be >= 0, got {args.seed}")
    noise = getattr(args, "noise", None)
    if noise is not None and not (math.isfinite(noise) and noise >= 0):
        raise BallwalkError(f"--noise must be a finite number >= 0 (N m), got {noise}")
    push = parse_push(getattr(args, "push", None))
    steps = getattr(args, "steps", None)
    if push is not None and steps is not None and not 0 <= push.step < steps:
        raise BallwalkError(
            f"--push step must be in [0, {steps - 1}] (the run has --steps {steps}), "
            f"got {push.step}"
        )
    walker = getattr(args, "walker", None)
    if isinstance(walker, list):  # validate --walker W ...
        known = walkers.available()
        unknown = [w for w in walker if w not in known]
        if unknown:
            raise BallwalkError(
                f"unknown walker(s) {', '.join(unknown)} (known: {', '.join(known)})"
            )
    model = getattr(args, "model", None)
    if model is not None and isinstance(walker, str):
        check_model(walkers.get(walker), str(model))
    if getattr(args, "controller", None) is not None:
        read_toml(args.controller)
    out = getattr(args, "out", None)
    if out is not None:
        if args.command == "rollout":
            check_run_dir_target(Path(out))
        elif args.command == "render":
            check_writable(Path(out).parent, "--out", Path(out))
        else:
            if Path(out).exists() and not Path(out).is_dir():
                raise BallwalkError(f"--out {out} is a file, not a folder")
            check_writable(Path(out), "--out")
    if getattr(args, "ghost", "none") != "none" and args.command == "rollout" and not args.video:
        raise BallwalkError("--ghost draws into the video: give --video FILE as well")
    for flag in ("video", "still"):
        path = getattr(args, flag, None)
        if path is not None:
            if Path(path).is_dir():
                raise BallwalkError(f"--{flag} {path} is a folder, not a file")
            check_writable(Path(path).parent, f"--{flag}", Path(path))


def add_plant_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="plant parameter override (repeatable; SI units; the controller keeps nominal)",
    )
    parser.add_argument("--model", default=None, help="MJCF path instead of the bundled model")
    parser.add_argument(
        "--controller", default=None, help="controller TOML instead of the bundled spec"
    )


def add_variant_option(parser: argparse.ArgumentParser, walker: str) -> None:
    """``--variant NAME``: the walker's named model variants (models/variants/), 'paper' first."""
    names = [n for n in known_variants() if load_variant(n).walker in (None, walker)]
    parser.add_argument(
        "--variant",
        choices=names,
        default=PAPER,
        help="named model variant, the nominal model of plant and controller (default: paper)",
    )


def add_rollout_options(parser: argparse.ArgumentParser, steps: int) -> None:
    """Options every `ballwalk rollout WALKER` takes."""
    add_plant_options(parser)
    parser.add_argument("--steps", type=int, default=steps, help="number of steps (impacts)")
    parser.add_argument("--seed", type=int, default=0, help="RNG seed (noise, perturbations)")
    parser.add_argument(
        "--noise",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="Gaussian actuator-torque noise, N m, per control period",
    )
    parser.add_argument(
        "--push",
        default=None,
        metavar="STEP:IMPULSE",
        help="horizontal impulsive push (N s, +x forward) at the given step",
    )
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument("--out", type=Path, default=None, help="save the run folder here")
    parser.add_argument("--video", type=Path, default=None, help="render a webm/mp4/gif of the run")
    add_ghost_option(parser)
    add_policy_option(parser)


def add_ghost_option(parser: argparse.ArgumentParser) -> None:
    """``--ghost linear|nonlinear|none``: which model's prediction a video draws beside the
    simulated walker (default none: drawing one integrates the walker's theory as well)."""
    parser.add_argument(
        "--ghost",
        choices=GHOST_CHOICES,
        default="none",
        help="draw this model's prediction of the same run (same plan, start state and seed) "
        "as a translucent ghost in the video (default none)",
    )


def add_policy_option(parser: argparse.ArgumentParser) -> None:
    """`--policy MODULE:CALLABLE`: a user's controller through ballwalk_sim.envs."""
    parser.add_argument(
        "--policy",
        default=None,
        metavar="MODULE:CALLABLE",
        help="run this policy(time_step) -> action through the dm_control environment",
    )


def scenario_from_args(walker: str, args: argparse.Namespace, **options: Any) -> Scenario:
    """Build the Scenario that a rollout command describes."""
    options = {k: v for k, v in options.items() if v is not None}
    if getattr(args, "model", None):
        options["model"] = str(args.model)
    scenario = Scenario(
        walker=walker,
        steps=args.steps,
        seed=args.seed,
        params=parse_param_overrides(args.param),
        controller=args.controller,
        noise_sigma=args.noise,
        push=parse_push(args.push),
        options=options,
        variant=getattr(args, "variant", PAPER),
    )
    check_scenario(scenario)
    return scenario


def print_json(obj: Any) -> None:
    sys.stdout.write(dumps(obj) + "\n")


def finish_rollout(
    args: argparse.Namespace,
    scenario: Scenario,
    result: RolloutResult,
    human: str,
    walker: Filmable,
) -> int:
    """Save/render if asked, print JSON or the human summary; exit code 0 (status in output).

    A run without a gait (status no_gait: nothing was simulated) is a one-line error instead
    (exit 2), and nothing is written. ``walker`` (its plant and camera body) films the run for
    ``--video``."""

    if result.status == NO_GAIT:
        raise NoGaitError(result.message or f"no gait for this {scenario.walker} scenario")
    if args.out is not None:
        save_run(args.out, scenario, result)
    if args.video is not None:
        render_result_video(walker, scenario, result, args.video, ghost=args.ghost)
    if args.json:
        print_json(result.to_json())
    else:
        print(human)
    return 0


def format_table(headers: list[str], rows: list[list[Any]]) -> str:
    """Fixed-width text table; floats with 6 significant digits, None as '-'."""

    cells = [[cell(v) for v in row] for row in rows]
    widths = [
        max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)
    ]
    lines = ["  ".join(h.rjust(w) for h, w in zip(headers, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    return "\n".join(lines)


# --- `stability` and T_set rollouts, shared by the output-following walkers --------------------


def add_stability_parser(
    commands, name: str, help: str, default_tset: str, mujoco_help: str, out_help: str, handler
) -> None:
    """`ballwalk stability NAME --tset START:STOP:N [--mujoco] [--json] [--out DIR]`."""
    st = commands["stability"].add_parser(name, help=help)
    st.add_argument(
        "--tset",
        default=default_tset,
        metavar="START:STOP:N",
        help=f"T_set grid in s (default {default_tset})",
    )
    st.add_argument("--mujoco", action="store_true", help=mujoco_help)
    st.add_argument("--json", action="store_true", help="one JSON object {rows: [...]}")
    st.add_argument("--out", type=Path, default=None, help=out_help)
    add_plant_options(st)
    st.set_defaults(handler=handler)


def add_tset_rollout_parser(
    commands, name: str, help: str, steps: int, passive_help: str, handler
) -> None:
    """`ballwalk rollout NAME [--tset T] [--passive]` plus the common rollout options."""
    ro = commands["rollout"].add_parser(name, help=help)
    add_rollout_options(ro, steps=steps)
    ro.add_argument(
        "--tset", type=float, default=None, help="T_set in s (default: the controller file's, 0.7)"
    )
    ro.add_argument("--passive", action="store_true", help=passive_help)
    ro.set_defaults(handler=handler)


# s: a stance phase of the walkers lasts about a second; beyond this no gait exists, and the
# theory's exponentials of T_set overflow (e.g. 1e300)
TSET_MAX = 10.0


def tset_rollout_scenario(walker: str, args: argparse.Namespace) -> Scenario:
    """The Scenario of `rollout rimless-wheel|biped`, with --tset and --steps checked."""

    if args.tset is not None and not 0 < args.tset <= TSET_MAX:
        raise BallwalkError(f"--tset must be in (0, {TSET_MAX:g}] s, got {args.tset}")
    if args.steps < 1:
        raise BallwalkError("--steps must be >= 1")
    return scenario_from_args(walker, args, tset=args.tset, passive=True if args.passive else None)


def stability_rows(
    args: argparse.Namespace, load: Callable, stability_row: Callable, what: str
) -> tuple[list, list]:
    """Parse --tset and --param, run the walker's ``stability_row`` over the grid
    (analysis.stability_table.tset_grid; ``load(overrides, model)`` compiles its plant) and
    refuse a range without any gait."""

    tsets = parse_range(args.tset)
    if any(not 0 < t <= TSET_MAX for t in tsets):
        raise BallwalkError(f"--tset values must be in (0, {TSET_MAX:g}] s, got {args.tset}")
    overrides = parse_param_overrides(args.param)
    rows, extras = tset_grid(
        load,
        stability_row,
        tsets,
        args.mujoco,
        overrides,
        args.model,
        args.controller,
        show_progress=not args.json,
    )
    if not any(r["valid"] for r in rows):
        reasons = "; ".join(f"T_set={r['tset']:g}: {e['reason']}" for r, e in zip(rows, extras))
        raise NoGaitError(f"no {what} in the requested T_set range ({reasons})")
    return rows, extras


def print_stability_table(
    rows: list[dict], extras: list[dict], headers: list[str], keys: list[str]
) -> None:
    """The terminal table of `stability` and one line per T_set without a gait."""
    print(format_table(headers, [[r[k] for k in keys] for r in rows]))
    for r, e in zip(rows, extras):
        if not r["valid"]:
            print(f"T_set = {r['tset']:g} s: no gait ({e['reason']})")
