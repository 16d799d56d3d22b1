"""The ball walker on the lockstep batched path: bit-identical to its own single path
(``BallWalkerRun.run``), and the sweep's engine switch routing its scenarios."""

from __future__ import annotations

import pytest

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import dumps
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.ball_walker_setup import run_mujoco
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.sweep import run_sweep
from ballwalk_sim.sweep_records import run_batch
from ballwalk_sim.sweep_spec import parse_sweep_spec

WALKS = {"swing": "kinematic", "bounded": False, "speed_correction": True}  # the sweeps' base

SCENARIOS = [
    # torque noise and a push in the first physics step
    Scenario("ball-walker", steps=2, seed=1, noise_sigma=0.3, push=Push(0, 1.0), options=WALKS),
    # plant-only model error (the controller keeps the nominal model), a start perturbation
    Scenario(
        "ball-walker",
        steps=2,
        seed=2,
        params={"m2": 70.0, "I2": 15.0},
        init_perturbation={"theta0dot": 0.005},
        options=WALKS,
    ),
    # a hard push in step 1: the walker falls (a status, not an exception)
    Scenario("ball-walker", steps=3, seed=3, noise_sigma=0.2, push=Push(1, 8.0), options=WALKS),
]


@pytest.fixture(scope="module")
def single_runs():
    return [run_mujoco(s) for s in SCENARIOS]


def test_lockstep_batch_is_bit_identical_to_the_single_path(single_runs):
    assert batch_mod.supports("ball-walker")
    factory = batch_mod.BATCH_WALKERS["ball-walker"]
    batched = batch_mod.run_lockstep(SCENARIOS[::-1], factory, nthread=2)[::-1]
    for ref, b in zip(single_runs, batched):
        assert b.status == ref.status and b.message == ref.message
        assert dumps(b.to_json()) == dumps(ref.to_json())  # step log and summary, no timings
    assert [r.status for r in single_runs] == ["ok", "ok", "fall"]
    assert "off the sole" in single_runs[2].message
    # physics sanity of the runs compared: the walker rolls the cylinder at the plan's speed
    for r in single_runs[:2]:
        assert r.summary["mean_speed"] == pytest.approx(0.2, rel=0.05)


def test_engine_switch_routes_the_ball_walker(single_runs):
    linear = Scenario("ball-walker", steps=2, options={"linear": True, "bounded": False})
    contact = Scenario("ball-walker", steps=1, options={"swing": "contact"})
    assert batch_mod.unsupported(SCENARIOS[0]) is None
    assert "linear" in batch_mod.unsupported(linear)
    assert "kinematic swing only" in batch_mod.unsupported(contact)
    recs = run_batch([SCENARIOS[1].to_dict(), linear.to_dict()], engine="batch")
    assert recs[0]["engine"] == "batch" and recs[0]["status"] == "ok"
    assert dumps(recs[0]["steps"]) == dumps(single_runs[1].to_json()["steps"])
    assert recs[1]["status"] == "error" and "no batched path" in recs[1]["message"]
    # auto: a group below the batch minimum (and the linear model) runs one by one
    recs = run_batch([linear.to_dict()], engine="auto")
    assert recs[0]["engine"] == "single" and recs[0]["status"] == "ok"


def test_engine_batch_refuses_a_contact_swing_sweep(tmp_path):
    spec = parse_sweep_spec(
        {
            "base": {"walker": "ball-walker", "steps": 1, "options": {"swing": "contact"}},
            "axes": [{"path": "noise_sigma", "values": [0.0]}],
        }
    )
    with pytest.raises(BallwalkError, match=r"kinematic swing only.*--engine auto or single"):
        run_sweep(spec, tmp_path / "out", engine="batch", show_progress=False, plots=False)
