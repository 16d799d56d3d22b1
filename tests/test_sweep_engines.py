"""The shipped sweeps give the same summaries under every engine (issue 15: "the same sweep
summaries as before").

Each MuJoCo spec in scripts/sweeps/ is reduced to three of its cases (the first, the middle
and the last of its expansion, so that the axes' ends are covered) and at most five impacts
each; the cases run through the sweep worker's entry point (``run_batch``) once one by one
(``engine="single"``, the walker's own loop) and once in one lockstep batch
(``engine="batch"``). Every record must agree in status, message, summary (every number,
``physics_steps`` included) and step log.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ballwalk_sim.jsonio import dumps
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sweep_records import run_batch
from ballwalk_sim.sweep_spec import load_sweep_spec

SPECS = Path(__file__).resolve().parents[1] / "scripts" / "sweeps"
MUJOCO_SPECS = ["rimless_wheel_basin.toml", "biped_push.toml", "ball_walker_noise_mass.toml"]
MAX_IMPACTS = 5


def reduced_cases(name: str) -> list[dict]:
    """Three cases of the spec (first, middle, last), cut to MAX_IMPACTS impacts."""
    cases = load_sweep_spec(SPECS / name).expand()
    picked = [cases[0], cases[len(cases) // 2], cases[-1]]
    return [c.scenario.with_(steps=min(c.scenario.steps, MAX_IMPACTS)).to_dict() for c in picked]


@pytest.mark.slow
@pytest.mark.parametrize("name", MUJOCO_SPECS)
def test_spec_summaries_are_the_same_under_every_engine(name):
    cases = reduced_cases(name)
    walker = cases[0]["walker"]
    assert batch_mod.supports(walker)
    single = run_batch(cases, engine="single")
    batched = run_batch(cases, engine="batch")
    assert [r["engine"] for r in single] == ["single"] * len(cases)
    assert [r["engine"] for r in batched] == ["batch"] * len(cases)
    for s, b in zip(single, batched):
        assert (b["key"], b["status"], b["message"]) == (s["key"], s["status"], s["message"])
        assert dumps(b["summary"]) == dumps(s["summary"])
        assert dumps(b["steps"]) == dumps(s["steps"])
        # every run that stepped MuJoCo says how many physics steps it took
        if s["status"] != "no_gait":
            assert s["summary"]["physics_steps"] > 0
