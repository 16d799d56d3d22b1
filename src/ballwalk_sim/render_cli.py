"""`ballwalk render RUN_DIR` and the rollout scripts: film saved or fresh runs of registered
walkers (the walker's plant and camera body come from the registry)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ballwalk_sim import walkers
from ballwalk_sim.cli_common import add_ghost_option
from ballwalk_sim.render import (
    RenderOptions,
    check_video_path,
    render_result_video,
    write_scenario_video,
)
from ballwalk_sim.sim.rundir import load_run, save_run
from ballwalk_sim.sim.scenario import Scenario


def simulate_save_render(scenario: Scenario, out_dir: Path, ghost: str = "none") -> str:
    """Simulate ``scenario`` once (trace recorded), save it as a run folder ``out_dir`` and
    render ``out_dir/video.webm`` from the trace (with the ``ghost`` prediction); returns a
    one-line account of what it did. The body of the scripts/rollout_*.py scripts."""
    walker = walkers.get(scenario.walker)
    result = walker.run_scenario(scenario, record_trace=True)
    save_run(out_dir, scenario, result)
    video = render_result_video(walker, scenario, result, Path(out_dir) / "video.webm", ghost=ghost)
    return (
        f"status {result.status}, {len(result.steps)} steps; run folder {out_dir}; "
        f"video {video or 'not written'}" + (f"\n{result.message}" if result.message else "")
    )


def render_run(
    run_dir: Path,
    out: Path | None = None,
    options: RenderOptions | None = None,
    poster: Path | None = None,
    ghost: str = "none",
) -> Path:
    """Render a saved run folder (scenario.json, result.json, trace.npz) without simulating
    it; ``poster``: also save the middle frame there as PNG; ``ghost``: draw that prediction
    of the saved scenario (computed from the scenario, not simulated in MuJoCo)."""
    scenario, result_json, trace = load_run(Path(run_dir))
    out = check_video_path(Path(out) if out is not None else Path(run_dir) / "video.webm", "--out")
    status = str(result_json.get("status", ""))
    walker = walkers.get(scenario.walker)
    return write_scenario_video(walker, scenario, trace, status, out, options, poster, ghost)[0]


def add_render_options(parser: argparse.ArgumentParser) -> None:
    """Frame size, fps, playback speed, shadows/reflections and caption flags."""
    d = RenderOptions()
    parser.add_argument("--width", type=int, default=d.width, help="pixels")
    parser.add_argument("--height", type=int, default=d.height, help="pixels")
    parser.add_argument("--fps", type=float, default=d.fps, help="video frames per second")
    parser.add_argument(
        "--speed",
        type=float,
        default=d.speed,
        help="simulated seconds per video second (0.5: slow motion)",
    )
    parser.add_argument(
        "--shadows",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="shadows (default: only on a hardware GPU)",
    )
    parser.add_argument(
        "--reflections",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="floor reflections (default: only on a hardware GPU)",
    )
    parser.add_argument("--no-caption", action="store_true", help="no time/step/status caption")
    add_ghost_option(parser)
    parser.add_argument(
        "--max-seconds",
        type=float,
        default=None,
        help="render only the first this-many simulated seconds",
    )


def options_from_args(args: argparse.Namespace) -> RenderOptions:
    return RenderOptions(
        width=args.width,
        height=args.height,
        fps=args.fps,
        speed=args.speed,
        shadows=args.shadows,
        reflections=args.reflections,
        caption=not args.no_caption,
        max_seconds=args.max_seconds,
    ).validated()


def _handle_render(args: argparse.Namespace) -> int:
    path = render_run(args.run_dir, args.out, options_from_args(args), args.still, args.ghost)
    print(f"wrote {path}" + (f" and {args.still}" if args.still else ""))
    return 0


def register_cli(top: argparse._SubParsersAction) -> None:
    p = top.add_parser(
        "render", help="render a saved run folder to webm/mp4/gif (no re-simulation)"
    )
    p.add_argument(
        "run_dir",
        type=Path,
        metavar="RUN_DIR",
        help="folder written by `ballwalk rollout ... --out RUN_DIR`",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="video file (.webm, .mp4 or .gif; default RUN_DIR/video.webm)",
    )
    p.add_argument("--still", type=Path, default=None, help="also save the middle frame (PNG)")
    add_render_options(p)
    p.set_defaults(handler=_handle_render)
