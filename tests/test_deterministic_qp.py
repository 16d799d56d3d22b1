"""Same seed, same numbers across processes: the gait optimizer's QPs (proxsuite)."""

from __future__ import annotations

import os
import subprocess
import sys

_PLAN = """
import hashlib, numpy as np
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.gait import plan_gait
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec
from ballwalk_sim.sim.ball_walker_setup import nominal_params
import proxsuite
spec = load_controller_spec()
plan = plan_gait(nominal_params(Scenario("ball-walker")), 0.2, 0.5, 8, 0, 1, True, spec)
data = np.concatenate([np.r_[o.cost, o.x0] for o in plan.optima])
print(proxsuite.proxqp.__name__, hashlib.sha256(data.tobytes()).hexdigest())
"""


def _run(extra_env: dict[str, str]) -> str:
    out = subprocess.run(
        [sys.executable, "-c", _PLAN],
        capture_output=True,
        text=True,
        timeout=300,
        env={
            "PATH": "/usr/bin:/bin",
            "BALLWALK_CACHE": "off",
            "PYTHONPATH": os.environ.get("PYTHONPATH", ""),
            **extra_env,
        },
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_plain_proxsuite_build_is_loaded() -> None:
    import ballwalk_sim  # noqa: F401, I001  (first: it picks the build)
    import proxsuite

    assert proxsuite.proxqp.__name__ == "proxsuite.proxsuite_pywrap.proxqp"


def test_gait_optima_bit_identical_across_processes() -> None:
    """Eight bounded starts (QPs at their iteration limit, where the AVX2 build's
    alignment-dependent reductions showed) give the same optima bit for bit in three
    processes with different heap layouts (different environment sizes)."""
    runs = {_run({"PAD": "x" * n}) for n in (0, 1000, 50000)}
    assert len(runs) == 1, runs
    assert next(iter(runs)).startswith("proxsuite.proxsuite_pywrap.proxqp ")
