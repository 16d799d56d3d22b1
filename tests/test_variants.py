"""Named model variants (models/variants/*.toml): the nominal model of plant and controller,
--param on top for the plant only, one-line errors, and every result naming its variant."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from ballwalk_sim.cli import main
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import load_plant
from ballwalk_sim.report import validate_all
from ballwalk_sim.sim.ball_walker_setup import nominal_params, plant_for
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.params import MODEL, PARAMETERS, BallWalkerParams
from ballwalk_sim.variants import PAPER, known_variants, load_variant

LONG = "long-sole"


def test_long_sole_is_stated_once_as_data():
    v = load_variant(LONG)
    assert v.walker == "ball-walker" and v.model == MODEL
    assert v.params == {"l_heel": 0.15, "l_toe": 0.20}
    assert known_variants() == [PAPER, LONG, "long-sole-light-foot"]
    assert load_variant(PAPER).params == {}


def test_variant_values_reach_the_compiled_sole():
    """The MJCF's sole box (half length, centre) follows the variant: heel 0.15 m behind and toe
    0.20 m ahead of the ankle, so eq. (31)'s theta1 limits are -0.3 and 0.4 rad (r0 = 0.5 m)."""
    plant = load_plant(MODEL, PARAMETERS, None, LONG)
    for sole in ("sole_a", "sole_b"):
        g = plant.model.geom(sole)
        assert g.size[0] == pytest.approx(0.175, abs=1e-12)  # (0.15 + 0.20) / 2
        assert g.pos[0] == pytest.approx(0.025, abs=1e-12)  # (0.20 - 0.15) / 2
    p = BallWalkerParams.from_model(plant.model)
    assert p.theta1_limits == pytest.approx((-0.3, 0.4), abs=1e-12)
    paper = BallWalkerParams.from_model(load_plant(MODEL, PARAMETERS).model)
    assert (paper.l_heel, paper.l_toe) == pytest.approx((0.10, 0.15), abs=1e-12)
    # nothing else moves
    assert {k: v for k, v in vars(p).items() if k not in ("l_heel", "l_toe")} == {
        k: v for k, v in vars(paper).items() if k not in ("l_heel", "l_toe")
    }


def test_variant_is_the_nominal_model_and_param_perturbs_the_plant_only():
    sc = Scenario("ball-walker", params={"l_toe": 0.25, "m2": 70.0}, variant=LONG)
    plant = plant_for(sc)
    nominal = nominal_params(sc)
    p_plant = BallWalkerParams.from_model(plant.model)
    assert (nominal.l_heel, nominal.l_toe, nominal.m2) == pytest.approx((0.15, 0.20, 61.0))
    assert (p_plant.l_heel, p_plant.l_toe, p_plant.m2) == pytest.approx((0.15, 0.25, 70.0))
    assert plant.overrides == {"l_toe": 0.25, "m2": 70.0} and plant.variant == LONG


def test_bad_variants_are_one_line_errors():
    known = r"\(known: paper, long-sole, long-sole-light-foot\)"
    with pytest.raises(BallwalkError, match=r"unknown variant .short. " + known):
        Scenario("ball-walker", variant="short")
    with pytest.raises(BallwalkError, match="ball-walker variant, not one of rimless-wheel"):
        Scenario("rimless-wheel", variant=LONG)
    with pytest.raises(BallwalkError, match=r"modifies ball_walker\.xml"):
        load_plant("rimless_wheel_torso.xml", PARAMETERS, None, LONG)
    with pytest.raises(BallwalkError, match="is a ball-walker variant; ball-walker is not"):
        validate_all("unused", only=["rimless-wheel"], variant=LONG)


def test_scenario_keys_without_a_variant_are_unchanged():
    """The default variant stays out of the key: the key written before variants existed
    (measured at commit 84f761a) still names the same scenario; a variant changes it."""
    assert Scenario("ball-walker").key() == "11a3ce94fabbb85c"
    assert Scenario("ball-walker", variant=LONG).key() != Scenario("ball-walker").key()
    back = Scenario.from_dict(Scenario("ball-walker", variant=LONG).to_dict())
    assert back.variant == LONG


def test_plan_json_names_its_variant():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(["plan", "ball-walker", "--variant", LONG, "--starts", "2", "--json"])
    plan = json.loads(out.getvalue())
    assert plan["variant"] == LONG


def test_swing_servo_gains_come_from_the_nominal_model_not_the_plant():
    """A plant-only foot-mass error (``params``) leaves the controller's swing servo gains at
    the nominal model's: Kp = I w^2 with I = m1 L0^2 + I1 at the hip, m1 on the slide."""
    from ballwalk_sim.sim.ball_walker import BallWalkerRun
    from ballwalk_sim.sim.ball_walker_setup import setup_for

    runs = []
    for params in ({}, {"m1": 2.0}):
        s = setup_for(Scenario("ball-walker", steps=1, params=params))
        assert BallWalkerParams.from_model(s.plant.model).m1 == pytest.approx(params.get("m1", 4.0))
        runs.append(BallWalkerRun(s.plant, s.theory, s.options))
    assert np.array_equal(runs[0].servo.gains, runs[1].servo.gains)
    assert runs[1].servo.inertia[1] == pytest.approx(runs[1].th.p_nom.m1)
