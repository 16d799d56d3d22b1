"""Open a `ballwalk validate` report in headless Chromium and check it as a reader would see it.

Every image must decode, every video must play in Chromium's own decoder, no request may fail;
screenshots of the 1280x800 first screen and of each walker card go to --shots. Prints one JSON
object (what Chromium saw) and exits 1 when something is wrong.

    python scripts/check_report_in_chromium.py validate_out --shots validate_out/screenshots
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ballwalk_sim.report_browser import BrowserError, check_report


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path, help="the report folder (index.html inside)")
    ap.add_argument("--shots", type=Path, default=None, help="folder for the screenshots")
    args = ap.parse_args()
    try:
        check = check_report(args.report, args.shots)
    except BrowserError as exc:
        print(f"check_report_in_chromium: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(check.to_dict(), indent=1))
    for line in check.problems():
        print(f"check_report_in_chromium: {line}", file=sys.stderr)
    return 1 if check.problems() else 0


if __name__ == "__main__":
    raise SystemExit(main())
