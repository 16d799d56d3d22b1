"""The pages of a validation report: summary.md and index.html from summary.json's content
(the first screen says which predictions MuJoCo confirmed, which not, and by how much)."""

from __future__ import annotations

import base64
import html
import math
import re
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from ballwalk_sim.analysis.compare import MUJOCO_VS_PREDICTION, REPORTED, THEORY_VS_THEORY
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


KIND_TITLES = {
    MUJOCO_VS_PREDICTION: "MuJoCo vs prediction",
    THEORY_VS_THEORY: "theory vs theory",
    REPORTED: "reported",
}


def headline(summary: dict) -> str:
    """The report's first line: the MuJoCo-vs-prediction count, the theory self-checks and the
    reported figures apart, failures, run kind and wall time."""
    kind = "quick" if summary["quick"] else "full"
    frac = summary["render_fraction"]
    frac_text = f", {100 * frac:.1f}% of it rendering" if frac is not None else ""
    budget = ""
    if summary["quick"] and not summary["within_quick_budget"]:
        budget = f" Over the {summary['quick_budget_s']:.0f} s quick budget."
    failed = [w["walker"] for w in summary["walkers"] if w["status"] != "ok"]
    failed_text = f" validate() failed for: {', '.join(failed)}." if failed else ""
    theory = summary["by_kind"][THEORY_VS_THEORY]
    return (
        f"MuJoCo confirmed {summary['confirmed']} of {summary['checked']} predictions it was "
        f"checked against ({summary['not_confirmed']} not confirmed). Theory vs theory "
        f"(self-consistency of the implementation, not counted above): {theory['confirmed']} of "
        f"{theory['checked']} agree. {summary['reported']} figures reported without a "
        f"tolerance.{failed_text} {kind.capitalize()} run, wall time "
        f"{summary['wall_s']:.1f} s{frac_text}.{budget}"
    )


def _rows_of(summary: dict, walker: str) -> list[dict]:
    return [r for r in summary["rows"] if r["walker"] == walker]


def _ratio(r: dict) -> float:
    v = r["error_over_tolerance"]
    return math.inf if v is None else v


def walker_verdict(w: dict, rows: list[dict]) -> str:
    """One sentence: what MuJoCo confirmed and what it contradicted, with the numbers."""
    if w["status"] != "ok":
        return f"validate() failed: {w['error']}"
    mj = [r for r in rows if r["kind"] == MUJOCO_VS_PREDICTION]
    theory = w["by_kind"][THEORY_VS_THEORY]
    if not mj:
        return (
            f"No prediction was checked against MuJoCo in this run; the theory agrees with "
            f"itself in {theory['confirmed']} of {theory['checked']} checks."
        )
    good = [r for r in mj if r["passed"]]
    bad = sorted((r for r in mj if not r["passed"]), key=_ratio, reverse=True)
    text = f"MuJoCo confirmed {len(good)} of {len(mj)} predictions"
    rated = [r for r in good if r["error_over_tolerance"] is not None]
    if rated:
        close = max(rated, key=_ratio)
        text += f" (nearest its tolerance: {close['quantity']}, {_how_far(close)})"
    if not bad:
        return text + " and contradicted none."
    worst = bad[0]
    text += (
        f"; it contradicted {len(bad)}, the worst {worst['quantity']}: predicted "
        f"{cell(worst['predicted'])}, measured {cell(worst['measured'])} {worst['unit']}".rstrip()
    )
    if worst["error_over_tolerance"] is not None:
        text += f" ({worst['error_over_tolerance']:.3g}x tolerance)"
    return text + "."


def _cause(r: dict) -> str:
    """What the row's measurement says about why (its note: status, where the walk ended)."""
    return r.get("note") or "no cause recorded"


def markdown_page(report: ValidationReport, summary: dict) -> str:
    rows = summary["rows"]
    lines = ["# ballwalk validate", "", headline(summary), ""]
    lines += ["| row kind | rows | checked | confirmed | not confirmed |", "|---|---|---|---|---|"]
    for kind, c in summary["by_kind"].items():
        lines.append(
            f"| {KIND_TITLES[kind]} | {c['rows']} | {c['checked']} | {c['confirmed']} | "
            f"{c['not_confirmed']} |"
        )
    lines.append("")
    for w in summary["walkers"]:
        lines += [f"**{w['title']}**: {walker_verdict(w, _rows_of(summary, w['walker']))}", ""]
    bad = [r for r in rows if r["passed"] is False]
    if bad:
        lines += ["**Not confirmed:**", ""]
        lines += [
            f"- {r['walker']} ({KIND_TITLES[r['kind']]}): {r['quantity']}: predicted "
            f"{cell(r['predicted'])}, measured {cell(r['measured'])} {r['unit']}: {_how_far(r)}; "
            f"cause: {_cause(r)}"
            for r in bad
        ]
        lines.append("")
    for o in report.failed:
        lines += [f"**{o.name}: validate() failed:** `{o.error}`", ""]
    lines += [
        "| walker | kind | quantity | source | predicted | measured | unit | rel. error "
        "| tolerance | verdict | figure | data |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fig = f"[{Path(r['figure']).name}]({r['figure']})" if r["figure"] else MISSING
        data = f"[{Path(r['data']).name}]({r['data']})" if r["data"] else MISSING
        lines.append(
            f"| {r['walker']} | {KIND_TITLES[r['kind']]} | {r['quantity']} | {r['source']} | "
            f"{cell(r['predicted'])} | {cell(r['measured'])} | {r['unit']} | "
            f"{cell(r['rel_error'])} | {_tol(r)} | {_verdict(r['passed'])} | {fig} | {data} |"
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


# 1280x800 first screen: a header line, then one card per walker side by side (verdict, its
# figure, its video, the not-confirmed rows); the tables come below, folded.
_CSS = (
    "body{font-family:system-ui,sans-serif;margin:10px 14px;font-size:14px}"
    "h1{font-size:19px;margin:0 0 4px}#verdict{margin:0 0 8px;font-size:14px}"
    "#cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(380px,1fr));gap:10px;"
    "align-items:start}"
    ".card{border:1px solid #ccc;border-radius:6px;padding:6px 8px;background:#fcfcfc}"
    ".card h2{font-size:15px;margin:0 0 3px}.card p.v{margin:0 0 4px;font-size:13px}"
    ".card.bad{border-color:#d66}.card img,.card video{width:100%;display:block;margin:2px 0}"
    ".card ul{margin:2px 0;padding-left:18px;font-size:12px}.card .c{font-size:12px;color:#444}"
    "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:2px 6px}"
    "td.n{text-align:right;font-family:monospace}.ok{background:#e3f6e3}.bad{background:#fbe0e0}"
    ".fail{background:#fbe0e0;padding:.5em}img.fig{max-width:560px;margin:4px;"
    "border:1px solid #ddd}video.fig{max-width:640px;margin:4px}"
    "pre{background:#f6f6f6;padding:.5em;overflow:auto}details{margin:6px 0}"
    "summary{cursor:pointer;font-weight:600}"
)


def _src(report: ValidationReport, rel: str) -> str:
    """An image's src: the relative path, or (``embed``) the PNG inlined as a data URI."""
    path = report.out_dir / rel
    if report.embed and path.suffix.lower() == ".png" and path.is_file():
        return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")
    return html.escape(rel)


def _video(report: ValidationReport, o, v: str, cls: str = "") -> str:
    """A <video> (or, for a GIF, an <img>) of report-relative path ``v`` with its poster."""
    esc = html.escape
    if v.lower().endswith(".gif"):
        return f"<img class='{cls}' src='{esc(v)}' alt='{esc(Path(v).name)}'>"
    poster_abs = next((p for k, p in o.posters.items() if rel_path(report, k, o.name) == v), None)
    poster = f" poster='{_src(report, rel_path(report, poster_abs, o.name))}'" if poster_abs else ""
    kind = "video/webm" if v.lower().endswith(".webm") else "video/mp4"
    return (
        f"<video class='{cls}' controls muted preload='metadata'{poster}>"
        f"<source src='{esc(v)}' type='{kind}'></video>"
    )


def _card(report: ValidationReport, summary: dict, o, w: dict) -> str:
    """One walker's card: verdict, its figure, its video, the not-confirmed rows with cause."""
    esc = html.escape
    rows = _rows_of(summary, w["walker"])
    bad = sorted((r for r in rows if r["passed"] is False), key=_ratio, reverse=True)
    cls = "card bad" if bad or w["status"] != "ok" else "card"
    parts = [
        f"<section class='{cls}' id='card-{esc(w['walker'])}'>",
        f"<h2><a href='#{esc(w['walker'])}'>{esc(w['title'])}</a></h2>",
        f"<p class='v'>{esc(walker_verdict(w, rows))}</p>",
    ]
    if w["key_figure"]:
        parts.append(
            f"<a href='{esc(w['key_figure'])}'><img src='{_src(report, w['key_figure'])}' "
            f"alt='{esc(Path(w['key_figure']).name)}'></a>"
        )
    if w["videos"]:
        parts.append(_video(report, o, w["videos"][0]))
    elif w["status"] == "ok":
        parts.append(f"<p class='c'>No video: {esc(o.video_note or 'none rendered')}</p>")
    if bad:
        parts.append("<ul class='not-confirmed'>")
        parts += [
            f"<li><b>{esc(r['quantity'])}</b> ({esc(KIND_TITLES[r['kind']])}): predicted "
            f"{cell(r['predicted'])}, measured {cell(r['measured'])} {esc(r['unit'])}; "
            f"{esc(_how_far(r))}. Cause: {esc(_cause(r))}</li>"
            for r in bad
        ]
        parts.append("</ul>")
    k = w["by_kind"]
    parts.append(
        f"<p class='c'>MuJoCo vs prediction {k[MUJOCO_VS_PREDICTION]['confirmed']}/"
        f"{k[MUJOCO_VS_PREDICTION]['checked']}, theory vs theory "
        f"{k[THEORY_VS_THEORY]['confirmed']}/{k[THEORY_VS_THEORY]['checked']}, "
        f"{k[REPORTED]['rows']} reported; validate() {w['validate_s']:.1f} s, video "
        f"{w['video_s']:.1f} s. <a href='#rows-{esc(w['walker'])}'>rows</a></p>"
    )
    parts.append("</section>")
    return "".join(parts)


def _kind_table(summary: dict) -> str:
    out = [
        "<table id='kinds'><tr><th>row kind</th><th>rows</th><th>checked</th>"
        "<th>confirmed</th><th>not confirmed</th></tr>"
    ]
    for kind, c in summary["by_kind"].items():
        cls = "bad" if c["not_confirmed"] else ""
        out.append(
            f"<tr class='{cls}'><td>{KIND_TITLES[kind]}</td><td class='n'>{c['rows']}</td>"
            f"<td class='n'>{c['checked']}</td><td class='n'>{c['confirmed']}</td>"
            f"<td class='n'>{c['not_confirmed']}</td></tr>"
        )
    out.append("</table>")
    return "".join(out)


def _row_table(rows: list[dict], walker: str) -> str:
    """A walker's rows; each links its figure and its data file."""
    esc = html.escape
    parts = [
        f"<table class='rows' id='table-{esc(walker)}'><tr><th>kind</th><th>quantity</th>"
        "<th>source</th><th>predicted</th><th>measured</th><th>unit</th><th>abs. error</th>"
        "<th>rel. error</th><th>tolerance</th><th>verdict</th><th>figure</th><th>data</th></tr>"
    ]
    for r in rows:
        cls = {True: "ok", False: "bad", None: ""}[r["passed"]]
        title = f" title='{esc(r['note'])}'" if r.get("note") else ""
        fig = f"<a href='{esc(r['figure'])}'>fig</a>" if r["figure"] else MISSING
        data = (
            f"<a href='{esc(r['data'])}'>{esc(Path(r['data']).suffix[1:])}</a>"
            if r["data"]
            else MISSING
        )
        parts.append(
            f"<tr class='{cls}'{title}><td>{KIND_TITLES[r['kind']]}</td>"
            f"<td>{esc(r['quantity'])}</td><td>{esc(r['source'])}</td>"
            f"<td class='n'>{cell(r['predicted'])}</td><td class='n'>{cell(r['measured'])}</td>"
            f"<td>{esc(r['unit'])}</td><td class='n'>{cell(r['abs_error'])}</td>"
            f"<td class='n'>{cell(r['rel_error'])}</td><td>{esc(_tol(r))}</td>"
            f"<td>{_verdict(r['passed'])}</td><td>{fig}</td><td>{data}</td></tr>"
        )
    parts.append("</table>")
    return "".join(parts)


def html_page(report: ValidationReport, summary: dict) -> str:
    esc = html.escape
    by_name = {o.name: o for o in report.outcomes}
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>ballwalk validate</title>",
        "<meta name='viewport' content='width=device-width'>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>ballwalk validate: predictions vs MuJoCo</h1>",
        f"<p id='verdict'>{esc(headline(summary))}</p>",
        "<div id='cards'>",
        *(_card(report, summary, by_name[w["walker"]], w) for w in summary["walkers"]),
        "</div>",
    ]
    for o in report.failed:
        parts.append(
            f"<div class='fail'><b>{esc(o.name)}: validate() failed</b>: {esc(o.error)}"
            f"<details><pre>{esc(o.error_detail)}</pre></details></div>"
        )
    parts.append("<h2>Counts by row kind</h2>" + _kind_table(summary))
    parts.append("<h2 id='tables'>All rows</h2>")
    for w in summary["walkers"]:
        rows = _rows_of(summary, w["walker"])
        k = w["by_kind"]
        parts.append(
            f"<details id='rows-{esc(w['walker'])}'><summary>{esc(w['title'])}: {len(rows)} rows "
            f"(MuJoCo vs prediction {k[MUJOCO_VS_PREDICTION]['confirmed']} of "
            f"{k[MUJOCO_VS_PREDICTION]['checked']} confirmed)</summary>"
            + _row_table(rows, w["walker"])
            + "</details>"
        )
    if (report.out_dir / "overview.png").is_file():
        parts.append(
            "<details><summary>Error over tolerance of every checked row</summary>"
            f"<img class='fig' src='{_src(report, 'overview.png')}' "
            "alt='error over tolerance per prediction'></details>"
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
            parts.append(
                f"<div>{_video(report, o, v, 'fig')}<br>"
                f"<a href='{esc(v)}'>video: {esc(Path(v).name)}</a></div>"
            )
        if o.video_note:
            parts.append(f"<p><i>{esc(o.video_note)}</i></p>")
        if w["figure_problems"]:
            parts.append("<p><b>Figures that do not read:</b></p><ul class='figure-problems'>")
            parts += [f"<li>{esc(p)}</li>" for p in w["figure_problems"]]
            parts.append("</ul>")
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
    parts.append(_OPEN_LINKED_DETAILS + "</body></html>")
    return "\n".join(parts)


# a card's 'rows' link opens its folded table
_OPEN_LINKED_DETAILS = (
    "<script>function openLinked(){const e=document.getElementById(location.hash.slice(1));"
    "if(e&&e.tagName==='DETAILS'){e.open=true;}}"
    "addEventListener('hashchange',openLinked);openLinked();</script>"
)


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
