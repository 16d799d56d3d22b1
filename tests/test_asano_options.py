"""The Asano walkers' typed run options: one parse of Scenario.options, the same names and
types that scenario_check enforces."""

from __future__ import annotations

import dataclasses

import pytest

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.scenario_check import check_scenario
from ballwalk_sim.sim.asano_options import OPTION_TYPES, AsanoOptions
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.walkers import rimless_wheel, semicircular_biped


def test_declared_option_types_are_the_dataclass_fields():
    assert list(OPTION_TYPES) == [f.name for f in dataclasses.fields(AsanoOptions)]
    assert OPTION_TYPES == {"tset": float, "passive": bool, "model": str}
    assert rimless_wheel.OPTIONS is OPTION_TYPES
    assert semicircular_biped.OPTIONS is OPTION_TYPES


def test_parse_of_scenario_options():
    opts = AsanoOptions.of(Scenario("biped", options={"tset": 1, "passive": True}))
    assert opts == AsanoOptions(tset=1.0, passive=True, model=None)
    assert isinstance(opts.tset, float)
    assert AsanoOptions.of(Scenario("rimless-wheel")) == AsanoOptions()


@pytest.mark.parametrize("walker", ["rimless-wheel", "biped"])
def test_a_wrongly_typed_option_is_refused_before_a_run(walker):
    with pytest.raises(BallwalkError, match="option passive must be true or false"):
        check_scenario(Scenario(walker, options={"passive": "yes"}))
