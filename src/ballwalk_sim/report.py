"""`ballwalk validate`: every walker on its defaults, prediction vs MuJoCo, one report folder.

For each registered walker this calls ``validate(out_dir/<walker>, quick)`` (a walker that
raises is recorded as failed, the others still run), renders one short video per walker (the
videos its validate() returned, else a short rollout recorded and rendered here: the walker's
``video_scenario(quick)`` or, where that is None, its defaults for a few steps), and writes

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
import base64
import contextlib
import html
import json
import platform
import re
import shutil
import sys
import time
import traceback
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import mujoco

from ballwalk_sim import __version__, glselect, render, walkers
from ballwalk_sim.analysis.compare import ValidationSection
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.formatting import MISSING, cell
from ballwalk_sim.jsonio import dumps, write_json_atomic
from ballwalk_sim.plots import error_overview
from ballwalk_sim.progress import progress
from ballwalk_sim.render import save_frame
from ballwalk_sim.sim.rundir import save_run
from ballwalk_sim.sim.scenario import Scenario

# Short default rollout rendered for a walker whose validate() returned no video:
# (steps, width, height, fps, max simulated seconds), quick and full.
# `--quick` must finish in QUICK_BUDGET_S on 2 cores; each walker's validate() gets about
# QUICK_SHARE_S of it (a walker over its share is flagged in the report).
QUICK_BUDGET_S = 120.0
QUICK_SHARE_S = 25.0
VIDEO_SETTINGS = {True: (4, 320, 240, 15.0, 4.0), False: (10, 640, 480, 30.0, 8.0)}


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

    @property
    def sections(self) -> list[ValidationSection]:
        return [o.section for o in self.outcomes if o.section is not None]

    @property
    def rows(self) -> list[dict[str, Any]]:
        return [_row_dict(r) for s in self.sections for r in s.rows]

    @property
    def failed(self) -> list[WalkerOutcome]:
        return [o for o in self.outcomes if o.error is not None]


def _row_dict(row) -> dict[str, Any]:
    d = row.to_dict()
    err = d["abs_error"] if d["tolerance_kind"] == "abs" else d["rel_error"]
    tol = d["tolerance"]
    d["error_over_tolerance"] = (err / tol) if (err is not None and tol) else None
    return d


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
) -> ValidationReport:
    """Run the walkers, render their videos, write summary.json, summary.md and index.html."""

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    registry = walkers.available()
    if only:
        unknown = [w for w in only if w not in registry]
        if unknown:
            raise BallwalkError(
                f"unknown walker(s) {', '.join(unknown)} (known: {', '.join(registry)})"
            )
    names = [n for n in registry if not only or n in only]
    t0 = time.perf_counter()
    render_s0, frames0 = render.STATS.seconds, render.STATS.frames
    outcomes: list[WalkerOutcome] = []
    bar = progress(names, desc="validate", unit="walker")
    for name in bar:
        bar.set_postfix_str(name)
        print(f"[validate] {name} ...", file=sys.stderr, flush=True)
        # walkers may print; keep stdout clean for --json (their output goes to stderr)
        with contextlib.redirect_stdout(sys.stderr):
            outcome = _validate_one(name, registry[name], out_dir, quick)
            if video and outcome.section is not None:
                _ensure_video(outcome, registry[name], out_dir, quick)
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
    )
    _overview_figure(report)
    report.wall_s = time.perf_counter() - t0
    write_report(report)
    return report


def _validate_one(name: str, module, out_dir: Path, quick: bool) -> WalkerOutcome:

    outcome = WalkerOutcome(name)
    walker_dir = out_dir / name
    walker_dir.mkdir(parents=True, exist_ok=True)
    start, r0 = time.perf_counter(), render.STATS.seconds
    try:
        section = module.validate(walker_dir, quick=quick)
        if not isinstance(section, ValidationSection):
            raise TypeError(f"validate() returned {type(section).__name__}, not ValidationSection")
        # a walker may hand back str paths, or None for a video it could not render
        section.figures = [Path(f) for f in section.figures if f]
        section.videos = [Path(v) for v in section.videos if v]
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


def _ensure_video(outcome: WalkerOutcome, module, out_dir: Path, quick: bool) -> None:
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
        result = module.run_scenario(scenario, record_trace=True)
        save_run(walker_dir / "video_run", scenario, result)
        if result.trace is None or len(result.trace.time) == 0:
            outcome.video_note = "the default rollout recorded no trace; no video"
            return
        options = render.RenderOptions(width=width, height=height, fps=fps, max_seconds=max_s)
        poster = walker_dir / f"{outcome.name}.png"
        path, n_frames = render.write_scenario_video(
            module,
            scenario,
            result.trace,
            result.status,
            walker_dir / f"{outcome.name}.mp4",
            options,
            poster=poster,
        )
        section.videos.append(path)
        outcome.posters[str(path)] = str(poster)
        outcome.video_note = (
            f"default rollout, {steps} steps, status {result.status}; "
            f"{n_frames} frames {width}x{height} at {fps:g} fps"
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
    """A still (middle frame) beside each mp4 the walker rendered itself, for the report."""
    import mediapy

    for video in outcome.section.videos:
        video = Path(video)
        if video.suffix.lower() != ".mp4" or not video.is_file():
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
    (report.out_dir / "summary.md").write_text(_markdown(report, summary))
    (report.out_dir / "index.html").write_text(_html(report, summary))


def summary_dict(report: ValidationReport) -> dict[str, Any]:
    """The content of summary.json."""

    rows = report.rows
    checked = [r for r in rows if r["passed"] is not None]
    confirmed = [r for r in checked if r["passed"]]
    return {
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": report.command,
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
        "confirmed": len(confirmed),
        "checked": len(checked),
        "not_confirmed": len(checked) - len(confirmed),
        "reported": len(rows) - len(checked),
        "walkers": [_walker_dict(report, o) for o in report.outcomes],
        "rows": rows,
    }


def _rel(report: ValidationReport, path: Path | str, walker: str) -> str:
    """``path`` relative to the report folder (copied inside it if it lies elsewhere)."""
    path = Path(path)
    out = report.out_dir.resolve()
    try:
        return path.resolve().relative_to(out).as_posix()
    except ValueError:
        target = out / walker / "files" / path.name
        if path.is_file() and path.resolve() != target:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
            for side in (path.with_suffix(".json"), path.with_suffix(".csv")):
                if side.is_file():
                    shutil.copy2(side, target.with_suffix(side.suffix))
        return target.relative_to(out).as_posix()


def _walker_dict(report: ValidationReport, o: WalkerOutcome) -> dict[str, Any]:
    s = o.section
    return {
        "walker": o.name,
        "title": s.title if s else o.name,
        "status": "ok" if o.error is None else "error",
        "error": o.error,
        "validate_s": o.validate_s,
        "over_quick_share": (o.validate_s > QUICK_SHARE_S) if report.quick else None,
        "video_s": o.video_s,
        "render_s": o.render_s,
        "rows": len(s.rows) if s else 0,
        "figures": [_rel(report, f, o.name) for f in s.figures if Path(f).is_file()] if s else [],
        "videos": [_rel(report, v, o.name) for v in s.videos if Path(v).is_file()] if s else [],
        "missing_files": [str(f) for f in [*s.figures, *s.videos] if not Path(f).is_file()]
        if s
        else [],
        "video_note": o.video_note,
    }


def _tol(r: dict) -> str:
    if r["tolerance"] is None:
        return MISSING
    return f"{r['tolerance']:g} ({r['tolerance_kind']})"


def _verdict(passed) -> str:
    return {True: "confirmed", False: "NOT confirmed", None: "reported"}[passed]


def _how_far(r: dict) -> str:
    """'rel. error 3.1e-05 (0.03x tolerance)' for a row."""
    if r["measured"] is None or r["predicted"] is None:
        return "no measurement" if r["measured"] is None else "no prediction"
    if r["tolerance_kind"] == "abs":
        text = f"abs. error {cell(r['abs_error'])} {r['unit']}".rstrip()
    else:
        text = f"rel. error {cell(r['rel_error'])}"
    if r["error_over_tolerance"] is not None:
        text += f" = {r['error_over_tolerance']:.3g}x tolerance"
    return text


def _headline(summary: dict) -> str:
    kind = "quick" if summary["quick"] else "full"
    frac = summary["render_fraction"]
    frac_text = f", {100 * frac:.1f}% of it rendering" if frac is not None else ""
    budget = ""
    if summary["quick"] and not summary["within_quick_budget"]:
        budget = f" Over the {summary['quick_budget_s']:.0f} s quick budget."
    failed = [w["walker"] for w in summary["walkers"] if w["status"] != "ok"]
    failed_text = f" validate() failed for: {', '.join(failed)}." if failed else ""
    return (
        f"MuJoCo confirmed {summary['confirmed']} of {summary['checked']} checked predictions "
        f"({summary['not_confirmed']} not confirmed, {summary['reported']} reported without a "
        f"tolerance).{failed_text} {kind.capitalize()} run, wall time "
        f"{summary['wall_s']:.1f} s{frac_text}.{budget}"
    )


def _markdown(report: ValidationReport, summary: dict) -> str:
    rows = summary["rows"]
    lines = ["# ballwalk validate", "", _headline(summary), ""]
    bad = [r for r in rows if r["passed"] is False]
    if bad:
        lines += ["**Not confirmed:**", ""]
        lines += [
            f"- {r['walker']}: {r['quantity']}: predicted {cell(r['predicted'])}, measured "
            f"{cell(r['measured'])} {r['unit']}: {_how_far(r)}"
            for r in bad
        ]
        lines.append("")
    for o in report.failed:
        lines += [f"**{o.name}: validate() failed:** `{o.error}`", ""]
    lines += [
        "| walker | quantity | source | predicted | measured | unit | rel. error | tolerance "
        "| verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['walker']} | {r['quantity']} | {r['source']} | {cell(r['predicted'])} | "
            f"{cell(r['measured'])} | {r['unit']} | {cell(r['rel_error'])} | {_tol(r)} | "
            f"{_verdict(r['passed'])} |"
        )
    lines.append("")
    for o, w in zip(report.outcomes, summary["walkers"]):
        lines += [f"## {w['title']}", ""]
        lines.append(
            f"validate {o.validate_s:.1f} s, video {o.video_s:.1f} s; status {w['status']}"
            + (f" ({o.error})" if o.error else "")
        )
        lines.append("")
        if o.section and o.section.notes:
            lines += [o.section.notes, ""]
        lines += [f"![{Path(f).name}]({f})" for f in w["figures"]]
        lines += [f"- video: [{Path(v).name}]({v})" for v in w["videos"]]
        if o.video_note:
            lines.append(f"- {o.video_note}")
        lines.append("")
    return "\n".join(lines)


_CSS = (
    "body{font-family:system-ui,sans-serif;margin:1.5em;max-width:1200px}"
    "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:2px 6px}"
    "td.n{text-align:right;font-family:monospace}.ok{background:#e3f6e3}.bad{background:#fbe0e0}"
    ".fail{background:#fbe0e0;padding:.5em}img.fig{max-width:560px;margin:4px;"
    "border:1px solid #ddd}#verdict{font-size:115%}video{max-width:560px;margin:4px}"
    "pre{background:#f6f6f6;padding:.5em;overflow:auto}tr.group th{text-align:left;"
    "background:#eef}"
)


def _walker_table(summary: dict) -> str:
    """Per walker: confirmed / checked, the worst error over its tolerance, status, time."""
    esc = html.escape
    out = [
        "<table id='walkers'><tr><th>walker</th><th>confirmed</th><th>not confirmed</th>"
        "<th>reported</th><th>worst error / tolerance</th><th>validate()</th><th>time</th></tr>"
    ]
    for w in summary["walkers"]:
        rows = [r for r in summary["rows"] if r["walker"] == w["walker"]]
        ok = sum(1 for r in rows if r["passed"] is True)
        bad = sum(1 for r in rows if r["passed"] is False)
        ratios = [r["error_over_tolerance"] for r in rows if r["error_over_tolerance"] is not None]
        worst = f"{max(ratios):.3g}" if ratios else "-"
        cls = "bad" if (bad or w["status"] != "ok") else "ok"
        status = "ok" if w["status"] == "ok" else f"failed: {w['error']}"
        out.append(
            f"<tr class='{cls}'><td><a href='#{esc(w['walker'])}'>{esc(w['title'])}</a></td>"
            f"<td class='n'>{ok}</td><td class='n'>{bad}</td>"
            f"<td class='n'>{len(rows) - ok - bad}</td><td class='n'>{worst}</td>"
            f"<td>{esc(status)}</td><td class='n'>{w['validate_s'] + w['video_s']:.1f} s</td></tr>"
        )
    out.append("</table><p></p>")
    return "".join(out)


def _src(report: ValidationReport, rel: str) -> str:
    """An image's src: the relative path, or (``embed``) the PNG inlined as a data URI."""
    path = report.out_dir / rel
    if report.embed and path.suffix.lower() == ".png" and path.is_file():
        return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")
    return html.escape(rel)


def _html(report: ValidationReport, summary: dict) -> str:
    esc = html.escape
    rows = summary["rows"]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>ballwalk validate</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>ballwalk validate: predictions vs MuJoCo</h1>",
        f"<p id='verdict'>{esc(_headline(summary))}</p>",
    ]
    bad = [r for r in rows if r["passed"] is False]
    good = [r for r in rows if r["passed"] is True]
    if bad:
        parts.append("<p><b>Not confirmed by MuJoCo:</b></p><ul id='not-confirmed'>")
        parts += [
            f"<li>{esc(r['walker'])}: <b>{esc(r['quantity'])}</b>: predicted "
            f"{cell(r['predicted'])}, measured {cell(r['measured'])} {esc(r['unit'])}; "
            f"{esc(_how_far(r))}</li>"
            for r in bad
        ]
        parts.append("</ul>")
    if good:
        parts.append("<details><summary>Confirmed by MuJoCo</summary><ul id='confirmed'>")
        parts += [
            f"<li>{esc(r['walker'])}: {esc(r['quantity'])}: {esc(_how_far(r))}</li>" for r in good
        ]
        parts.append("</ul></details>")
    for o in report.failed:
        parts.append(
            f"<div class='fail'><b>{esc(o.name)}: validate() failed</b>: {esc(o.error)}"
            f"<details><pre>{esc(o.error_detail)}</pre></details></div>"
        )
    parts.append(_walker_table(summary))
    parts.append(
        "<table id='summary'><tr><th>quantity</th><th>source</th>"
        "<th>predicted</th><th>measured</th><th>unit</th><th>abs. error</th><th>rel. error</th>"
        "<th>tolerance</th><th>verdict</th></tr>"
    )
    titles = {w["walker"]: w["title"] for w in summary["walkers"]}
    group = None
    for r in rows:
        if r["walker"] != group:
            group = r["walker"]
            parts.append(
                f"<tr class='group'><th colspan='9'><a href='#{esc(group)}'>"
                f"{esc(titles.get(group, group))}</a></th></tr>"
            )
        cls = {True: "ok", False: "bad", None: ""}[r["passed"]]
        title = f" title='{esc(r['note'])}'" if r.get("note") else ""
        parts.append(
            f"<tr class='{cls}'{title}><td>{esc(r['quantity'])}</td>"
            f"<td>{esc(r['source'])}</td><td class='n'>{cell(r['predicted'])}</td>"
            f"<td class='n'>{cell(r['measured'])}</td><td>{esc(r['unit'])}</td>"
            f"<td class='n'>{cell(r['abs_error'])}</td><td class='n'>{cell(r['rel_error'])}</td>"
            f"<td>{esc(_tol(r))}</td><td>{_verdict(r['passed'])}</td></tr>"
        )
    parts.append("</table>")
    if (report.out_dir / "overview.png").is_file():
        parts.append(
            f"<p><img class='fig' src='{_src(report, 'overview.png')}' "
            "alt='error over tolerance per prediction'></p>"
        )
    parts.append(
        "<p>Data: <a href='summary.json'>summary.json</a>, <a href='summary.md'>summary.md</a>. "
        f"ballwalk-sim {esc(summary['versions']['ballwalk_sim'])}, MuJoCo "
        f"{esc(summary['versions']['mujoco'])}, GL backend {esc(str(summary['gl_backend']))}, "
        f"{summary['render_frames']} frames rendered in {report.render_s:.1f} s.</p>"
    )
    for o, w in zip(report.outcomes, summary["walkers"]):
        parts.append(f"<h2 id='{esc(o.name)}'>{esc(w['title'])}</h2>")
        over = " (over its quick-budget share)" if w["over_quick_share"] else ""
        parts.append(
            f"<p>validate() {o.validate_s:.1f} s{over}, video {o.video_s:.1f} s; "
            f"{w['rows']} rows; status {esc(w['status'])}</p>"
        )
        if o.section and o.section.notes:
            parts.append(markdown_to_html(o.section.notes))
        for v in w["videos"]:
            if v.lower().endswith(".gif"):
                parts.append(f"<img class='fig' src='{esc(v)}' alt='{esc(Path(v).name)}'>")
                continue
            poster_abs = next(
                (p for k, p in o.posters.items() if _rel(report, k, o.name) == v), None
            )
            poster = (
                f" poster='{_src(report, _rel(report, poster_abs, o.name))}'" if poster_abs else ""
            )
            parts.append(
                f"<div><video controls preload='none'{poster}>"
                f"<source src='{esc(v)}' type='video/mp4'></video><br>"
                f"<a href='{esc(v)}'>video: {esc(Path(v).name)}</a></div>"
            )
        if o.video_note:
            parts.append(f"<p><i>{esc(o.video_note)}</i></p>")
        for f in w["figures"]:
            data = [
                Path(f).with_suffix(ext).as_posix()
                for ext in (".json", ".csv")
                if (report.out_dir / Path(f).with_suffix(ext)).is_file()
            ]
            links = " ".join(f"<a href='{esc(d)}'>{esc(Path(d).suffix[1:])}</a>" for d in data)
            parts.append(
                f"<figure style='display:inline-block;margin:0'><img class='fig' "
                f"src='{_src(report, f)}' "
                f"alt='{esc(Path(f).name)}'><figcaption>{esc(Path(f).name)} {links}"
                "</figcaption></figure>"
            )
    parts.append("</body></html>")
    return "\n".join(parts)


# --- minimal markdown (walker notes) -----------------------------------------------------------


def _inline(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", text)
    return text


def markdown_to_html(md: str) -> str:
    """Headings, paragraphs, bullet lists, pipe tables, code blocks and inline code/bold."""
    out: list[str] = []
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith("```"):
            block = []
            i += 1
            while i < len(lines) and not lines[i].strip().startswith("```"):
                block.append(lines[i])
                i += 1
            out.append(f"<pre>{html.escape(chr(10).join(block))}</pre>")
        elif stripped.startswith("#"):
            level = min(len(stripped) - len(stripped.lstrip("#")) + 2, 6)
            out.append(f"<h{level}>{_inline(stripped.lstrip('#').strip())}</h{level}>")
        elif stripped.startswith("|"):
            table = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                cells = [c.strip() for c in lines[i].strip().strip("|").split("|")]
                if not all(re.fullmatch(r":?-+:?", c) for c in cells if c):
                    table.append(cells)
                i += 1
            i -= 1
            body = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>" for row in table
            )
            out.append(f"<table>{body}</table>")
        elif re.match(r"^[-*] ", stripped):
            items = []
            while i < len(lines) and re.match(r"^[-*] ", lines[i].strip()):
                items.append(f"<li>{_inline(lines[i].strip()[2:])}</li>")
                i += 1
            i -= 1
            out.append("<ul>" + "".join(items) + "</ul>")
        elif stripped:
            para = [stripped]
            while (
                i + 1 < len(lines)
                and lines[i + 1].strip()
                and not re.match(r"^(#|\||[-*] |```)", lines[i + 1].strip())
            ):
                i += 1
                para.append(lines[i].strip())
            out.append(f"<p>{_inline(' '.join(para))}</p>")
        i += 1
    return "\n".join(out)


# --- CLI ------------------------------------------------------------------------------------


def _handle(args: argparse.Namespace) -> int:
    command = "ballwalk validate" + (" --quick" if args.quick else "") + f" --out {args.out}"
    command += "".join(f" --walker {w}" for w in args.walker)
    report = validate_all(
        args.out,
        quick=args.quick,
        only=args.walker or None,
        video=not args.no_video,
        command=command,
        embed=args.embed,
    )
    summary = json.loads((Path(args.out) / "summary.json").read_text())
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print(f"validate: {_headline(summary)} Report: {Path(args.out) / 'index.html'}")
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
        "--embed", action="store_true", help="inline the PNGs into index.html (one-file report)"
    )
    p.set_defaults(handler=_handle)
