#!/usr/bin/env python
"""Regenerate the README's figures and video frames from one `ballwalk validate` run.

Writes into docs/img/ (default):
  validate_overview.png        error / tolerance of every checked prediction (the report's plot)
  <walker>_frame.png           a frame from the middle of each walker's report video
  <walker>_<figure>.png        every figure each walker's validate() produced (with its data)
  validate_first_screen_<quick|full>.png
                               headless Chromium's screenshot of the report at 1280x800
                               (report_browser.py; the script fails if an image or video of
                               the report does not load or play)
and docs/img/summary.md, the verdict table the README quotes.

    python scripts/make_readme_figures.py [--out docs/img] [--full] [--report validate_out]
"""

from ballwalk_sim import glselect

glselect.select_gl()  # MUJOCO_GL must be chosen before anything imports mujoco

import argparse  # noqa: E402
import shutil  # noqa: E402
from pathlib import Path  # noqa: E402

from ballwalk_sim.report import validate_all  # noqa: E402
from ballwalk_sim.report_browser import check_report  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    ap.add_argument("--report", type=Path, default=Path("validate_out"), help="report folder")
    ap.add_argument("--full", action="store_true", help="full validate run instead of --quick")
    args = ap.parse_args()
    report = validate_all(args.report, quick=not args.full)
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    if (args.report / "overview.png").is_file():
        written.append(
            shutil.copy2(args.report / "overview.png", args.out / "validate_overview.png")
        )
    for outcome in report.outcomes:
        for poster in outcome.posters.values():
            written.append(shutil.copy2(poster, args.out / f"{outcome.name}_frame.png"))
        walker_dir = (args.report / outcome.name).resolve()
        for fig in outcome.section.figures if outcome.section else []:
            fig = Path(fig).resolve()
            try:  # plan_bounded/fig4_cost.png -> <walker>_plan_bounded_fig4_cost.png
                stem = fig.relative_to(walker_dir).with_suffix("").as_posix().replace("/", "_")
            except ValueError:
                stem = fig.stem
            for src in (fig, fig.with_suffix(".json"), fig.with_suffix(".csv")):
                if src.is_file():
                    target = args.out / f"{outcome.name}_{stem}{src.suffix}"
                    written.append(shutil.copy2(src, target))
    written.append(shutil.copy2(args.report / "summary.md", args.out / "summary.md"))
    check = check_report(args.report, args.report / "screenshots")
    if check.problems():
        raise SystemExit("report does not load in Chromium: " + "; ".join(check.problems()))
    shot = args.report / "screenshots" / "first_screen.png"
    kind = "full" if args.full else "quick"
    written.append(shutil.copy2(shot, args.out / f"validate_first_screen_{kind}.png"))
    print(f"{len(written)} files in {args.out} (report: {args.report / 'index.html'})")


if __name__ == "__main__":
    main()
