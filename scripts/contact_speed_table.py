"""The ball walker's contact-mode operating points from a sweep's results (README table).

  python scripts/contact_speed_table.py SWEEP_OUT_DIR [--best N]

SWEEP_OUT_DIR: the --out of `ballwalk sweep scripts/sweeps/ball_walker_contact_speed.toml`;
prints the markdown table of every case (variant, T, plan speed, status, mean speed against the
plan's, post-impact error, F1 impulse MuJoCo vs collision model, sole use), then the N points
closest to the issue's contact-mode targets.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ballwalk_sim.analysis.ball_walker_contact_points import (
    closest_points,
    point_summary,
    points_table,
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--best", type=int, default=3)
    a = ap.parse_args()
    files = sorted((a.out / "results").glob("*.json"))
    if not files:
        print(f"error: no results in {a.out / 'results'}", file=sys.stderr)
        return 2
    points = [point_summary(json.loads(f.read_text())) for f in files]
    print(points_table(points))
    print(f"closest to the targets (of {len(points)}):")
    for p in closest_points(points, a.best):
        print(json.dumps({k: p[k] for k in p if k != "message"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
