"""The plan multistart's process pool after the parent has used proxsuite's OpenMP: with
``ballwalk_sim.deterministic_qp``'s one-thread default the forked workers finish; a libgomp
thread team inherited through fork makes them spin forever in their first QP."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent(
    """
    import numpy as np
    import ballwalk_sim  # noqa: F401  (before proxsuite: plain build, one OpenMP thread)
    import proxsuite
    from ballwalk_sim.sim.scenario import Scenario
    from ballwalk_sim.sim.ball_walker_setup import setup_for

    # a QP large enough for a parallel region in the parent
    n = 400
    rng = np.random.default_rng(0)
    M = rng.standard_normal((n, n))
    C = rng.standard_normal((n, n))
    proxsuite.proxqp.dense.solve(
        M @ M.T + np.eye(n), rng.standard_normal(n), None, None, C, -np.ones(n), np.ones(n)
    )
    sc = Scenario(
        "ball-walker",
        steps=1,
        variant="long-sole",
        options={
            "swing": "contact",
            "speed": 0.05,
            "step_time": 0.6,
            "impact_model": "rigid-lump",
            "starts": 30,
            "workers": 2,
        },
    )
    s = setup_for(sc)
    print("plan done", s.theory.plan is not None)
    """
)


@pytest.mark.slow
def test_plan_workers_forked_after_a_parallel_qp_finish(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    env["BALLWALK_CACHE"] = str(tmp_path)  # a fresh plan: the pool must run
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=240
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "plan done True" in out.stdout
