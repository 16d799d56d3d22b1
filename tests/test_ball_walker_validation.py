"""`ballwalk validate`'s ball-walker MuJoCo section (issue: real MuJoCo impacts): the paper's
walker beside the variant, the contact mode on the plan cyclic on MuJoCo's own contact step
(MUJOCO_PLAN_POINT) as the issue's confirmed 100-step row, the causes of the paper walker's
negative results, and the side-by-side table."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ballwalk_sim.analysis import ball_walker_validation as bv
from ballwalk_sim.analysis.ball_walker_contact_points import impulse_relative_errors
from ballwalk_sim.analysis.compare import MUJOCO_VS_PREDICTION, REPORTED, ComparisonRow
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import mujoco_rollout, setup_for
from ballwalk_sim.sim.result import FALL, NO_GAIT, OK, RolloutResult

LIMITS = (-0.3, 0.4)  # long-sole theta1 limits (heel 0.15 m, toe 0.20 m, r0 0.5 m)


def _setup(realizable: bool, n_min: float | None = None):
    """The fields of a Setup ``failure_cause`` reads."""
    stats = {"realizability": {"min_normal_force_sole": n_min}}
    theory = SimpleNamespace(
        cspec=SimpleNamespace(gait=SimpleNamespace(realizable=realizable)),
        p_plant=SimpleNamespace(theta1_limits=LIMITS),
        plan=SimpleNamespace(stats=stats),
    )
    options = SimpleNamespace(variant="paper", speed=0.2, step_time=0.5)
    return SimpleNamespace(theory=theory, options=options)


def test_the_mujoco_plan_point_runs_the_issue_cases_with_the_reset_off_and_on():
    """Nominal reset off first (the issue's target), then the nominal with the identified
    reset and cases (a), (b) both ways, each a valid contact-swing scenario on the MuJoCo
    plan at the point's variant, speed and T (case (b) at the point's speed, plant only)."""
    runs = bv.mujoco_plan_runs()
    assert runs[0] == (bv.CASES[0], False)
    assert {(c.name, r) for c, r in runs} == {
        (n, r) for n in ("nominal", "a", "b") for r in (False, True)
    }
    p = bv.MUJOCO_PLAN_POINT
    for case, reset in runs:
        model = bv.MUJOCO_PLAN_RESET if reset else "linear"
        sc = bv.point_scenario(p, case, reset, 100, **bv.MUJOCO_PLAN_OPTIONS, reset_model=model)
        o = BallWalkerOptions.from_scenario(sc)
        assert (o.swing, o.plan_model, o.reset, o.reset_model) == (
            "contact",
            "mujoco",
            reset,
            model,
        )
        assert (sc.variant, o.speed, o.step_time) == (p.variant, p.speed, p.step_time)
        assert sc.params == case.params and o.noise_sigma == case.noise


def test_failure_causes_name_the_missing_gait_the_sole_limit_and_a_pulling_plan():
    assert bv.failure_cause(RolloutResult("ball-walker", OK), _setup(True)) == ""
    no_gait = bv.failure_cause(RolloutResult("ball-walker", NO_GAIT), _setup(True))
    assert "exact and realizable" in no_gait and "paper walker at 0.2 rad/s" in no_gait
    written = bv.failure_cause(RolloutResult("ball-walker", NO_GAIT), _setup(False))
    assert "realizable" not in written
    toe = {"steps_completed": 0, "theta1_min": -0.1, "theta1_max": 0.81}
    off_toe = bv.failure_cause(
        RolloutResult("ball-walker", FALL, "off", summary=toe), _setup(False, -218.0)
    )
    assert off_toe.startswith("off the toe in step 0 (theta1 up to 0.810 rad, toe at 0.400)")
    assert "pull the stance foot (normal force down to -218 N)" in off_toe
    # a realizable plan never blames the plan; a heel fall names the heel
    heel = {"steps_completed": 7, "theta1_min": -0.31, "theta1_max": 0.1}
    off_heel = bv.failure_cause(
        RolloutResult("ball-walker", FALL, "off", summary=heel), _setup(True, -5.0)
    )
    assert off_heel == "off the heel in step 7 (theta1 down to -0.310 rad, heel at -0.300)"
    left = {"steps_completed": 2, "theta1_min": 0.0, "theta1_max": 0.3}
    msg = "stance foot left the cylinder at t = 1.270 s"
    lifted = bv.failure_cause(RolloutResult("ball-walker", FALL, msg, summary=left), _setup(True))
    assert lifted == f"fall in step 2: {msg}"


def _record(variant: str, case: str, label: str, speed: float) -> dict:
    run = {"status": OK, "steps_completed": 100, "mean_speed": 0.09, "steps": []}
    mj = {**run, "post_impact_error_max": 0.05, "sole_use_heel": 0.0, "sole_use_toe": 0.8}
    nl = {**run, "post_impact_error_max": 0.13}
    return {
        "label": label,
        "variant": variant,
        "case": case,
        "speed": speed,
        "step_time": 0.6 if variant != "paper" else 0.5,
        "mujoco": mj,
        "linear": {**run, "plan_x0": np.zeros(8)},
        "nonlinear": nl,
        "cause": "",
    }


def test_the_side_by_side_table_sets_the_paper_walker_beside_the_variant():
    """The paper's nominal runs and every variant run, one line each with MuJoCo, the linear
    and the nonlinear model; the paper's cases (a), (b) stay in the full table."""
    runs = [
        _record("paper", "nominal", "paper, 0.2 rad/s / nominal / kinematic / reset on", 0.2),
        _record("paper", "a", "paper, 0.2 rad/s / a / kinematic / reset on", 0.2),
        _record(
            "long-sole", "b", "long-sole, 0.09 rad/s, T 0.6 s / b / contact / MuJoCo plan", 0.09
        ),
    ]
    lines = bv.side_by_side_table(runs).strip().splitlines()
    assert len(lines) == 4
    paper, variant = lines[2], lines[3]
    assert paper.startswith("| paper | 0.2 rad/s, T 0.5 s / nominal / kinematic")
    assert variant.startswith("| variant long-sole | 0.09 rad/s, T 0.6 s / b / contact")
    assert "| ok, 100, 0.0900 | ok, 100, 0.0900 | ok, 100, 0.0900 |" in variant
    assert "| 0.05 / - / 0.13 |" in variant  # the linear walk recorded no x+
    assert all(line.count("|") == lines[0].count("|") for line in lines)


def test_a_runs_verdict_counts_its_asserted_rows_and_names_the_misses():
    def row(q, measured, tol):
        return ComparisonRow(
            walker="ball-walker",
            quantity=q,
            predicted=0.0,
            measured=measured,
            tolerance=tol,
            tolerance_kind="abs",
        )

    rows = [
        row("run A: steps survived", 0.0, 0.0),
        row("run A: post-impact max|x+ - x0*|", 2.4, 0.1),
        row("run A: theta1 max", 0.3, None),
        row("run AB: steps survived", 5.0, 0.0),
    ]
    # a table cell: no '|' in it
    assert bv.run_verdict("run A", rows) == "1 of 2 confirmed (not: post-impact max abs(x+ - x0*))"
    assert bv.run_verdict("run AB", rows) == "0 of 1 confirmed (not: steps survived)"
    assert bv.run_verdict("run B", rows) == "reported"


@pytest.fixture(scope="module")
def nominal_on_mujoco_plan():
    """The nominal reset-off run on the MuJoCo plan, 10 steps, with its rows (the committed
    warm start makes the plan take seconds; its rigid seed plan ~24 s with a cold cache)."""
    rows, records = bv.mujoco_plan_section(10, paper_map=False, runs=[(bv.CASES[0], False)])
    return rows, records


@pytest.mark.slow
def test_the_nominal_run_on_the_mujoco_plan_is_the_issues_confirmed_contact_row(
    nominal_on_mujoco_plan,
):
    """Its speed (2 % of the plan), steps (every step asked), post-impact error
    (POST_IMPACT_BOUND) and F1 against the rigid-lump collision model (IMPULSE_TOL) are
    asserted rows and confirmed (measured over 10 steps: 0.0898 rad/s of 0.09, 10 of 10,
    0.054, 0.028); every other row is reported, the predictions beside them."""
    rows, records = nominal_on_mujoco_plan
    asserted = {r.quantity.split(": ", 1)[1]: r for r in rows if r.kind == MUJOCO_VS_PREDICTION}
    assert set(asserted) == {
        "mean rolling speed",
        "steps survived",
        "post-impact state error max|x+ - x0*|",
        "MuJoCo impact impulse F1 vs collision model rigid-lump (median rel. error)",
    }
    for row in asserted.values():
        assert row.passed, (row.quantity, row.measured)
    assert asserted["mean rolling speed"].tolerance == 0.02
    assert asserted["steps survived"].predicted == 10.0
    names = {q.quantity for q in asserted.values()}
    assert all(r.kind == REPORTED for r in rows if r.quantity not in names)
    models = {r.source.split(",")[0] for r in rows if " vs the " in r.quantity}
    assert models == {"linear model", "rigid nonlinear model"}
    (rec,) = records
    assert rec["plan_model"] == "mujoco" and rec["reset_model"] == "off"
    assert rec["nonlinear"]["steps_completed"] == 10


@pytest.mark.slow
def test_with_the_reset_off_the_collision_model_does_not_steer_the_contact_walk():
    """The same setup walked with only the records' collision model switched to the paper's
    map repeats MuJoCo's impacts bit for bit, while the model's F1 changes (the paper's map
    gives the swing leg's lump share the swing leg's rate: measured 0.62 off MuJoCo's,
    rigid-lump 0.028)."""
    sc = bv.point_scenario(bv.MUJOCO_PLAN_POINT, bv.CASES[0], False, 5, **bv.MUJOCO_PLAN_OPTIONS)
    setup = setup_for(sc)
    lump = mujoco_rollout(setup).to_json()["steps"]
    paper = bv.paper_map_run(setup, 5).to_json()["steps"]
    assert len(lump) == len(paper) == 5
    for a, b in zip(lump, paper):
        np.testing.assert_array_equal(a["impulses"]["F1"], b["impulses"]["F1"])
        assert not np.allclose(a["impulses_model"]["F1"], b["impulses_model"]["F1"])
    assert np.median(impulse_relative_errors(lump)) <= bv.IMPULSE_TOL
    assert np.median(impulse_relative_errors(paper)) > bv.IMPULSE_TOL
