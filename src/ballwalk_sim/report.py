"""`ballwalk validate`: every walker on its defaults, prediction vs MuJoCo, one report folder.

For each registered walker this calls ``validate(out_dir/<walker>, quick)`` (a walker that
raises is recorded as failed, the others still run), renders one video per walker (the
videos its validate() returned, else a rollout recorded and rendered here, WebM with the
linear model's prediction as a ghost: the walker's ``video_scenario(quick)`` or, where that is
None, its defaults for a few steps), and writes

* ``summary.json``: every prediction-vs-measurement row of this invocation (quantity, predicted,
  measured, absolute and relative error, tolerance, pass/fail), per-walker status and timings,
  total wall time and the fraction of it spent rendering;
* ``summary.md``: the same as markdown;
* ``index.html``: self-contained apart from the figures and videos beside it (relative links
  into the same folder); the first screen states which predictions MuJoCo confirmed, which it
  did not, and by how much.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import json
import platform
import sys
import time
import traceback
import warnings
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import mujoco

from ballwalk_sim import __version__, glselect, render, walkers
from ballwalk_sim.analysis.compare import KINDS, MUJOCO_VS_PREDICTION, REPORTED, ValidationSection
from ballwalk_sim.cli_common import add_policy_option
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import dumps, write_json_atomic
from ballwalk_sim.plots import FigureWarning, error_overview
from ballwalk_sim.progress import progress
from ballwalk_sim.render import save_frame
from ballwalk_sim.report_pages import headline, html_page, markdown_page, rel_path
from ballwalk_sim.sim.rundir import save_run
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.params import SWING_MASS_MODELS
from ballwalk_sim.variants import PAPER, known_variants, load_variant

# Short default rollout rendered for a walker whose validate() returned no video:
# (steps, width, height, fps, max simulated seconds), quick and full; the full run films at
# least 10 s of motion (11 steps of the Asano walkers' ~1.0-1.2 s; the ball walker's
# video_scenario asks for its own 22 steps of 0.5 s).
# `--quick` must finish in QUICK_BUDGET_S on 2 cores; each walker's validate() gets about
# QUICK_SHARE_S of it (a walker over its share is flagged in the report).
QUICK_BUDGET_S = 120.0
QUICK_SHARE_S = 25.0
VIDEO_SETTINGS = {True: (4, 320, 240, 15.0, 4.0), False: (11, 640, 480, 30.0, None)}
# The ghost each video draws: the paper's linear model (the walker's analytic predictions are
# made on it), integrated from the filmed run's own start state; WebM (VP9) plays in Chromium.
VIDEO_GHOST = "linear"
VIDEO_SUFFIX = ".webm"


@dataclass
class WalkerOutcome:
    """One walker's part of a validate invocation."""

    name: str
    section: ValidationSection | None = None
    error: str | None = None  # one line: why validate() failed
    error_detail: str = ""  # traceback, for the report
    validate_s: float = 0.0
    video_s: float = 0.0
    render_s: float = 0.0
    video_note: str = ""
    posters: dict[str, str] = field(default_factory=dict)  # video path -> poster png
    variant: str = PAPER  # the model variant this walker ran (variants.py)
    figure_problems: list[str] = field(default_factory=list)  # plots/style.py problems()


@dataclass
class ValidationReport:
    """All outcomes, totals and where the files are."""

    out_dir: Path
    quick: bool
    outcomes: list[WalkerOutcome]
    wall_s: float
    render_s: float
    render_frames: int
    command: str = ""
    embed: bool = False  # PNGs inlined into index.html as data URIs
    variant: str = PAPER  # --variant (its walker ran it; the others their paper model)

    @property
    def sections(self) -> list[ValidationSection]:
        return [o.section for o in self.outcomes if o.section is not None]

    @property
    def rows(self) -> list[dict[str, Any]]:
        return [_row_dict(self, s, r) for s in self.sections for r in s.rows]

    @property
    def failed(self) -> list[WalkerOutcome]:
        return [o for o in self.outcomes if o.error is not None]


def _row_dict(report: ValidationReport, section: ValidationSection, row) -> dict[str, Any]:
    """A row of summary.json: the row's fields, its error over tolerance, and the figure that
    shows it and the data file behind it (paths relative to the report folder, or None)."""
    d = row.to_dict()
    err = d["abs_error"] if d["tolerance_kind"] == "abs" else d["rel_error"]
    tol = d["tolerance"]
    d["error_over_tolerance"] = (err / tol) if (err is not None and tol) else None
    figure = Path(row.figure) if row.figure else None
    data = figure.with_suffix(".json") if figure is not None else section.data
    d["figure"] = rel_path(report, figure, row.walker) if figure and figure.is_file() else None
    d["data"] = rel_path(report, data, row.walker) if data and Path(data).is_file() else None
    return d


def kind_counts(rows: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Per row kind (compare.KINDS): rows, checked (with a tolerance), confirmed, not confirmed."""
    out = {}
    for kind in KINDS:
        sel = [r for r in rows if r["kind"] == kind]
        checked = [r for r in sel if r["passed"] is not None]
        ok = sum(1 for r in checked if r["passed"])
        out[kind] = {
            "rows": len(sel),
            "checked": len(checked),
            "confirmed": ok,
            "not_confirmed": len(checked) - ok,
        }
    return out


# --- running -------------------------------------------------------------------------------


def run_validation(
    out_dir: Path,
    quick: bool = False,
    only: list[str] | None = None,
    video: bool = True,
) -> list[ValidationSection]:
    """Run every walker's validation into ``out_dir/<walker>/`` and write the report files.

    Returns the sections of the walkers that succeeded (see ``validate_all`` for everything).
    """
    return validate_all(out_dir, quick=quick, only=only, video=video).sections


def validate_all(
    out_dir: Path,
    quick: bool = False,
    only: list[str] | None = None,
    video: bool = True,
    command: str = "",
    embed: bool = False,
    variant: str = PAPER,
    swing_mass: str = "none",
) -> ValidationReport:
    """Run the walkers, render their videos, write summary.json, summary.md and index.html.

    ``variant``: a named model variant (models/variants/) for the walker it belongs to; the
    other walkers run their paper model. ``swing_mass`` (the ball walker's ``--swing-mass``):
    passed to the walkers whose ``validate`` takes it."""

    out_dir = Path(out_dir)
    registry = walkers.available()
    if only:
        unknown = [w for w in only if w not in registry]
        if unknown:
            raise BallwalkError(
                f"unknown walker(s) {', '.join(unknown)} (known: {', '.join(registry)})"
            )
    names = [n for n in registry if not only or n in only]
    owner = load_variant(variant).walker
    if owner is not None and owner not in names:
        raise BallwalkError(f"variant '{variant}' is a {owner} variant; {owner} is not validated")
    out_dir.mkdir(parents=True, exist_ok=True)  # after the checks: no empty folder left
    t0 = time.perf_counter()
    render_s0, frames0 = render.STATS.seconds, render.STATS.frames
    outcomes: list[WalkerOutcome] = []
    bar = progress(names, desc="validate", unit="walker")
    for name in bar:
        bar.set_postfix_str(name)
        print(f"[validate] {name} ...", file=sys.stderr, flush=True)
        # walkers may print; keep stdout clean for --json (their output goes to stderr)
        with contextlib.redirect_stdout(sys.stderr):
            own = variant if name == owner else PAPER
            outcome = _validate_one(name, registry[name], out_dir, quick, own, swing_mass)
            if video and outcome.section is not None:
                _ensure_video(outcome, registry[name], out_dir, quick, own)
        outcomes.append(outcome)
    report = ValidationReport(
        out_dir=out_dir,
        quick=quick,
        outcomes=outcomes,
        wall_s=0.0,
        render_s=render.STATS.seconds - render_s0,
        render_frames=render.STATS.frames - frames0,
        command=command,
        embed=embed,
        variant=variant,
    )
    _overview_figure(report)
    report.wall_s = time.perf_counter() - t0
    write_report(report)
    return report


def _validate_one(
    name: str, module, out_dir: Path, quick: bool, variant: str = PAPER, swing_mass: str = "none"
) -> WalkerOutcome:

    outcome = WalkerOutcome(name, variant=variant)
    walker_dir = out_dir / name
    walker_dir.mkdir(parents=True, exist_ok=True)
    start, r0 = time.perf_counter(), render.STATS.seconds
    try:
        # only a walker with variants takes the argument (the others run their paper model)
        kwargs: dict[str, Any] = {} if variant == PAPER else {"variant": variant}
        if swing_mass != "none" and "swing_mass" in inspect.signature(module.validate).parameters:
            kwargs["swing_mass"] = swing_mass
        with _figure_problems(outcome):
            section = module.validate(walker_dir, quick=quick, **kwargs)
        if not isinstance(section, ValidationSection):
            raise TypeError(f"validate() returned {type(section).__name__}, not ValidationSection")
        # a walker may hand back str paths, or None for a video it could not render
        section.figures = [Path(f) for f in section.figures if f]
        section.videos = [Path(v) for v in section.videos if v]
        section.key_figure = Path(section.key_figure) if section.key_figure else None
        section.data = Path(section.data) if section.data else None
        outcome.section = section
    except Exception as exc:  # a failing walker must not kill the report
        outcome.error = f"{type(exc).__name__}: {exc}".splitlines()[0]
        outcome.error_detail = traceback.format_exc(limit=8)
        print(f"[validate] {name} FAILED: {outcome.error}", file=sys.stderr, flush=True)
    outcome.validate_s = time.perf_counter() - start
    if quick and outcome.validate_s > QUICK_SHARE_S:
        print(
            f"[validate] {name}: validate(quick=True) took {outcome.validate_s:.1f} s, over its "
            f"~{QUICK_SHARE_S:.0f} s share of the {QUICK_BUDGET_S:.0f} s quick budget",
            file=sys.stderr,
        )
    outcome.render_s += render.STATS.seconds - r0
    if outcome.section is not None:
        outcome.section.wall_s = outcome.validate_s
    return outcome


@contextlib.contextmanager
def _figure_problems(outcome: WalkerOutcome):
    """Collect the FigureWarnings (plots/style.py) of a walker's figures into ``outcome``;
    every other warning goes on as it would have."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FigureWarning)
        try:
            yield
        finally:
            for w in caught:
                if issubclass(w.category, FigureWarning):
                    outcome.figure_problems.append(str(w.message))
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _ensure_video(
    outcome: WalkerOutcome, module, out_dir: Path, quick: bool, variant: str = PAPER
) -> None:
    """If the walker rendered no video, record a short default rollout and render it."""

    section = outcome.section
    if section.videos:
        _posters_from_videos(outcome)
        return
    steps, width, height, fps, max_s = VIDEO_SETTINGS[quick]
    walker_dir = out_dir / outcome.name
    start, r0 = time.perf_counter(), render.STATS.seconds
    try:
        scenario = module.video_scenario(quick) or Scenario(walker=outcome.name, steps=steps)
        scenario = scenario.with_(variant=variant)
        result = module.run_scenario(scenario, record_trace=True)
        save_run(walker_dir / "video_run", scenario, result)
        if result.trace is None or len(result.trace.time) == 0:
            outcome.video_note = "the default rollout recorded no trace; no video"
            return
        options = render.RenderOptions(width=width, height=height, fps=fps, max_seconds=max_s)
        poster = walker_dir / f"{outcome.name}.png"
        ghost = VIDEO_GHOST if getattr(module, "prediction", None) is not None else "none"
        path, n_frames = render.write_scenario_video(
            module,
            scenario,
            result.trace,
            result.status,
            walker_dir / f"{outcome.name}{VIDEO_SUFFIX}",
            options,
            poster=poster,
            ghost=ghost,
        )
        section.videos.append(path)
        outcome.posters[str(path)] = str(poster)
        shown = min(float(result.trace.time[-1]), max_s or float("inf"))
        outcome.video_note = (
            f"rollout of {scenario.steps} steps, status {result.status}; {shown:.1f} s of motion, "
            f"{n_frames} frames {width}x{height} at {fps:g} fps"
            + (f"; magenta ghost: the {ghost} model's prediction" if ghost != "none" else "")
        )
    except render.RenderUnavailable as exc:
        outcome.video_note = f"no video: {exc}"
        print(f"ballwalk: warning: {exc}; no video for {outcome.name}", file=sys.stderr)
    except BallwalkError as exc:
        outcome.video_note = f"no video: {exc}"
    except Exception as exc:  # the video is a courtesy; never fatal for the report
        outcome.video_note = f"no video: {type(exc).__name__}: {exc}".splitlines()[0]
    finally:
        outcome.video_s = time.perf_counter() - start
        outcome.render_s += render.STATS.seconds - r0


def _posters_from_videos(outcome: WalkerOutcome) -> None:
    """A still (middle frame) beside each mp4/webm the walker rendered itself, for the report."""
    import mediapy  # heavy (ffmpeg bindings): loaded only when a video needs a poster

    for video in outcome.section.videos:
        video = Path(video)
        if video.suffix.lower() not in (".mp4", ".webm") or not video.is_file():
            continue
        try:
            frames = mediapy.read_video(video)
            poster = save_frame(frames[len(frames) // 2], video.with_suffix(".poster.png"))
        except Exception as exc:  # a missing poster is cosmetic
            outcome.video_note = f"no poster for {video.name}: {exc}".splitlines()[0]
            continue
        outcome.posters[str(video)] = str(poster)


def _overview_figure(report: ValidationReport) -> None:
    """Error / tolerance of every checked row (log scale), the report's first figure."""

    rows = [r for r in report.rows if r["error_over_tolerance"] is not None]
    if not rows:
        return
    try:
        error_overview(rows, report.out_dir / "overview.png")
    except Exception as exc:  # a figure must not cost the report
        print(f"ballwalk: warning: overview figure failed: {exc}", file=sys.stderr)


# --- writing -------------------------------------------------------------------------------


def write_report(report: ValidationReport) -> None:
    """summary.json, summary.md and index.html for ``report``."""
    summary = summary_dict(report)
    write_json_atomic(report.out_dir / "summary.json", summary)
    (report.out_dir / "summary.md").write_text(markdown_page(report, summary))
    (report.out_dir / "index.html").write_text(html_page(report, summary))


def summary_dict(report: ValidationReport) -> dict[str, Any]:
    """The content of summary.json."""

    rows = report.rows
    kinds = kind_counts(rows)
    head = kinds[MUJOCO_VS_PREDICTION]
    return {
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": report.command,
        "variant": report.variant,
        "versions": {
            "ballwalk_sim": __version__,
            "mujoco": mujoco.__version__,
            "python": platform.python_version(),
        },
        "gl_backend": glselect.chosen_backend(),
        "quick": report.quick,
        "wall_s": report.wall_s,
        "render_s": report.render_s,
        "render_fraction": report.render_s / report.wall_s if report.wall_s > 0 else None,
        "render_frames": report.render_frames,
        "quick_budget_s": QUICK_BUDGET_S if report.quick else None,
        "within_quick_budget": (report.wall_s <= QUICK_BUDGET_S) if report.quick else None,
        # the headline: MuJoCo against a prediction only; the theory self-checks and the
        # figures reported without a tolerance are counted apart (by_kind)
        "headline_kind": MUJOCO_VS_PREDICTION,
        "confirmed": head["confirmed"],
        "checked": head["checked"],
        "not_confirmed": head["not_confirmed"],
        "reported": kinds[REPORTED]["rows"],
        "by_kind": kinds,
        "walkers": [_walker_dict(report, o, rows) for o in report.outcomes],
        "rows": rows,
    }


def is_file(path: Path | str) -> bool:
    return Path(path).is_file()


def _walker_dict(
    report: ValidationReport, o: WalkerOutcome, rows: list[dict[str, Any]]
) -> dict[str, Any]:
    s = o.section
    own = [r for r in rows if r["walker"] == o.name]
    key = s and (s.key_figure or (s.figures[0] if s.figures else None))
    return {
        "walker": o.name,
        "variant": o.variant,
        "title": s.title if s else o.name,
        "status": "ok" if o.error is None else "error",
        "error": o.error,
        "validate_s": o.validate_s,
        "over_quick_share": (o.validate_s > QUICK_SHARE_S) if report.quick else None,
        "video_s": o.video_s,
        "render_s": o.render_s,
        "rows": len(s.rows) if s else 0,
        "by_kind": kind_counts(own),
        "key_figure": rel_path(report, key, o.name) if key and Path(key).is_file() else None,
        "data": rel_path(report, s.data, o.name) if s and s.data and s.data.is_file() else None,
        "figures": [rel_path(report, f, o.name) for f in s.figures if Path(f).is_file()]
        if s
        else [],
        "videos": [rel_path(report, v, o.name) for v in s.videos if Path(v).is_file()] if s else [],
        "missing_files": [str(f) for f in [*s.figures, *s.videos] if not Path(f).is_file()]
        if s
        else [],
        "video_note": o.video_note,
        "figure_problems": o.figure_problems,
    }


# --- CLI ------------------------------------------------------------------------------------


def _handle(args: argparse.Namespace) -> int:
    command = "ballwalk validate" + (" --quick" if args.quick else "") + f" --out {args.out}"
    command += "".join(f" --walker {w}" for w in args.walker)
    command += "" if args.variant == PAPER else f" --variant {args.variant}"
    command += "" if args.swing_mass == "none" else f" --swing-mass {args.swing_mass}"
    report = validate_all(
        args.out,
        quick=args.quick,
        only=args.walker or None,
        video=not args.no_video,
        command=command,
        embed=args.embed,
        variant=args.variant,
        swing_mass=args.swing_mass,
    )
    summary = json.loads((Path(args.out) / "summary.json").read_text())
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print(f"validate: {headline(summary)} Report: {Path(args.out) / 'index.html'}")
        for o in report.failed:
            print(f"validate: {o.name} failed: {o.error}")
    return 1 if report.failed else 0


def register_cli(top: argparse._SubParsersAction) -> None:
    p = top.add_parser("validate", help="every walker: prediction vs MuJoCo, one report folder")
    p.add_argument("--out", type=Path, default=Path("validate_out"), help="report folder")
    p.add_argument("--quick", action="store_true", help="smaller grids (< 2 min on 2 cores)")
    p.add_argument("--walker", action="append", default=[], help="only this walker (repeatable)")
    p.add_argument("--no-video", action="store_true", help="skip the per-walker videos")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.add_argument(
        "--variant",
        choices=known_variants(),
        default=PAPER,
        help="named model variant of the walker it belongs to (models/variants/; default: paper)",
    )
    p.add_argument(
        "--swing-mass",
        choices=SWING_MASS_MODELS,
        default="none",
        help="ball walker: the swing leg in the controller's single-support model of the "
        "contact-mode runs (none: the paper's massless swing leg; lumped: the MJCF's swing leg "
        "rigid with the lump)",
    )
    p.add_argument(
        "--embed", action="store_true", help="inline the PNGs into index.html (one-file report)"
    )
    add_policy_option(p)
    p.set_defaults(handler=_handle)
