"""Sweep axes ``nominal.NAME`` (Scenario.nominal): a design change of the nominal model of both
the plant and the controller, where ``params.NAME`` is a plant-only model error; and the shipped
impact map (scripts/sweeps/ball_walker_impact_map.toml) reduced to two of its cases."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import mujoco
import pytest

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker_setup import nominal_params, plant_for
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.sweep import run_sweep
from ballwalk_sim.sweep_spec import load_sweep_spec, parse_sweep_spec

SPEC = Path(__file__).resolve().parents[1] / "scripts" / "sweeps" / "ball_walker_impact_map.toml"
PAPER_SOLE = {"l_heel": 0.10, "l_toe": 0.15, "m1": 4.0}  # models/ball_walker.xml


def _sole_extent(model: mujoco.MjModel, geom: str) -> tuple[float, float]:
    """(heel, toe) of a sole box in its foot's frame (m behind / ahead of the ankle)."""
    g = model.geom(geom)
    return float(g.size[0] - g.pos[0]), float(g.size[0] + g.pos[0])


def test_nominal_axes_set_plant_and_controller_alike():
    cases = load_sweep_spec(SPEC).expand()
    assert len(cases) == 4 * 4 * 3
    for case in (cases[0], cases[17], cases[-1]):
        s = case.scenario
        assert s.params == {}  # no plant-only error: the design is the nominal model
        plant, nominal = plant_for(s), nominal_params(s)
        for name in ("l_heel", "l_toe", "m1"):
            assert plant.param(name) == pytest.approx(case.coords[name], abs=1e-12)
            assert getattr(nominal, name) == pytest.approx(case.coords[name], abs=1e-12)
        for foot in ("a", "b"):  # the compiled MuJoCo geometry and mass, both feet
            heel, toe = _sole_extent(plant.model, f"sole_{foot}")
            assert (heel, toe) == pytest.approx((case.coords["l_heel"], case.coords["l_toe"]))
            assert plant.model.body(f"foot_{foot}").mass[0] == pytest.approx(case.coords["m1"])


def test_params_stay_plant_only_beside_nominal():
    s = Scenario("ball-walker", nominal={"l_toe": 0.25}, params={"l_toe": 0.30})
    assert plant_for(s).param("l_toe") == pytest.approx(0.30)
    assert nominal_params(s).l_toe == pytest.approx(0.25)
    assert nominal_params(Scenario("ball-walker")).l_toe == pytest.approx(PAPER_SOLE["l_toe"])


def test_an_empty_nominal_keeps_the_scenario_keys():
    s = Scenario("ball-walker", steps=10)
    assert "nominal" not in s.canonical_json()
    assert s.key() != s.with_(nominal={"m1": 4.0}).key()


@pytest.mark.parametrize(
    ("walker", "path", "message"),
    [
        ("ball-walker", "nominal.l_hee", r"unknown nominal parameter\(s\) l_hee \(known: "),
        ("rimless-wheel", "nominal.m", "walker rimless-wheel takes no nominal parameter values"),
        ("ball-walker", "nominals.m1", "unknown path 'nominals.m1'"),
    ],
)
def test_bad_nominal_axes_are_one_line_errors(walker, path, message):
    spec = {"base": {"walker": walker}, "axes": [{"path": path, "values": [1.0]}]}
    with pytest.raises(BallwalkError, match=message) as exc:
        parse_sweep_spec(spec)
    assert "\n" not in str(exc.value)


@pytest.mark.slow
def test_impact_map_reduced_to_two_cases(tmp_path):
    """The shipped spec at heel 0.10 m, m1 4 kg, toe 0.15 m (the paper's sole) and 0.20 m, two
    steps: on the paper's sole no realizable bounded gait exists (status no_gait, as the README
    states for the nominal contact mode); the longer toe admits one, which falls in step 0 as
    the stance foot leaves the cylinder (measured 0.049 s, the full map's value)."""
    data = tomllib.loads(SPEC.read_text())
    data["base"]["steps"] = 2
    data["axes"] = [
        {"path": "nominal.l_heel", "label": "l_heel", "values": [0.10]},
        {"path": "nominal.l_toe", "label": "l_toe", "values": [0.15, 0.20]},
        {"path": "nominal.m1", "label": "m1", "values": [4.0]},
    ]
    out = run_sweep(parse_sweep_spec(data), tmp_path, workers=1, show_progress=False)
    rows = json.loads((tmp_path / "summary.json").read_text())
    rows = {r["l_toe"]: r for r in rows["rows"]}
    assert rows[0.15]["status"] == "no_gait" and rows[0.15]["steps_survived"] == 0
    assert rows[0.20]["status"] == "fall" and rows[0.20]["steps_survived"] == 0
    assert "stance foot left the cylinder" in rows[0.20]["message"]
    assert any(p.name.startswith("steps_map_l_heel_x_l_toe") for p in out.files)
