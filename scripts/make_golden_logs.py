"""Write the golden rollout step logs in tests/golden/ (never edit those files by hand).

Each case is a `ballwalk rollout ... --json` command line: a short seeded rollout of one walker
(with actuator noise and, where the walker models it, a push). Its JSON object, with the
wall-clock timings removed, is stored with the MuJoCo and numpy versions that produced it.
`tests/test_golden_logs.py` re-runs every case and compares every number at RTOL / ATOL, so a
refactoring that changes behaviour fails there.

    python scripts/make_golden_logs.py            # rewrite all golden files
    python scripts/make_golden_logs.py biped_active   # rewrite one case
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOLDEN_DIR = ROOT / "tests" / "golden"

# Relative and absolute tolerance of the comparison in tests/test_golden_logs.py.
RTOL = 1e-6
ATOL = 1e-9

# case name -> `ballwalk` argv. Few steps each, so the whole check runs in seconds.
CASES: dict[str, list[str]] = {
    "rimless_wheel_active": [
        "rollout", "rimless-wheel", "--steps", "4", "--seed", "3",
        "--noise", "0.05", "--push", "2:0.5", "--json",
    ],
    "rimless_wheel_passive": [
        "rollout", "rimless-wheel", "--passive", "--param", "slope=0.05", "--steps", "3", "--json",
    ],
    "biped_active": [
        "rollout", "biped", "--steps", "4", "--seed", "3",
        "--noise", "0.05", "--push", "2:0.3", "--json",
    ],
    "biped_passive": [
        "rollout", "biped", "--passive", "--param", "slope=0.0524",
        "--param", "foot_radius=0.005", "--steps", "3", "--json",
    ],
    "ball_walker_kinematic": [
        "rollout", "ball-walker", "--steps", "3", "--seed", "3",
        "--noise", "0.2", "--push", "1:1.0", "--json",
    ],
    "ball_walker_linear": [
        "rollout", "ball-walker", "--linear", "--steps", "5", "--seed", "3",
        "--noise", "0.2", "--json",
    ],
}  # fmt: skip


def is_timing_key(key: str) -> bool:
    """Wall-clock measurements, which differ between runs: 'wall_s', 'reset_wall_s', '..._per_s'."""
    return key.endswith("wall_s") or key.endswith("_per_s")


def strip_timings(obj: Any) -> Any:
    """``obj`` without any timing key, at any depth."""
    if isinstance(obj, dict):
        return {k: strip_timings(v) for k, v in obj.items() if not is_timing_key(k)}
    if isinstance(obj, list):
        return [strip_timings(v) for v in obj]
    return obj


def run_case(argv: list[str]) -> dict[str, Any]:
    """The rollout JSON that ``ballwalk argv`` prints, timings stripped."""
    from ballwalk_sim.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(list(argv))
    if rc != 0:
        raise RuntimeError(f"ballwalk {' '.join(argv)} exited with {rc}")
    return strip_timings(json.loads(out.getvalue()))


def golden_path(name: str) -> Path:
    return GOLDEN_DIR / f"{name}.json"


def _commit() -> str:
    try:
        return subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def write_case(name: str) -> Path:
    """Run case ``name`` and write its golden file."""
    argv = CASES[name]
    record = {
        "argv": argv,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "generated_at_commit": _commit(),
        "rtol": RTOL,
        "atol": ATOL,
        "result": run_case(argv),
    }
    path = golden_path(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1, allow_nan=False) + "\n")
    return path


def main(names: list[str]) -> int:
    unknown = [n for n in names if n not in CASES]
    if unknown:
        print(f"unknown case(s): {', '.join(unknown)} (known: {', '.join(CASES)})")
        return 2
    for name in names or list(CASES):
        print(write_case(name))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
