"""Shared CLI pieces: common options, scenario from arguments, output of results."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ballwalk_sim.analysis.stability_table import tset_grid
from ballwalk_sim.errors import BallwalkError, NoGaitError
from ballwalk_sim.formatting import cell
from ballwalk_sim.jsonio import dumps
from ballwalk_sim.plant import parse_param_overrides
from ballwalk_sim.render import Filmable, render_result_video
from ballwalk_sim.sim.result import RolloutResult
from ballwalk_sim.sim.rundir import save_run
from ballwalk_sim.sim.scenario import Scenario, parse_push
from ballwalk_sim.variants import PAPER, known_variants, load_variant


def parse_range(text: str) -> list[float]:
    """``START:STOP:N`` -> N evenly spaced values (inclusive); a single number -> [number]."""

    parts = text.split(":")
    try:
        if len(parts) == 1:
            return [float(parts[0])]
        if len(parts) == 3:
            start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise ValueError
            if n == 1:
                return [start]
            return [start + (stop - start) * i / (n - 1) for i in range(n)]
    except ValueError:
        pass
    raise BallwalkError(f"expected START:STOP:N or a number, got '{text}'")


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
    parser.add_argument("--video", type=Path, default=None, help="render an mp4/gif of the run")


def scenario_from_args(walker: str, args: argparse.Namespace, **options: Any) -> Scenario:
    """Build the Scenario that a rollout command describes."""
    options = {k: v for k, v in options.items() if v is not None}
    if getattr(args, "model", None):
        options["model"] = str(args.model)
    return Scenario(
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
    ``walker`` (its plant and camera body) films the run for ``--video``."""
    if args.out is not None:
        save_run(args.out, scenario, result)
    if args.video is not None:
        render_result_video(walker, scenario, result, args.video)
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


def tset_rollout_scenario(walker: str, args: argparse.Namespace) -> Scenario:
    """The Scenario of `rollout rimless-wheel|biped`, with --tset and --steps checked."""

    if args.tset is not None and not args.tset > 0:
        raise BallwalkError(f"--tset must be positive, got {args.tset}")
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
    if any(not t > 0 for t in tsets):
        raise BallwalkError("--tset values must be positive")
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
