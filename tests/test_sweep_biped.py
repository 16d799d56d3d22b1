"""The semicircular-foot biped on the lockstep batched path: bit-identical to its own single
path (sim/batch_semicircular_biped.py against walkers.semicircular_biped.run_scenario)."""

from __future__ import annotations

import pytest

from ballwalk_sim import walkers
from ballwalk_sim.control.semicircular_biped import desired_output
from ballwalk_sim.jsonio import dumps
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.sweep_records import AUTO_SINGLE, BATCH_MIN, run_batch
from ballwalk_sim.theory import semicircular_biped as sb

pytestmark = pytest.mark.skipif("biped" not in walkers.available(), reason="biped not installed")

SCENARIOS = [
    # torque noise and a push 0.1 s after the first impact's record
    Scenario("biped", steps=2, seed=4, noise_sigma=0.5, push=Push(1, 1.0), options={"tset": 0.7}),
    # model error (the controller probes its nominal model) and a start-speed perturbation
    Scenario(
        "biped",
        steps=1,
        seed=1,
        params={"hip_mass": 11.0},
        init_perturbation={"dv_plus": 0.05},
        options={"tset": 0.8},
    ),
    # a hard push: the stance foot slips (a status, not an exception)
    Scenario("biped", steps=3, seed=3, noise_sigma=0.05, push=Push(1, 12.0), options={"tset": 0.7}),
    # passive walking down a slope (the passive swing-foot rule, no probes)
    Scenario(
        "biped",
        steps=1,
        params={"slope": 0.05, "foot_radius": 0.005},
        options={"passive": True},
    ),
    # passive on level ground: no gait, recorded
    Scenario("biped", steps=1, options={"passive": True}),
    # a push at step 0, which BipedSim never applies (it counts impacts from 1)
    Scenario("biped", steps=1, push=Push(0, 3.0), options={"tset": 0.6}),
]


@pytest.fixture(scope="module")
def single_runs():
    module = walkers.get("biped")
    return [module.run_scenario(s) for s in SCENARIOS]


def test_lockstep_batch_is_bit_identical_to_run_scenario(single_runs):
    assert batch_mod.supports("biped")
    batched = batch_mod.run_lockstep(SCENARIOS[::-1], batch_mod.BATCH_WALKERS["biped"], 1)
    for ref, b in zip(single_runs, batched[::-1]):
        assert b.status == ref.status and b.message == ref.message
        assert dumps(b.steps) == dumps(ref.steps)
        assert dumps(b.summary) == dumps(ref.summary)
    assert [r.status for r in single_runs] == ["ok", "ok", "slip", "ok", "no_gait", "ok"]
    # physics sanity of the runs compared: the hip-locked impact ratio of the controlled gait
    # (rigid, inelastic impact map (38): v+/v- = 0.92 at alpha = 0.2 rad) and the slip's size
    assert 0.90 < single_runs[0].summary["ratio_mean"] < 0.94
    assert "slips at" in single_runs[2].message


def test_sweep_batch_engine_runs_the_biped(single_runs):
    recs = run_batch([s.to_dict() for s in SCENARIOS[3:5]], engine="batch")
    assert [r["engine"] for r in recs] == ["batch", "batch"]
    for rec, ref in zip(recs, single_runs[3:5]):
        assert rec["status"] == ref.status and dumps(rec["steps"]) == dumps(ref.steps)


def test_controller_quintic_is_the_theory_output():
    """The controller's array-friendly (41) equals the theory's scalar one (to rounding)."""
    alpha, tset = 0.2, 0.7
    for t in (-0.1, 0.0, 0.05, 0.3, 0.55, 0.7, 0.9):
        tau = min(max(t, 0.0) / tset, 1.0)
        y, yd, ydd = desired_output(alpha, tset, tau)
        assert y == pytest.approx(sb.y_desired(alpha, tset, t), abs=1e-15)
        assert yd == pytest.approx(sb.yd_desired(alpha, tset, t), abs=1e-14)
        assert ydd == pytest.approx(sb.ydd_desired(alpha, tset, t), abs=1e-13)
    assert desired_output(alpha, tset, 1.0) == (2 * alpha, 0.0, 0.0)
    assert desired_output(alpha, tset, 0.0) == (-2 * alpha, 0.0, 0.0)


def test_auto_engine_keeps_the_biped_on_its_single_path():
    """sweep_records.AUTO_SINGLE: the biped's lockstep path is slower than its single path, so
    'auto' runs even BATCH_MIN cases one by one ('batch' still takes them; zero-step cases keep
    this test to the setup)."""
    cases = [Scenario("biped", steps=0, seed=i, options={"tset": 0.7}) for i in range(BATCH_MIN)]
    auto = run_batch([s.to_dict() for s in cases], engine="auto")
    assert {r["engine"] for r in auto} == {"single"}
    batch = run_batch([s.to_dict() for s in cases[:2]], engine="batch")
    assert {r["engine"] for r in batch} == {"batch"}
    assert [r["summary"] for r in batch] == [r["summary"] for r in auto[:2]]
    assert "biped" in AUTO_SINGLE
