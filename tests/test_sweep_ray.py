"""Ray executor on a local Ray instance: bit-identical step logs to the lone and pool runs."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))

import sweep_toy  # noqa: E402

from ballwalk_sim.jsonio import dumps  # noqa: E402
from ballwalk_sim.sim import batch as batch_mod  # noqa: E402
from ballwalk_sim.sim.scenario import Push, Scenario  # noqa: E402
from ballwalk_sim.sweep import read_record, run_sweep  # noqa: E402
from ballwalk_sim.sweep_spec import SweepCase, parse_sweep_spec  # noqa: E402

ray = pytest.importorskip("ray")


@pytest.fixture(autouse=True, scope="module")
def _toy_walker():
    """The test-only toy walker is registered while this module's tests run, then removed
    (the rest of the suite, e.g. the validate report, must not see it)."""
    sweep_toy.register()
    yield
    sweep_toy.unregister()


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray instance for the module (start-up is the slow part)."""
    path = os.pathsep.join([str(TESTS), *sys.path[1:]])
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={
            "env_vars": {"PYTHONPATH": path},
            "worker_process_setup_hook": "sweep_toy.register",
        },
    )
    yield ray
    ray.shutdown()


def _spec_with(scenarios):
    spec = parse_sweep_spec(
        {"base": {"walker": sweep_toy.NAME}, "axes": [{"path": "noise_sigma", "values": [0.0]}]}
    )
    cases = [SweepCase(i, s, {"noise_sigma": s.noise_sigma}) for i, s in enumerate(scenarios)]
    spec.expand = lambda: cases  # type: ignore[method-assign]
    return spec


def test_ray_matches_alone_batch_and_pool(ray_local, tmp_path):
    scenarios = [
        Scenario(sweep_toy.NAME, steps=8, seed=seed, noise_sigma=sigma, push=Push(2, imp))
        for seed, sigma, imp in [(0, 0.5, 0.0), (5, 0.9, 0.3), (9, 0.2, 20.0), (2, 0.0, 1.0)]
    ]
    spec = _spec_with(scenarios)
    run_sweep(
        spec,
        tmp_path / "ray",
        executor="ray",
        batch_size=2,
        engine="batch",
        show_progress=False,
        plots=False,
    )
    run_sweep(
        spec,
        tmp_path / "pool",
        executor="local",
        workers=2,
        batch_size=3,
        show_progress=False,
        plots=False,
    )
    batched = batch_mod.run_lockstep(scenarios, sweep_toy.vector_walker)
    for s, b in zip(scenarios, batched):
        alone = batch_mod.run_single(s)
        via_ray = read_record(tmp_path / "ray" / "results" / f"{s.key()}.json")
        via_pool = read_record(tmp_path / "pool" / "results" / f"{s.key()}.json")
        assert via_ray["engine"] == "batch"
        assert dumps(alone.steps) == dumps(b.steps) == dumps(via_ray["steps"])
        assert dumps(via_ray["steps"]) == dumps(via_pool["steps"])
        assert alone.status == via_ray["status"] == via_pool["status"]
    assert {
        read_record(tmp_path / "ray" / "results" / f"{s.key()}.json")["status"] for s in scenarios
    } == {"ok", "fall"}


@pytest.mark.skipif(
    "rimless-wheel" not in __import__("ballwalk_sim.walkers").walkers.available(),
    reason="rimless wheel not installed",
)
def test_ray_rimless_wheel_matches_run_scenario(ray_local, tmp_path):
    from ballwalk_sim import walkers

    scenarios = [
        Scenario(
            "rimless-wheel",
            steps=2,
            seed=3,
            noise_sigma=0.4,
            push=Push(1, 0.2),
            options={"tset": 0.7},
        ),
        Scenario(
            "rimless-wheel", steps=2, seed=5, params={"torso_inertia": 1.2}, options={"tset": 0.9}
        ),
    ]
    run_sweep(
        _spec_with(scenarios),
        tmp_path / "ray",
        executor="ray",
        batch_size=2,
        engine="batch",
        show_progress=False,
        plots=False,
    )
    for s in scenarios:
        ref = walkers.get("rimless-wheel").run_scenario(s)
        rec = read_record(tmp_path / "ray" / "results" / f"{s.key()}.json")
        assert rec["engine"] == "batch"
        assert rec["status"] == ref.status
        assert dumps(rec["steps"]) == dumps(ref.steps)


def _other_walker_scenarios():
    from ballwalk_sim import walkers

    out = []
    if "biped" in walkers.available():
        out += [
            Scenario(
                "biped", steps=3, seed=7, noise_sigma=0.3, push=Push(1, 1.0), options={"tset": 0.7}
            )
        ]
    if "ball-walker" in walkers.available():
        out += [
            Scenario(
                "ball-walker",
                steps=3,
                seed=3,
                noise_sigma=0.2,
                params={"m2": 70.0, "I2": 15.0},
                options={"linear": True},
            )
        ]
    return out


def test_single_path_walkers_identical_alone_pool_and_ray(ray_local, tmp_path):
    """Walkers without a lockstep path run case by case: the same numbers in any process."""
    from ballwalk_sim import walkers

    scenarios = _other_walker_scenarios()
    if not scenarios:
        pytest.skip("biped not installed")
    spec = _spec_with(scenarios)
    run_sweep(
        spec, tmp_path / "ray", executor="ray", batch_size=1, show_progress=False, plots=False
    )
    run_sweep(spec, tmp_path / "pool", workers=2, batch_size=1, show_progress=False, plots=False)
    for s in scenarios:
        alone = walkers.get(s.walker).run_scenario(s)
        for where in ("ray", "pool"):
            rec = read_record(tmp_path / where / "results" / f"{s.key()}.json")
            assert rec["engine"] == "single"
            assert rec["status"] == alone.status, (where, s.walker)
            assert dumps(rec["steps"]) == dumps(alone.steps), (where, s.walker)
