"""The pages of a validation report: summary.md and index.html from summary.json's content
(the first screen says which predictions MuJoCo confirmed, which not, and by how much)."""

from __future__ import annotations

import base64
import html
import re
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from ballwalk_sim.formatting import MISSING, cell

if TYPE_CHECKING:  # report.py builds the report and imports this module to write it
    from ballwalk_sim.report import ValidationReport


def rel_path(report: ValidationReport, path: Path | str, walker: str) -> str:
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


def headline(summary: dict) -> str:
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


def markdown_page(report: ValidationReport, summary: dict) -> str:
    rows = summary["rows"]
    lines = ["# ballwalk validate", "", headline(summary), ""]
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


def html_page(report: ValidationReport, summary: dict) -> str:
    esc = html.escape
    rows = summary["rows"]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>ballwalk validate</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>ballwalk validate: predictions vs MuJoCo</h1>",
        f"<p id='verdict'>{esc(headline(summary))}</p>",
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
                (p for k, p in o.posters.items() if rel_path(report, k, o.name) == v), None
            )
            poster = (
                f" poster='{_src(report, rel_path(report, poster_abs, o.name))}'"
                if poster_abs
                else ""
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
