"""Test-wide settings: single-threaded BLAS (tiny matrices; threads only contend on 2 cores);
the toy pendulum walker (tests/report_toy.py) and a short run of it, for the render tests."""

import os

import pytest

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


@pytest.fixture
def toy_registry(monkeypatch):
    """The registry holding only the toy pendulum; returns the toy walker module."""
    import report_toy

    from ballwalk_sim import walkers

    monkeypatch.setattr(walkers, "available", lambda: {report_toy.NAME: report_toy})
    return report_toy


@pytest.fixture(scope="module")
def toy_run():
    """(scenario, result) of a 2-step toy rollout with its trace recorded."""
    import report_toy

    from ballwalk_sim.sim.scenario import Scenario

    scenario = Scenario(walker=report_toy.NAME, steps=2)
    return scenario, report_toy.run_scenario(scenario, record_trace=True)
