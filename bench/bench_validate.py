"""Wall time of `ballwalk validate --quick`, whole and per walker, against its 120 s budget.

Runs the command in a subprocess (cold interpreter, as a user runs it) into a temporary folder and
prints the total wall time and each walker's, read from summary.json, as ratios to the budget
(QUICK_BUDGET_S) and to each walker's share (QUICK_SHARE_S), and the run's CPU time (user + sys),
which the load hardly changes. Report `uptime` beside the figure: on a shared 2-core machine
the load changes the wall time.

    python bench/bench_validate.py [--full]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ballwalk_sim.report import QUICK_BUDGET_S, QUICK_SHARE_S


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the full run instead of --quick")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "validate_out"
        cmd = [sys.executable, "-m", "ballwalk_sim.cli", "validate", "--out", str(out)]
        if not args.full:
            cmd.append("--quick")
        t0 = time.perf_counter()
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
        wall = time.perf_counter() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
        if proc.returncode != 0:
            print(proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "failed")
            return 1
        summary = json.loads((out / "summary.json").read_text())
    print(f"load average {os.getloadavg()[0]:.1f}")
    label = "full" if args.full else "quick"
    print(
        f"validate --{label}: {wall:.1f} s wall, "
        f"{wall / QUICK_BUDGET_S:.2f} of the {QUICK_BUDGET_S:.0f} s budget"
    )
    # CPU seconds of the validate process (user + sys, its children included): on a shared
    # machine the wall time grows with the load, the CPU time hardly; a mostly one-threaded
    # run needs about this much wall time on an idle machine
    print(f"  cpu {cpu:.1f} s (user + sys), {cpu / QUICK_BUDGET_S:.2f} of the budget")
    for walker in summary.get("walkers", []):
        w = float(walker.get("validate_s") or 0.0) + float(walker.get("video_s") or 0.0)
        name = f"{walker.get('walker')} ({walker.get('variant')})"
        print(f"  {name}: {w:.1f} s, {w / QUICK_SHARE_S:.2f} of its {QUICK_SHARE_S:.0f} s share")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
