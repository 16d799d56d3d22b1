"""The ball walker's plan cyclic on the nominal MuJoCo contact step (``--plan-model mujoco``;
issue: real MuJoCo impacts): the contact swing (servoed real swing foot, MuJoCo's own impact,
the reset off) walks it 100 steps at its speed, its post-impact states stay near its x0, and
MuJoCo's F1 impulse is compared with the collision model on the measured pre-impact state.

The operating point: long-sole variant, T 0.6 s, 0.09 rad/s (a committed warm start, so the
plan takes seconds; the continuation from the rigid plan takes ~1 min)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_contact_points import impulse_relative_errors
from ballwalk_sim.analysis.ball_walker_validation import IMPULSE_TOL, POST_IMPACT_BOUND
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim import ball_walker_mujoco_plan as mp
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import mujoco_plan, nominal_params, run_mujoco, setup_for
from ballwalk_sim.sim.scenario import Scenario

VARIANT, SPEED, STEP_TIME = "long-sole", 0.09, 0.6
SPEED_TOL = 0.02  # the issue's: mean rolling speed within 2 % of the plan
STARTS = 30  # random starts of the rigid seed plan (the committed start decides the plan)


def _scenario(steps: int = 1, **options) -> Scenario:
    opts = {
        "swing": "contact",
        "plan_model": "mujoco",
        "reset": False,
        "speed": SPEED,
        "step_time": STEP_TIME,
        "starts": STARTS,
        **options,
    }
    return Scenario("ball-walker", steps=steps, variant=VARIANT, options=opts)


@pytest.mark.parametrize(
    "options, needle",
    [
        ({"swing": "kinematic"}, "--swing contact"),
        ({"bounded": False}, "bounded"),
        ({"swing_mass": "lumped"}, "--swing-mass"),
        ({"swing_compensation": "actuated"}, "--swing-compensation"),
        ({"model": "x.xml"}, "--model"),
    ],
)
def test_options_a_mujoco_plan_cannot_take_are_one_line_errors(options, needle):
    with pytest.raises(BallwalkError, match=needle) as exc:
        BallWalkerOptions.from_scenario(_scenario(**options))
    assert "\n" not in str(exc.value)


def test_the_committed_start_is_found_only_for_its_exact_inputs():
    p = nominal_params(Scenario("ball-walker", variant=VARIANT))
    assert mp.find_start(mp.start_inputs(VARIANT, p, SPEED, STEP_TIME)) is not None
    assert mp.find_start(mp.start_inputs(VARIANT, p, SPEED + 1e-3, STEP_TIME)) is None
    assert mp.find_start(mp.start_inputs("paper", p, SPEED, STEP_TIME)) is None


@pytest.fixture(scope="module")
def plan():
    return mujoco_plan(VARIANT, SPEED, STEP_TIME, starts=STARTS)


@pytest.mark.slow
def test_the_mujoco_plan_is_cyclic_on_the_contact_walk_and_realizable(plan):
    """The walk's cycle repeats x0 within FIX_TOL at the plan's speed; MuJoCo's stance normal
    force stays above the plans' realizability margin, the friction within its use limit and
    theta1 inside both sole limits (measured: 185 N, 0.38 / 0.04, margin 0.073 rad)."""
    x0, qc, rep = plan
    spec = setup_for(_scenario()).theory.cspec
    assert rep["plan_model"] == "mujoco" and rep["variant"] == VARIANT
    assert rep["cycle_residual_max"] <= mp.FIX_TOL
    assert abs(rep["walk_speed"] / SPEED - 1) <= mp.SPEED_TOL
    assert np.allclose(rep["x0"], x0) and np.allclose(rep["qc_minus"], qc)
    assert mp.within_bounds(qc, spec)
    assert rep["stance_normal_force_min"] >= spec.gait.normal_force_min
    assert rep["friction_ratio_sole_max"] <= spec.gait.friction_use
    assert rep["friction_ratio_floor_max"] <= spec.gait.friction_use
    assert rep["sole_margin_achieved"] > 0
    assert rep["realizable"]
    # the rigid models do not repeat this x0: what separates MuJoCo from each prediction
    assert rep["nonlinear_model"]["residual_max"] > 10 * rep["cycle_residual_max"]
    assert rep["linear_model"]["residual_max"] > 10 * rep["cycle_residual_max"]


@pytest.mark.slow
def test_param_perturbs_the_plant_only_not_the_mujoco_plan(plan):
    x0, qc, _ = plan
    th = setup_for(dataclasses.replace(_scenario(), params={"m2": 70.0})).theory
    assert np.array_equal(th.x0, x0) and np.array_equal(th.qc_minus, qc)
    assert th.p_plant.m2 == 70.0 and th.p_nom.m2 != 70.0


@pytest.fixture(scope="module")
def walk_rigid_lump(plan):
    """100 contact steps of the plan, reset off, impacts compared with the rigid-lump map."""
    return run_mujoco(_scenario(100, impact_model="rigid-lump"))


@pytest.mark.slow
def test_the_contact_mode_walks_the_mujoco_plan_at_its_speed(walk_rigid_lump):
    """The issue's targets at this plan (measured: 100 steps, 0.998 of the plan's speed,
    post-impact max |x+ - x0| 0.054, F1 0.028 off the rigid-lump collision model)."""
    r = walk_rigid_lump
    s = r.summary
    assert r.status == "ok" and len(r.steps) == 100, r.message
    assert s["plan_model"] == "mujoco" and s["variant"] == VARIANT
    assert abs(s["mean_speed"] / SPEED - 1) <= SPEED_TOL
    assert s["post_impact_error_max"] <= POST_IMPACT_BOUND
    rel = impulse_relative_errors(r.to_json()["steps"])
    assert rel.size == 100 and np.median(rel) <= IMPULSE_TOL


@pytest.mark.slow
def test_the_plan_continued_to_0_0925_walks_100_steps_within_2_percent():
    """The fastest committed T 0.6 s plan: 0.0925 rad/s, continued from the 0.09 plan's start
    (scripts/make_mujoco_plan_start.py --from-speed 0.09; measured: cycle 6.2e-5, normal force
    >= 159 N, sole margin 0.060 rad; 100 steps at 0.0922 rad/s, 0.997 of the plan, x+ max 0.083).
    Beyond it the continuation stalls (the walk residual jumps, test_ball_walker_rejoin_jump.py)
    and the plan reached at 0.0965 from the linear plan at 0.1 unloads the stance foot (0 N) and
    falls in step 9."""
    speed = 0.0925
    _, _, rep = mujoco_plan(VARIANT, speed, STEP_TIME, starts=STARTS)
    assert rep["start"] == "committed warm start" and rep["realizable"]
    assert rep["cycle_residual_max"] <= mp.FIX_TOL
    r = run_mujoco(_scenario(100, impact_model="rigid-lump", speed=speed))
    s = r.summary
    assert r.status == "ok" and len(r.steps) == 100, r.message
    assert abs(s["mean_speed"] / speed - 1) <= SPEED_TOL
    assert s["post_impact_error_max"] <= POST_IMPACT_BOUND


@pytest.mark.slow
def test_a_lighter_foot_walks_its_mujoco_plan_faster_than_the_long_sole():
    """The long-sole-light-foot variant (m1 1 kg, I1 0.0125 kg m^2 on both feet; long-sole: 4 kg,
    0.05): its plan at 0.098 rad/s, T 0.6 s (committed start: make_mujoco_plan_start.py
    --seed-speed 0.1; measured: cycle 4.7e-7, normal force >= 145 N, sole margin 0.156 rad),
    above the long-sole's fastest 0.0925, walks 100 steps at 0.0980 rad/s (1.000 of the plan),
    x+ max 0.0060. Beyond it: the plan continued to 0.1005 falls in step 35 (x+ drifts to 0.84)."""
    variant, speed = "long-sole-light-foot", 0.098
    _, _, rep = mujoco_plan(variant, speed, STEP_TIME, starts=STARTS)
    assert rep["start"] == "committed warm start" and rep["realizable"]
    assert rep["cycle_residual_max"] <= mp.FIX_TOL
    scenario = _scenario(100, impact_model="rigid-lump", speed=speed).with_(variant=variant)
    r = run_mujoco(scenario)
    s = r.summary
    assert r.status == "ok" and len(r.steps) == 100, r.message
    assert s["variant"] == variant
    assert abs(s["mean_speed"] / speed - 1) <= SPEED_TOL
    assert s["post_impact_error_max"] <= POST_IMPACT_BOUND


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured 0.62 median relative F1 error against the paper's collision map (17b) on "
    "the measured pre-impact state (0.028 against rigid-lump): (17b) turns the swing leg's "
    "lump share with the swing leg before the impact, MuJoCo's lump is rigid with the stance "
    "leg (analysis.ball_walker_impact)",
)
def test_mujocos_impulse_matches_the_paper_collision_map(plan):
    r = run_mujoco(_scenario(10, impact_model="paper"))
    assert r.status == "ok"
    assert np.median(impulse_relative_errors(r.to_json()["steps"])) <= IMPULSE_TOL


@pytest.mark.slow
def test_plan_cli_prints_the_mujoco_plans_report(plan, capsys):
    """`ballwalk plan ball-walker --plan-model mujoco --json`: the report in the plan JSON."""
    import json

    from ballwalk_sim.cli import main

    argv = ["plan", "ball-walker", "--plan-model", "mujoco", "--variant", VARIANT]
    argv += ["--speed", str(SPEED), "--step-time", str(STEP_TIME), "--starts", str(STARTS)]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["plan_model"] == "mujoco" and out["variant"] == VARIANT
    assert np.allclose(out["best"]["x0"], plan[0])
    assert out["cycle_residual_max"] <= mp.FIX_TOL and out["realizable"] is True
    assert main([*argv, "--unbounded"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--plan-model mujoco" in err and "\n" not in err


@pytest.mark.slow
def test_rollout_linear_walks_the_linear_model_from_the_mujoco_plan(plan):
    """`rollout --linear --plan-model mujoco` is the linear model's prediction of the MuJoCo
    plan: its first step starts at the plan's x0 (it used to drop --plan-model and silently
    walk the linear plan instead)."""
    from ballwalk_sim.cli import build_parser
    from ballwalk_sim.walkers.ball_walker import rollout_scenario, run_scenario

    argv = ["rollout", "ball-walker", "--linear", "--plan-model", "mujoco", "--steps", "2"]
    argv += ["--variant", VARIANT, "--speed", str(SPEED), "--step-time", str(STEP_TIME)]
    argv += ["--starts", str(STARTS)]
    sc = rollout_scenario(build_parser().parse_args(argv))
    assert sc.options["plan_model"] == "mujoco" and sc.options["linear"] is True
    r = run_scenario(sc)
    assert r.status == "ok" and np.allclose(r.steps[0].x0, plan[0], atol=1e-12)
