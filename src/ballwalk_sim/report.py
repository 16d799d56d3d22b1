"""`ballwalk validate`: every walker on its defaults, prediction vs MuJoCo, one report folder."""

from __future__ import annotations

import argparse
import html
import sys
import time
from pathlib import Path

from ballwalk_sim import walkers
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.walkers import ValidationSection


def run_validation(out_dir: Path, quick: bool = False,
                   only: list[str] | None = None) -> list[ValidationSection]:
    """Run each walker's validation into ``out_dir/<walker>/`` and write the summary files."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sections: list[ValidationSection] = []
    for name, module in walkers.available().items():
        if only and name not in only:
            continue
        print(f"[validate] {name} ...", file=sys.stderr, flush=True)
        start = time.perf_counter()
        section = module.validate(out_dir / name, quick=quick)
        section.wall_s = time.perf_counter() - start
        sections.append(section)
    write_summary(out_dir, sections, quick, time.perf_counter() - t0)
    return sections


def _rows_json(sections: list[ValidationSection]) -> list[dict]:
    return [row.to_dict() for s in sections for row in s.rows]


def write_summary(out_dir: Path, sections: list[ValidationSection], quick: bool,
                  wall_s: float) -> None:
    rows = _rows_json(sections)
    checked = [r for r in rows if r["passed"] is not None]
    confirmed = sum(1 for r in checked if r["passed"])
    write_json_atomic(
        out_dir / "summary.json",
        {"quick": quick, "wall_s": wall_s, "confirmed": confirmed, "checked": len(checked),
         "rows": rows},
    )
    (out_dir / "summary.md").write_text(_markdown(sections, confirmed, len(checked), wall_s))
    (out_dir / "index.html").write_text(_html(out_dir, sections, confirmed, len(checked), wall_s))


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _verdict(passed) -> str:
    return {True: "confirmed", False: "NOT confirmed", None: "reported"}[passed]


def _markdown(sections, confirmed: int, checked: int, wall_s: float) -> str:
    lines = [
        "# ballwalk validate",
        "",
        f"MuJoCo confirmed **{confirmed} of {checked}** checked predictions "
        f"(wall time {wall_s:.1f} s).",
        "",
    ]
    for s in sections:
        lines += [f"## {s.title}", "", "| quantity | source | predicted | measured | rel. error |"
                  " tolerance | verdict |", "|---|---|---|---|---|---|---|"]
        for r in s.rows:
            tol = "-" if r.tolerance is None else f"{r.tolerance:g} {r.tolerance_kind}"
            lines.append(
                f"| {r.quantity} | {r.source} | {_fmt(r.predicted)} | {_fmt(r.measured)} | "
                f"{_fmt(r.rel_error)} | {tol} | {_verdict(r.passed)} |"
            )
        if s.notes:
            lines += ["", s.notes]
        lines.append("")
    return "\n".join(lines)


def _html(out_dir: Path, sections, confirmed: int, checked: int, wall_s: float) -> str:
    esc = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>ballwalk validate</title>",
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 6px}.ok{background:#dfd}.bad{background:#fdd}"
        "img{max-width:640px;margin:4px}</style></head><body>",
        "<h1>ballwalk validate</h1>",
        f"<p id='verdict'>MuJoCo confirmed <b>{confirmed} of {checked}</b> checked predictions "
        f"(wall time {wall_s:.1f} s).</p>",
        "<table id='summary'><tr><th>walker</th><th>quantity</th><th>source</th>"
        "<th>predicted</th><th>measured</th><th>rel. error</th><th>tolerance</th>"
        "<th>verdict</th></tr>",
    ]
    for s in sections:
        for r in s.rows:
            cls = {True: "ok", False: "bad", None: ""}[r.passed]
            tol = "-" if r.tolerance is None else f"{r.tolerance:g} {r.tolerance_kind}"
            parts.append(
                f"<tr class='{cls}'><td>{esc(s.walker)}</td><td>{esc(r.quantity)}</td>"
                f"<td>{esc(r.source)}</td><td>{_fmt(r.predicted)}</td><td>{_fmt(r.measured)}</td>"
                f"<td>{_fmt(r.rel_error)}</td><td>{tol}</td><td>{_verdict(r.passed)}</td></tr>"
            )
    parts.append("</table>")
    for s in sections:
        parts.append(f"<h2>{esc(s.title)}</h2>")
        if s.notes:
            parts.append(f"<pre>{esc(s.notes)}</pre>")
        for fig in s.figures:
            rel = Path(fig).resolve().relative_to(out_dir.resolve())
            parts.append(f"<img src='{esc(str(rel))}' alt='{esc(rel.name)}'>")
        for vid in s.videos:
            rel = Path(vid).resolve().relative_to(out_dir.resolve())
            parts.append(f"<p><a href='{esc(str(rel))}'>video: {esc(rel.name)}</a></p>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _handle(args: argparse.Namespace) -> int:
    sections = run_validation(args.out, quick=args.quick, only=args.walker or None)
    rows = [r for s in sections for r in s.rows]
    checked = [r for r in rows if r.passed is not None]
    ok = sum(1 for r in checked if r.passed)
    print(f"validate: {ok}/{len(checked)} predictions confirmed; report in {args.out}/index.html")
    return 0


def register_cli(top: argparse._SubParsersAction) -> None:
    p = top.add_parser("validate", help="every walker: prediction vs MuJoCo, one report folder")
    p.add_argument("--out", type=Path, default=Path("validate_out"), help="report folder")
    p.add_argument("--quick", action="store_true", help="smaller grids (< 2 min on 2 cores)")
    p.add_argument("--walker", action="append", default=[], help="only this walker (repeatable)")
    p.set_defaults(handler=_handle)
