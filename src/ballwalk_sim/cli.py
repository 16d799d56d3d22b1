"""The `ballwalk` command."""

from __future__ import annotations

import argparse
import os
import sys

# Small matrices everywhere: BLAS threads only contend (2-core machines). Before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import ballwalk_sim.glselect  # noqa: F401  (picks MUJOCO_GL before mujoco is imported)
from ballwalk_sim import __version__, floquet_cli, render_cli, report, sweep, walkers
from ballwalk_sim.errors import BallwalkError

# Modules that add top-level commands (each has register_cli(subparsers)).
_COMMAND_MODULES = (report, render_cli, sweep, floquet_cli)
_WALKER_COMMANDS = ("stability", "rollout", "plan")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ballwalk",
        description="Validate reduced-model gait predictions against full MuJoCo simulation.",
    )
    parser.add_argument("--version", action="version", version=f"ballwalk-sim {__version__}")
    top = parser.add_subparsers(dest="command", metavar="COMMAND")
    top.required = True
    groups: dict[str, argparse._SubParsersAction] = {}
    helps = {
        "stability": "step-to-step stability (Q-bar) over T_set: theory and MuJoCo",
        "rollout": "simulate one walker for N steps",
        "plan": "compute a gait plan (cyclic initial state)",
    }
    for command in _WALKER_COMMANDS:
        sub = top.add_parser(command, help=helps[command])
        groups[command] = sub.add_subparsers(dest="walker", metavar="WALKER")
        groups[command].required = True
    for module in walkers.available().values():
        module.register_cli(groups)
    for module in _COMMAND_MODULES:
        module.register_cli(top)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point: one-line errors, no tracebacks unless BALLWALK_DEBUG=1."""
    debug = os.environ.get("BALLWALK_DEBUG") == "1"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        return int(args.handler(args) or 0)
    except BallwalkError as exc:
        if debug:
            raise
        print(f"ballwalk: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ballwalk: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: still one line for the user
        if debug:
            raise
        print(
            f"ballwalk: internal error: {type(exc).__name__}: {exc} "
            "(set BALLWALK_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
