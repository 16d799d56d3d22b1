"""Sweep axes ``nominal.NAME`` (Scenario.nominal): a design change of the nominal model of both
the plant and the controller, where ``params.NAME`` is a plant-only model error; and the shipped
impact map (scripts/sweeps/ball_walker_impact_map.toml) reduced to two of its cases."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker_setup import nominal_params, plant_for
from ballwalk_sim.sim.scenario import Scenario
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


def _reduced_impact_map(folder: Path) -> Path:
    """The shipped spec at heel 0.10 m, m1 4 kg, toe 0.15 and 0.20 m, two steps (its text edited,
    so every other setting is the shipped one)."""
    text = SPEC.read_text()
    for old, new in [
        ("steps = 20", "steps = 2"),
        ("values = [0.10, 0.15, 0.20, 0.25]", "values = [0.10]"),
        ("values = [0.15, 0.20, 0.25, 0.30]", "values = [0.15, 0.20]"),
        ("values = [4.0, 2.0, 1.0]", "values = [4.0]"),
    ]:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = folder / "impact_map_two_cases.toml"
    path.write_text(text)
    assert len(load_sweep_spec(path).expand()) == 2
    return path


@pytest.mark.slow
def test_impact_map_reduced_to_two_cases(tmp_path):
    """The shipped spec reduced to two cases, run as a user runs it (``ballwalk sweep`` in a
    fresh process): on the paper's sole (toe 0.15 m) no realizable bounded gait exists (status
    no_gait, as the README states for the nominal contact mode); the longer toe admits one,
    which falls in step 0 as the stance foot leaves the cylinder (measured 0.049 s, the full
    map's value). A fresh process, because inside the whole suite's pytest process the same
    sweep's forked plan workers ran for over 10 minutes instead of ~20 s (cause not found; the
    sweep alone, in pytest or a script, takes 17-20 s)."""
    spec = _reduced_impact_map(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ballwalk_sim.cli", "sweep", str(spec), "--workers", "1"]
    done = subprocess.run(
        [*cmd, "--out", str(out)], capture_output=True, text=True, timeout=600, env=os.environ
    )
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads((out / "summary.json").read_text())
    rows = {r["l_toe"]: r for r in rows["rows"]}
    assert rows[0.15]["status"] == "no_gait" and rows[0.15]["steps_survived"] == 0
    assert rows[0.20]["status"] == "fall" and rows[0.20]["steps_survived"] == 0
    assert "stance foot left the cylinder" in rows[0.20]["message"]
    assert any(p.name.startswith("steps_map_l_heel_x_l_toe") for p in out.rglob("*.png"))
