"""The walker contract: every registered walker conforms, and a fourth walker plugs in through
the registry alone (no shared code touched): CLI rollout, sweep records and the report's
lookup all find it, and its MuJoCo measurement agrees with its own exact prediction."""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import report_toy

from ballwalk_sim import walkers
from ballwalk_sim.cli import main
from ballwalk_sim.cli_common import add_rollout_options, finish_rollout, scenario_from_args
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.result import RolloutResult
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.sweep_records import run_case
from ballwalk_sim.walkers.protocol import ComposedWalker, Walker


class ToyWalker:
    """A physical pendulum released from rest (tests/report_toy.py's model and physics) as an
    object, not a module: the contract is structural. A step is a zero crossing."""

    NAME = "toy-registry"
    MODEL = report_toy.MODEL
    PARAMETERS = report_toy.PARAMETERS
    TRACK_BODY = report_toy.TRACK_BODY

    def make_plant(self, scenario: Scenario):
        return report_toy.make_plant(scenario)

    def run_scenario(self, scenario: Scenario, record_trace: bool = False) -> RolloutResult:
        result = report_toy.run_scenario(scenario, record_trace)
        result.walker = self.NAME
        return result

    def validate(self, out_dir: Path, quick: bool):
        return report_toy.validate(out_dir, quick)

    def video_scenario(self, quick: bool) -> Scenario | None:
        return None

    def register_cli(self, commands) -> None:
        ro = commands["rollout"].add_parser(self.NAME, help="toy pendulum")
        add_rollout_options(ro, steps=4)
        ro.set_defaults(handler=self._rollout)

    def _rollout(self, args) -> int:
        scenario = scenario_from_args(self.NAME, args)
        return finish_rollout(args, scenario, self.run_scenario(scenario), "toy rollout", self)


@pytest.fixture
def toy(monkeypatch):
    walker = ToyWalker()
    monkeypatch.setitem(walkers.REGISTRY, walker.NAME, walker)
    return walker


def test_every_registered_walker_conforms():
    assert list(walkers.REGISTRY) == ["rimless-wheel", "biped", "ball-walker"]
    for name, walker in walkers.REGISTRY.items():
        assert isinstance(walker, Walker), name
        assert walker.NAME == name
    # the Asano walkers are assembled from their parts: plan -> controller -> rollout
    for name in ("rimless-wheel", "biped"):
        assert isinstance(walkers.get(name), ComposedWalker), name


def test_unknown_walker_is_a_one_line_error():
    with pytest.raises(BallwalkError, match="unknown walker 'nope'"):
        walkers.get("nope")


def test_register_refuses_a_non_walker_and_a_taken_name():
    with pytest.raises(BallwalkError, match="not a walker"):
        walkers.register(object())
    with pytest.raises(BallwalkError, match="already registered"):
        clash = ToyWalker()
        clash.NAME = "biped"
        walkers.register(clash)


def test_toy_walker_through_the_registry_alone(toy, tmp_path):
    assert isinstance(toy, Walker) and not isinstance(toy, ComposedWalker)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["rollout", toy.NAME, "--steps", "5", "--json", "--out", str(tmp_path / "run")])
    assert rc == 0
    data = json.loads(out.getvalue())
    assert data["status"] == "ok" and len(data["steps"]) == 5
    # physics: the measured period equals the exact elliptic-integral period of the model
    plant = toy.make_plant(Scenario(toy.NAME))
    exact, small = report_toy.predicted_period(plant.model, report_toy.THETA0)
    assert data["period"] == pytest.approx(exact, rel=1e-4)
    assert abs(data["period"] - small) / small > 1e-2  # the small-angle law is visibly off
    assert (tmp_path / "run" / "scenario.json").exists()
    # the sweep engine finds it by name, and records the same numbers
    rec = run_case(Scenario(toy.NAME, steps=5))
    assert rec["status"] == "ok" and rec["summary"]["period"] == data["period"]
