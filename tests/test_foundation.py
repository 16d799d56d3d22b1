"""The spine: plant loading and parameter overrides, scenarios, controller specs, JSON, CLI."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from ballwalk_sim import plant as plant_mod
from ballwalk_sim.analysis.compare import ComparisonRow
from ballwalk_sim.control.spec import load_spec
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import dumps, write_json_atomic
from ballwalk_sim.sim.scenario import Push, Scenario, parse_push

TINY = """
<mujoco model="tiny">
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="ball" pos="0 0 1">
      <freejoint/>
      <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.2 0.3"/>
      <geom name="ball_geom" type="sphere" size="0.1" friction="0.7 0.005 0.0001"
            solref="0.02 1"/>
    </body>
  </worldbody>
</mujoco>
"""

PARAMS = {
    p.name: p
    for p in (
        plant_mod.parameter("mass", "kg", "ball mass", plant_mod.body_mass("ball", "")),
        plant_mod.parameter("inertia", "kg m^2", "I_yy", plant_mod.body_inertia_y("ball")),
        plant_mod.parameter("slope", "rad", "incline", plant_mod.slope()),
        plant_mod.parameter("g", "m/s^2", "gravity", plant_mod.gravity()),
        plant_mod.parameter("timestep", "s", "step", plant_mod.timestep()),
        plant_mod.parameter("friction", "-", "mu", plant_mod.geom_friction(("ball_geom",))),
        plant_mod.parameter(
            "timeconst", "s", "solref", plant_mod.geom_solref_timeconst(("ball_geom",))
        ),
    )
}


@pytest.fixture()
def tiny_path(tmp_path):
    path = tmp_path / "tiny.xml"
    path.write_text(TINY)
    return path


def test_parameters_read_back_from_compiled_model(tiny_path):
    p = plant_mod.load_plant(tiny_path, PARAMS)
    assert p.param("mass") == pytest.approx(2.0)
    assert p.param("inertia") == pytest.approx(0.2)
    assert p.param("slope") == pytest.approx(0.0)
    assert p.param("g") == pytest.approx(9.81)
    assert p.param("friction") == pytest.approx(0.7)


def test_overrides_change_the_compiled_plant_only(tiny_path):
    over = {
        "mass": 3.5,
        "inertia": 0.4,
        "slope": 0.05,
        "timestep": 5e-4,
        "friction": 1.2,
        "timeconst": 0.004,
    }
    p = plant_mod.load_plant(tiny_path, PARAMS, over)
    for name, value in over.items():
        assert p.param(name) == pytest.approx(value), name
    # the slope tilts gravity and keeps its magnitude
    assert np.linalg.norm(p.model.opt.gravity) == pytest.approx(9.81)
    assert p.model.opt.gravity[0] == pytest.approx(9.81 * math.sin(0.05))
    nominal = plant_mod.load_plant(tiny_path, PARAMS)
    assert nominal.param("mass") == pytest.approx(2.0)


def test_mass_override_changes_the_physics(tiny_path):
    """A body's total weight in a mass-matrix sense: M[2,2] of the free joint is the mass."""
    import mujoco

    p = plant_mod.load_plant(tiny_path, PARAMS, {"mass": 5.0})
    d = mujoco.MjData(p.model)
    mujoco.mj_forward(p.model, d)
    full = np.zeros((p.model.nv, p.model.nv))
    mujoco.mj_fullM(p.model, d, full)
    assert full[2, 2] == pytest.approx(5.0)


def test_bad_plant_input_is_one_line_error(tmp_path, tiny_path):
    with pytest.raises(BallwalkError, match="not found"):
        plant_mod.load_plant(tmp_path / "missing.xml", PARAMS)
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(BallwalkError, match="cannot load model") as info:
        plant_mod.load_plant(bad, PARAMS)
    assert "\n" not in str(info.value)
    with pytest.raises(BallwalkError, match="unknown parameter 'nope'"):
        plant_mod.load_plant(tiny_path, PARAMS, {"nope": 1.0})
    with pytest.raises(BallwalkError, match="positive"):
        plant_mod.load_plant(tiny_path, PARAMS, {"mass": -1.0})
    with pytest.raises(BallwalkError, match="NAME=VALUE"):
        plant_mod.parse_param_overrides(["mass"])
    with pytest.raises(BallwalkError, match="not a number"):
        plant_mod.parse_param_overrides(["mass=heavy"])
    assert plant_mod.parse_param_overrides(["m2=70", "I2=15"]) == {"m2": 70.0, "I2": 15.0}


def test_scenario_hash_json_roundtrip():
    a = Scenario(
        "rimless-wheel",
        steps=10,
        seed=3,
        params={"hub_mass": 2.5},
        push=Push(4, 1.5),
        options={"tset": 0.7},
    )
    b = Scenario.from_dict(json.loads(json.dumps(a.to_dict())))
    assert a == b and a.key() == b.key() and hash(a) == hash(b)
    assert a.with_(seed=4).key() != a.key()
    assert a.with_(params={"hub_mass": 2.6}).key() != a.key()
    with pytest.raises(BallwalkError, match="unknown scenario key"):
        Scenario.from_dict({"walker": "x", "colour": "red"})
    assert parse_push("5:2.0") == Push(5, 2.0)
    with pytest.raises(BallwalkError):
        parse_push("five")


@dataclass
class _Gains:
    kp: float = 1.0
    kd: float = 2.0


@dataclass
class _Spec:
    name: str = "x"
    steps: int = 3
    gains: _Gains = None  # type: ignore[assignment]
    weights: tuple = ()


def test_controller_spec_strict_keys(tmp_path):
    good = tmp_path / "c.toml"
    good.write_text('name = "pd"\nsteps = 4\nweights = [1, 2]\n[gains]\nkp = 10\nkd = 0.5\n')
    spec = load_spec(_Spec, good, {"gains.kp": 20.0})
    assert spec.gains.kp == 20.0 and spec.gains.kd == 0.5 and spec.weights == (1.0, 2.0)
    bad_key = tmp_path / "k.toml"
    bad_key.write_text("[gains]\nkq = 1\n")
    with pytest.raises(BallwalkError, match="unknown key"):
        load_spec(_Spec, bad_key)
    bad_type = tmp_path / "t.toml"
    bad_type.write_text('steps = "many"\n')
    with pytest.raises(BallwalkError, match="integer"):
        load_spec(_Spec, bad_type)
    broken = tmp_path / "b.toml"
    broken.write_text("steps = = 3\n")
    with pytest.raises(BallwalkError, match="malformed TOML"):
        load_spec(_Spec, broken)
    with pytest.raises(BallwalkError, match="not found"):
        load_spec(_Spec, tmp_path / "none.toml")


def test_controller_defaults_live_only_in_the_toml(tmp_path):
    """The Asano controllers' dataclasses carry no defaults: a key left out of the TOML is a
    one-line error naming it, and the bundled files give every value."""
    from ballwalk_sim.control import rimless_wheel as crw
    from ballwalk_sim.control import semicircular_biped as cb

    for cls in (crw.OutputFollowingSpec, cb.OutputFollowingSpec):
        fields = dataclasses.fields(cls)
        assert all(f.default is dataclasses.MISSING for f in fields), cls
    assert crw.load_controller_spec(None).tset == 0.7 and cb.load_controller_spec().kp == 2500.0
    partial = tmp_path / "p.toml"
    partial.write_text("tset = 0.7\nkp = 2500.0\nkd = 100.0\nprobe = 1.0\n")
    with pytest.raises(BallwalkError, match=r"missing key.*passive"):
        cb.load_controller_spec(str(partial))


def test_json_is_strict_and_atomic(tmp_path):
    text = dumps({"a": np.float64("nan"), "b": np.arange(3), "c": np.int64(2), "d": math.inf})
    assert json.loads(text) == {"a": None, "b": [0, 1, 2], "c": 2, "d": None}
    target = tmp_path / "out" / "r.json"
    write_json_atomic(target, {"x": 1})
    assert json.loads(target.read_text()) == {"x": 1}
    assert [p.name for p in target.parent.iterdir()] == ["r.json"]


def test_comparison_row_verdicts():
    def row(predicted, measured, tolerance, tolerance_kind="rel"):
        return ComparisonRow(
            walker="w",
            quantity="q",
            predicted=predicted,
            measured=measured,
            tolerance=tolerance,
            tolerance_kind=tolerance_kind,
        )

    assert row(1.0, 1.001, 0.002).passed is True
    assert row(1.0, 1.01, 0.002).passed is False
    assert row(0.1, 0.1025, 0.003, "abs").passed is True
    assert row(1.0, None, 0.1).passed is False
    assert row(1.0, 2.0, None).passed is None
    assert row(1.0, 2.0, None).kind == "reported" and row(1.0, 1.0, 0.1).kind == (
        "mujoco-vs-prediction"
    )
    # a theory check without a tolerance asserts nothing: it is reported, not counted
    theory = dict(walker="w", quantity="q", predicted=1.0, measured=1.0, kind="theory-vs-theory")
    assert ComparisonRow(**theory, tolerance=None).kind == "reported"
    assert ComparisonRow(**theory, tolerance=1e-9).kind == "theory-vs-theory"
    with pytest.raises(TypeError):
        ComparisonRow("w", "q", 1.0, 1.0, 0.1)  # keyword-only
    with pytest.raises(ValueError, match="unknown comparison kind"):
        ComparisonRow(walker="w", quantity="q", predicted=1, measured=1, tolerance=1, kind="x")


def test_cli_errors_are_one_line():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ballwalk_sim.cli",
            "validate",
            "--walker",
            "rimless-wheel",
            "--quick",
            "--out",
            "/proc/version/sub",
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode != 0
    assert "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
