"""Committed warm starts of the nonlinear plan (theory/ball_walker/plan_starts): found only for
exactly the inputs they were made for; a damaged file is ignored, never half-read."""

from __future__ import annotations

import dataclasses

import numpy as np

from ballwalk_sim.theory.ball_walker.params import load_params
from ballwalk_sim.theory.ball_walker.plan_starts import PlanInputs, find_start, write_start
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

X0 = np.array([-0.2, -0.25, 0.6, -0.01, 0.25, 1.6, -2.2, 0.14])


def _inputs(p=None, spec=None, speed=0.2, margin=0.03):
    p = p or load_params()
    spec = spec or load_controller_spec()
    return PlanInputs.of(p, spec, speed, 0.5, True, "sole", 6.0, margin)


def test_a_start_is_found_for_its_inputs_only(tmp_path):
    write_start(tmp_path / "a.json", "a", _inputs(), X0, {"E": 1e-20})
    np.testing.assert_array_equal(find_start(_inputs(), tmp_path), X0)
    assert find_start(_inputs(speed=0.21), tmp_path) is None
    assert find_start(_inputs(margin=0.02), tmp_path) is None
    longer = dataclasses.replace(load_params(), l_toe=0.2)
    assert find_start(_inputs(p=longer), tmp_path) is None
    spec = load_controller_spec(overrides={"gait.normal_force_min": 50.0})
    assert find_start(_inputs(spec=spec), tmp_path) is None


def test_a_damaged_start_file_is_ignored(tmp_path):
    (tmp_path / "bad.json").write_text('{"inputs": {"speed": 0.2}, "x0": [1, 2]}')
    (tmp_path / "worse.json").write_text("not json")
    assert find_start(_inputs(), tmp_path) is None
