"""The rimless wheel on the lockstep batched path: bit-identical to its own single path."""

from __future__ import annotations

import pytest

from ballwalk_sim import walkers
from ballwalk_sim.jsonio import dumps
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.sweep import read_record, run_sweep
from ballwalk_sim.sweep_records import run_batch
from ballwalk_sim.sweep_spec import SweepCase, parse_sweep_spec

pytestmark = pytest.mark.skipif(
    "rimless-wheel" not in walkers.available(), reason="rimless wheel not installed"
)

SCENARIOS = [
    # torque noise and a push after the first impact
    Scenario(
        "rimless-wheel", steps=2, seed=4, noise_sigma=0.5, push=Push(1, 0.3), options={"tset": 0.7}
    ),
    # model error (the controller probes its nominal model) and a start-speed perturbation
    Scenario(
        "rimless-wheel",
        steps=2,
        seed=1,
        params={"hub_mass": 2.3},
        init_perturbation={"dv_plus": 0.05},
        options={"tset": 0.8},
    ),
    # a hard push: the wheel fails (a status, not an exception)
    Scenario(
        "rimless-wheel", steps=3, seed=2, noise_sigma=1.0, push=Push(1, 0.8), options={"tset": 0.7}
    ),
]


@pytest.fixture(scope="module")
def single_runs():
    module = walkers.get("rimless-wheel")
    return [module.run_scenario(s) for s in SCENARIOS]


def test_lockstep_batch_is_bit_identical_to_run_scenario(single_runs):
    assert batch_mod.supports("rimless-wheel")
    batched = batch_mod.run_lockstep(SCENARIOS[::-1], batch_mod.BATCH_WALKERS["rimless-wheel"])
    for ref, b in zip(single_runs, batched[::-1]):
        assert b.status == ref.status and b.message == ref.message
        assert dumps(b.steps) == dumps(ref.steps)
        assert dumps(b.summary) == dumps(ref.summary)  # per-impact details included
    assert [r.status for r in single_runs][:2] == ["ok", "ok"]
    assert single_runs[2].status != "ok"
    # the impact ratio is the rigid-impact map's (a physics sanity check of the batch run)
    ratio = single_runs[0].summary["details"][0]["ratio"]
    assert 0.7 < ratio < 0.9


def test_pool_matches_single_path(single_runs, tmp_path):
    spec = parse_sweep_spec(
        {"base": {"walker": "rimless-wheel"}, "axes": [{"path": "noise_sigma", "values": [0.0]}]}
    )
    cases = [SweepCase(i, s, {"noise_sigma": s.noise_sigma}) for i, s in enumerate(SCENARIOS)]
    spec.expand = lambda: cases  # type: ignore[method-assign]
    run_sweep(
        spec,
        tmp_path / "pool",
        workers=2,
        batch_size=2,
        engine="batch",
        show_progress=False,
        plots=False,
    )
    engines = []
    for s, ref in zip(SCENARIOS, single_runs):
        rec = read_record(tmp_path / "pool" / "results" / f"{s.key()}.json")
        engines.append(rec["engine"])
        assert rec["status"] == ref.status
        assert dumps(rec["steps"]) == dumps(ref.steps)
    assert engines == ["batch", "batch", "batch"]  # a batch of two, then a batch of one


def test_no_gait_is_recorded_in_a_batch():
    bad = Scenario("rimless-wheel", steps=2, options={"passive": True})  # level ground
    good = SCENARIOS[0].with_(steps=1)
    recs = run_batch([bad.to_dict(), good.to_dict()], engine="batch")
    assert recs[0]["status"] == "no_gait" and "slope" in recs[0]["message"]
    assert recs[1]["status"] == "ok" and len(recs[1]["steps"]) == 1


def test_push_at_step_zero_is_treated_as_the_walker_does():
    """WheelSim.run arms a push only after recording impact number push.step >= 1."""
    s = Scenario("rimless-wheel", steps=1, push=Push(0, 0.5), options={"tset": 0.7})
    ref = walkers.get("rimless-wheel").run_scenario(s)
    assert dumps(batch_mod.run_single(s).steps) == dumps(ref.steps)
