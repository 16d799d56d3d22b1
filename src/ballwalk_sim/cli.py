"""The `ballwalk` command."""

from __future__ import annotations

import argparse
import os
import sys

# Small matrices everywhere: BLAS threads only contend (2-core machines). Before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import ballwalk_sim.glselect  # noqa: F401  (picks MUJOCO_GL before mujoco is imported)
from ballwalk_sim import __version__, floquet_cli, render_cli, report, sweep, walkers
from ballwalk_sim.cli_common import check_args
from ballwalk_sim.errors import BallwalkError

# Modules that add top-level commands (each has register_cli(subparsers)).
_COMMAND_MODULES = (report, render_cli, sweep, floquet_cli)
_WALKER_COMMANDS = ("stability", "rollout", "plan")


class OneLineParser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (exit 2), as every other user error."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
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
    _quiet_mujoco_warnings(debug)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        check_args(args)
        handler = args.handler
        if getattr(args, "policy", None) is not None:
            # lazy: dm_control (and its GL setup) loads only for --policy command lines
            from ballwalk_sim.envs.validate import main_hook

            handler = main_hook(args) or handler
        return int(handler(args) or 0)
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


def _quiet_mujoco_warnings(debug: bool) -> None:
    """MuJoCo prints its warnings (NaN state, unstable acceleration) to stdout, mixing them into
    --json output, and writes MUJOCO_LOG.TXT into the working folder; every run loop records
    them as status ``diverged`` instead. BALLWALK_DEBUG=1 shows them on stderr."""
    import warnings

    import mujoco

    if not debug:  # numpy's overflow warnings of a diverging run: its status says it
        warnings.simplefilter("ignore", RuntimeWarning)

    def warn(message: str) -> None:
        if debug:
            print(f"ballwalk: mujoco warning: {message}", file=sys.stderr)

    mujoco.set_mju_user_warning(warn)


if __name__ == "__main__":
    sys.exit(main())
