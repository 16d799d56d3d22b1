"""The MuJoCo ball walker against the linear model: the validation cases (nominal, (a), (b)),
their comparison rows and table, and the `ballwalk validate` section that runs them.

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball", Section VI: case (a) plant m2 = 70 kg, I2 = 15 kg m^2, ankle-torque noise
0.2 N m; case (b) 0.4 rad/s, m2 = 80, I2 = 20, noise 0.5. Every MuJoCo run is set beside the
linear model's walk of the same plan, plant, noise and seed.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ballwalk_sim.analysis.ball_walker_contact_points import (
    impulse_relative_errors,
    nonlinear_prediction,
)
from ballwalk_sim.analysis.ball_walker_model_check import (
    SINGLE_STEP_X0,
    linear_model_from_mujoco,
    single_step_comparison,
)
from ballwalk_sim.analysis.compare import ComparisonRow
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.formatting import cell
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.plots.ball_walker_mujoco import plot_runs
from ballwalk_sim.sim.ball_walker import WALKER
from ballwalk_sim.sim.ball_walker_setup import (
    Setup,
    mujoco_rollout,
    plant_for,
    run_linear,
    setup_for,
)
from ballwalk_sim.sim.result import NO_GAIT, OK, RolloutResult
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.variants import PAPER


@dataclass(frozen=True)
class Case:
    """A validation case: plan speed, plant-only model error, ankle-torque noise."""

    name: str
    speed: float
    params: dict[str, float]
    noise: float


CASES = (
    Case("nominal", 0.2, {}, 0.0),
    Case("a", 0.2, {"m2": 70.0, "I2": 15.0}, 0.2),
    Case("b", 0.4, {"m2": 80.0, "I2": 20.0}, 0.5),
)


@dataclass(frozen=True)
class OperatingPoint:
    """Where the contact swing mode is walked besides the paper's 0.2 rad/s: model variant,
    plan speed (rad/s), step time T (s) and the plan's random starts (as its sweep)."""

    variant: str
    speed: float
    step_time: float
    starts: int = 30

    @property
    def label(self) -> str:
        return f"{self.variant}, {self.speed:g} rad/s, T {self.step_time:g} s"


# The contact mode's operating point (scripts/sweeps/ball_walker_contact_speed.toml: 36 points,
# variant x T 0.4/0.5/0.6 s x 0.01-0.2 rad/s, 100 steps, reset on): of the 100-step walks the
# closest to the plan's speed (measured 0.0626 rad/s, 0.63 of the plan; no point within 2 %)
CONTACT_POINT = OperatingPoint("long-sole", 0.1, 0.6)
POST_IMPACT_BOUND = 0.1  # max |x+ - x0*| over the run (rad, m, rad/s, m/s), the issue's bound
IMPULSE_TOL = 0.2  # median relative error of MuJoCo's F1 against the collision model on x-
# steps of the rigid nonlinear model's walk beside a MuJoCo run in validate (the compiled
# single-support kernel: measured 2-6 ms a step with the touchdown and impact, load ~1.5)
NONLINEAR_STEPS = 100

# The contact mode on its own plan: gait (33) made cyclic on the nominal MuJoCo contact step
# (``plan_model`` "mujoco", sim.ball_walker_mujoco_plan: servoed real swing foot, MuJoCo's own
# impact, the reset off while planning). Speed: 0.09 rad/s at T 0.6 s, whose plan's 100-step
# contact walk (reset off) is within 2 % of the plan (measured 0.998), the committed warm start of
# sim/mujoco_plan_starts.json; the highest such speed is 0.0925 (0.997; the continuation stalls
# there, and the plan at 0.0965 falls: README "The plan cyclic on MuJoCo's contact step")
MUJOCO_PLAN_POINT = OperatingPoint("long-sole", 0.09, 0.6)
# its runs' options: the plan, and the collision model MuJoCo's impulses are asserted against
# (rigid-lump: the lump rigid with the stance leg, as in MuJoCo; the paper's map is reported)
MUJOCO_PLAN_OPTIONS = {"plan_model": "mujoco", "impact_model": "rigid-lump"}
# the reset beside "off" on that plan: Section V's step-to-step fallback on the identified
# MuJoCo step (sim.ball_walker_mujoco_reset; the README's "MuJoCo-identified reset": of the
# resets measured there the one that holds the nominal gait and cases (a), (b) 100 steps)
MUJOCO_PLAN_RESET = "mujoco-deadbeat"
PAPER_MAP_STEPS = 20  # steps of the same walk with impact_model "paper" (its F1, reported)


def case_scenario(
    case: Case,
    swing: str,
    reset: bool,
    steps: int,
    seed: int = 0,
    variant: str = PAPER,
    **options: Any,
) -> Scenario:
    """The Scenario of one validation run (bounded plan, T = 0.5 s unless ``step_time`` is
    among ``options``, the case's speed unless ``speed`` is) on the model ``variant``."""
    opts = {
        "speed": case.speed,
        "step_time": 0.5,
        "reset": reset,
        "bounded": True,
        "swing": swing,
        **options,
    }
    return Scenario(
        WALKER,
        steps=steps,
        seed=seed,
        params=dict(case.params),
        noise_sigma=case.noise,
        options=opts,
        variant=variant,
    )


def failure_cause(mj: RolloutResult, setup: Setup) -> str:
    """Why a MuJoCo run did not walk (empty when it did): a run without a gait names what the
    plan lacked; a fall names the step and the sole limit its theta1 passed (toe l_t / r0, heel
    -l_h / r0: the foot rolled off it), and a plan made without the realizability constraints
    whose stance sole would have to pull (normal force < 0 along the planned linear step, the
    rigid model's constraint force) says so."""
    s, o = mj.summary, setup.options
    realizable = bool(setup.theory.cspec.gait.realizable)
    if mj.status == NO_GAIT:
        need = (
            " and realizable (stance and floor normal force above the margin, friction inside "
            "its cone)"
            if realizable
            else ""
        )
        return (
            f"no bounded gait (33) both exact{need} on the {o.variant} walker at "
            f"{o.speed:g} rad/s, T {o.step_time:g} s"
        )
    if mj.status == OK:
        return ""
    lo, hi = setup.theory.p_plant.theta1_limits
    t1min, t1max = s.get("theta1_min"), s.get("theta1_max")
    where = f"in step {s.get('steps_completed', 0)}"
    if t1max is not None and t1max > hi:
        out = f"off the toe {where} (theta1 up to {t1max:.3f} rad, toe at {hi:.3f})"
    elif t1min is not None and t1min < lo:
        out = f"off the heel {where} (theta1 down to {t1min:.3f} rad, heel at {lo:.3f})"
    else:
        out = f"{mj.status} {where}" + (f": {mj.message}" if mj.message else "")
    plan = setup.theory.plan
    real = (plan.stats or {}).get("realizability") if plan is not None else None
    n_min = (real or {}).get("min_normal_force_sole")
    if not realizable and n_min is not None and n_min < 0:
        out += (
            f"; the plan is not realizable: along its linear step the cylinder would have to "
            f"pull the stance foot (normal force down to {n_min:.0f} N)"
        )
    return out


def _rows_for(
    label: str,
    case: Case,
    swing: str,
    mj: RolloutResult,
    lin: RolloutResult,
    post_impact_tol: float | None = None,
    asserted: bool | None = None,
    cause: str = "",
) -> list[ComparisonRow]:
    """Speed, steps survived, post-impact error (asserted within ``post_impact_tol`` when
    given) and theta1 range of one MuJoCo run beside the linear model's walk of the same
    scenario. ``asserted``: None, the speed and steps asserted as below; True, the run is the
    issue's contact-mode target (mean speed within 2 % of the plan and every step asked walked,
    whatever the reset); False, both reported. ``cause``: why it did not walk (notes)."""
    ms, ls = mj.summary, lin.summary
    nominal = case.name == "nominal"
    issue_target = bool(asserted)
    # asserted targets (issue): kinematic nominal 1 %, contact nominal 2 %; the rest reported
    target = issue_target or (
        asserted is None
        and nominal
        and (bool(ms.get("speed_correction")) if swing == "kinematic" else bool(ms.get("reset")))
    )
    speed_tol = (0.01 if swing == "kinematic" else 0.02) if target else None
    src = f"linear model, same plan/seed ({lin.status})"
    note = f"MuJoCo status {mj.status}" + (f": {mj.message}" if mj.message else "")
    if cause:
        note += f"; cause: {cause}"
    steps_asked = float(ms.get("steps_requested") or 0)
    w = WALKER
    rows = [
        ComparisonRow(
            walker=w,
            quantity=f"{label}: mean rolling speed",
            predicted=case.speed if nominal else ls.get("mean_speed"),
            measured=ms.get("mean_speed"),
            tolerance=speed_tol,
            tolerance_kind="rel",
            unit="rad/s",
            source="plan" if nominal else src,
            note=note,
        ),
        ComparisonRow(
            walker=w,
            quantity=f"{label}: steps survived",
            predicted=steps_asked if issue_target else float(ls.get("steps_completed", 0)),
            measured=float(ms.get("steps_completed", 0)),
            # asserted for the nominal case, unless there is no gait to walk (then neither
            # MuJoCo nor the linear model took a step: nothing was checked)
            tolerance=0.0 if nominal and mj.status != NO_GAIT and asserted is not False else None,
            tolerance_kind="abs",
            unit="steps",
            source="steps asked, no fall (the issue)" if issue_target else src,
            note=note,
        ),
        ComparisonRow(
            walker=w,
            quantity=f"{label}: post-impact state error max|x+ - x0*|",
            predicted=0.0,
            measured=ms.get("post_impact_error_max"),
            tolerance=post_impact_tol,
            tolerance_kind="abs",
            unit="rad, rad/s",
            source="plan x0",
            note="max over steps and components",
        ),
    ]
    for end, note in (("min", "sole heel at -l_h/r0"), ("max", "sole toe at l_t/r0")):
        rows.append(
            ComparisonRow(
                walker=w,
                quantity=f"{label}: theta1 {end}",
                predicted=ls.get(f"theta1_{end}"),
                measured=ms.get(f"theta1_{end}"),
                tolerance=None,
                tolerance_kind="abs",
                unit="rad",
                source=src,
                note=note,
            )
        )
    return rows


def comparison_table(runs: list[dict[str, Any]]) -> str:
    """Markdown table of the validation runs: linear prediction beside MuJoCo."""
    head = (
        "| run | linear: status, steps, speed (rad/s), theta1 range | nonlinear: status, "
        "steps, speed (rad/s) | MuJoCo: status, steps, "
        "speed (rad/s), theta1 range | post-impact max err | sole used (heel, toe) | "
        "friction use (floor, sole) | MuJoCo failure |\n|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in runs:
        m, lin, nl = r["mujoco"], r["linear"], r.get("nonlinear")
        nl_cell = (
            f"{nl['status']}, {nl['steps_completed']}, {cell(nl['mean_speed'], '.5f')}"
            if nl
            else "-"
        )
        lines.append(
            f"| {r['label']} | {lin['status']}, {lin.get('steps_completed')}, "
            f"{cell(lin.get('mean_speed'), '.5f')}, [{cell(lin.get('theta1_min'), '.3f')}, "
            f"{cell(lin.get('theta1_max'), '.3f')}] | {nl_cell} | "
            f"{m['status']}, {m.get('steps_completed')}, "
            f"{cell(m.get('mean_speed'), '.5f')}, [{cell(m.get('theta1_min'), '.3f')}, "
            f"{cell(m.get('theta1_max'), '.3f')}] | "
            f"{cell(m.get('post_impact_error_max'), '.3g')} | "
            f"{cell(m.get('sole_use_heel'), '.2f')}, {cell(m.get('sole_use_toe'), '.2f')} | "
            f"{cell(m.get('friction_use_floor_max'), '.2f')}, "
            f"{cell(m.get('friction_use_sole_max'), '.2f')} | {m.get('message', '')} |"
        )
    return head + "\n".join(lines) + "\n"


def validation_runs(quick: bool) -> list[tuple[Case, str, bool, dict[str, Any]]]:
    """(case, swing, reset, extra options) of the MuJoCo validation.

    The kinematic swing walks the paper-literal (unbounded) plan, whose impact it applies from
    the collision model, and the bounded plan; the contact swing needs the bounded plan. Plans
    are realizable (single-support contact forces, the MuJoCo default) except the rows labelled
    "(33) as written": the bounded plan without those constraints, which shows where the
    paper's walker fails (on its sole no realizable bounded gait exists).
    quick: the nominal kinematic run (paper-literal plan, speed-corrected reset) and the
    nominal contact run, both on the default 100-start plans (measured: the best optimum of a
    16-start plan is a different exact gait, which MuJoCo walks for 3 steps only).
    """
    if quick:
        return [
            (
                CASES[0],
                "kinematic",
                True,
                {"bounded": False, "speed_correction": True},
            ),
            (CASES[0], "contact", True, {}),
        ]
    out = []
    written = {"realizable": False}  # the bounded plan of (33) as written (the finding)
    for case in CASES:
        out.append((case, "kinematic", True, {"bounded": False, "speed_correction": True}))
        for reset in (True, False):
            out.append((case, "kinematic", reset, {"bounded": False}))
        out.append((case, "kinematic", True, written))
        out.append((case, "contact", True, {}))
        for reset in (True, False):
            out.append((case, "contact", reset, written))
    return out


def point_case(case: Case, point: OperatingPoint) -> Case:
    """``case`` (its model error and noise) at the operating point's plan speed."""
    return Case(case.name, point.speed, dict(case.params), case.noise)


def point_scenario(
    point: OperatingPoint, case: Case, reset: bool, steps: int, seed: int = 0, **options: Any
) -> Scenario:
    """The contact-mode Scenario of ``case`` at ``point`` (its variant, speed, T, starts),
    with further scenario ``options`` (e.g. impact_model, reset_model, swing_mass)."""
    return case_scenario(
        point_case(case, point),
        "contact",
        reset,
        steps,
        seed,
        point.variant,
        step_time=point.step_time,
        starts=point.starts,
        **options,
    )


def run_with_predictions(
    sc: Scenario, nonlinear_steps: int = 0
) -> tuple[RolloutResult, RolloutResult, dict[str, Any] | None]:
    """The MuJoCo run of ``sc``, the linear model's walk of the same setup (plan, plant,
    noise, seed, reset) and, for ``nonlinear_steps`` > 0, the rigid nonlinear model's walk
    of its first ``nonlinear_steps`` steps (no noise; None without a gait)."""
    return setup_with_predictions(setup_for(sc), nonlinear_steps)


def setup_with_predictions(
    setup: Setup, nonlinear_steps: int = 0
) -> tuple[RolloutResult, RolloutResult, dict[str, Any] | None]:
    """``run_with_predictions`` of a built setup."""
    mj, lin = mujoco_rollout(setup), run_linear(setup)
    nl = None
    if nonlinear_steps > 0 and setup.theory.x0 is not None:
        nl = nonlinear_prediction(setup, nonlinear_steps)
    return mj, lin, nl


def _error_row(label: str, exc: Exception) -> ComparisonRow:
    return ComparisonRow(
        walker=WALKER,
        quantity=f"{label}: run",
        predicted=None,
        measured=None,
        tolerance=None,
        note=str(exc),
    )


def _run_record(
    label: str,
    variant: str,
    case: Case,
    swing: str,
    reset: bool,
    extra: dict[str, Any],
    mj: RolloutResult,
    lin: RolloutResult,
    nl: dict[str, Any] | None = None,
    cause: str = "",
) -> dict[str, Any]:
    return {
        "label": label,
        "variant": variant,
        "case": case.name,
        "speed": case.speed,
        "swing": swing,
        "reset": reset,
        **extra,
        "mujoco": mj.to_json(),
        "linear": lin.to_json(),
        "nonlinear": nl,
        "cause": cause,
    }


def linear_post_impact_max(lin: dict[str, Any]) -> float | None:
    """The linear walk's (JSON) post-impact error max |x+ - x0| to the plan's x0 over its
    impacts."""
    x0 = lin.get("plan_x0")
    xs = [s["x_plus"] for s in lin.get("steps", []) if s.get("x_plus") is not None]
    if x0 is None or not xs:
        return None
    return float(max(np.max(np.abs(np.asarray(x) - np.asarray(x0))) for x in xs))


def impulse_row(
    label: str, mj: RolloutResult, impact_model: str, tolerance: float | None, note: str = ""
) -> ComparisonRow:
    """MuJoCo's F1 impulse against the collision model ``impact_model`` applied to the
    measured pre-impact state and swing velocity (median relative error over the impacts)."""
    rel = impulse_relative_errors(mj.to_json()["steps"])
    return ComparisonRow(
        walker=WALKER,
        quantity=f"{label}: MuJoCo impact impulse F1 vs collision model {impact_model} "
        "(median rel. error)",
        predicted=0.0,
        measured=float(np.median(rel)) if rel.size else None,
        tolerance=tolerance,
        tolerance_kind="abs",
        unit="-",
        source=f"collision model (17)-(29), impact_model {impact_model}, on the measured "
        "pre-impact state x-, qc-",
        note=f"{rel.size} impacts; F1 = swing foot-cylinder impulse"
        + (f"; {note}" if note else ""),
    )


def prediction_rows(
    label: str,
    mj: RolloutResult,
    lin: RolloutResult,
    nl: dict[str, Any] | None,
    with_linear_speed: bool = True,
) -> list[ComparisonRow]:
    """MuJoCo's mean speed, steps survived and post-impact error beside the linear model's and
    the rigid nonlinear model's walk of the same setup (reported). ``with_linear_speed``: also
    the speed against the linear walk (off where the speed row already compares with it)."""
    ms = mj.summary
    preds = [("linear model", lin.status, lin.summary, linear_post_impact_max(lin.to_json()))]
    if nl is not None:
        preds.append(("rigid nonlinear model", nl["status"], nl, nl.get("post_impact_error_max")))
    rows = []
    for model, status, ps, post in preds:
        src = f"{model}, same plan, plant and reset ({status}, {ps.get('steps_completed')} steps)"
        quantities = [
            ("mean rolling speed", ps.get("mean_speed"), ms.get("mean_speed"), "rad/s"),
            ("steps survived", ps.get("steps_completed"), ms.get("steps_completed"), "steps"),
            ("post-impact error max|x+ - x0*|", post, ms.get("post_impact_error_max"), "rad"),
        ]
        for what, pred, meas, unit in quantities:
            if model == "linear model" and what == "steps survived":
                continue  # the steps row of ``_rows_for`` has it
            if model == "linear model" and what == "mean rolling speed" and not with_linear_speed:
                continue
            rows.append(
                ComparisonRow(
                    walker=WALKER,
                    quantity=f"{label}: {what} vs the {model}",
                    predicted=None if pred is None else float(pred),
                    measured=None if meas is None else float(meas),
                    tolerance=None,
                    unit=unit,
                    source=src,
                    note="no ankle-torque noise" if model != "linear model" else "same noise/seed",
                )
            )
    return rows


def _point_rows(label: str, mj: RolloutResult, nl: dict[str, Any] | None) -> list[ComparisonRow]:
    """The contact mode's impact against the paper's collision model (median relative F1
    error, asserted within IMPULSE_TOL) and its speed beside the rigid nonlinear model's."""
    rows = [impulse_row(label, mj, mj.summary.get("impact_model") or "paper", IMPULSE_TOL)]
    if nl is not None:
        rows.append(
            ComparisonRow(
                walker=WALKER,
                quantity=f"{label}: mean rolling speed vs the rigid nonlinear model",
                predicted=nl["mean_speed"],
                measured=mj.summary.get("mean_speed"),
                tolerance=None,
                unit="rad/s",
                source=f"rigid nonlinear model + collision model, same plan, first "
                f"{nl['steps_completed']} steps ({nl['status']})",
                note="MuJoCo's mean over all its steps",
            )
        )
    return rows


def mujoco_plan_runs() -> list[tuple[Case, bool]]:
    """(case, reset on) of the contact mode on the MuJoCo plan (MUJOCO_PLAN_POINT): the
    nominal with the reset off (the issue's 100-step target), the nominal with
    MUJOCO_PLAN_RESET, and cases (a), (b) with the reset off and with it."""
    return [(case, reset) for case in CASES for reset in (False, True)]


def mujoco_plan_section(
    steps: int = 100, paper_map: bool = True, runs: list[tuple[Case, bool]] | None = None
) -> tuple[list[ComparisonRow], list[dict]]:
    """The contact mode on the plan cyclic on MuJoCo's own contact step (MUJOCO_PLAN_POINT,
    MUJOCO_PLAN_OPTIONS; ``steps`` each): the rows and run records. The nominal reset-off run
    is the issue's contact-mode target: mean speed within 2 % of the plan, every step walked,
    post-impact state within POST_IMPACT_BOUND of x0, MuJoCo's F1 within IMPULSE_TOL of the
    rigid-lump collision model (asserted); ``paper_map``: the paper's collision map on the
    same walk's first PAPER_MAP_STEPS impacts (reported). ``runs``: (case, reset on), by
    default ``mujoco_plan_runs()``. Every other run is reported, each
    beside the linear and rigid nonlinear models' walks of the same plan, plant and seed
    (their reset: Section V on Phi(T) where MuJoCo's is the identified one)."""
    point = MUJOCO_PLAN_POINT
    rows: list[ComparisonRow] = []
    records: list[dict] = []
    for case, reset in mujoco_plan_runs() if runs is None else runs:
        reset_label = MUJOCO_PLAN_RESET if reset else "off"
        label = f"{point.label} / {case.name} / contact / MuJoCo plan / reset {reset_label}"
        model = MUJOCO_PLAN_RESET if reset else "linear"
        nominal_off = case.name == "nominal" and not reset
        try:
            opts = {**MUJOCO_PLAN_OPTIONS, "reset_model": model}
            setup = setup_for(point_scenario(point, case, reset, steps, **opts))
            mj, lin, nl = setup_with_predictions(setup, min(steps, NONLINEAR_STEPS))
        except BallwalkError as exc:
            rows.append(_error_row(label, exc))
            continue
        pcase = point_case(case, point)
        cause = failure_cause(mj, setup)
        rows += _rows_for(
            label,
            pcase,
            "contact",
            mj,
            lin,
            POST_IMPACT_BOUND if nominal_off else None,
            asserted=nominal_off,
            cause=cause,
        )
        rows += prediction_rows(label, mj, lin, nl, with_linear_speed=case.name == "nominal")
        impact = MUJOCO_PLAN_OPTIONS["impact_model"]
        rows.append(impulse_row(label, mj, impact, IMPULSE_TOL if nominal_off else None))
        if nominal_off and paper_map:
            rows.append(paper_map_row(label, setup, mj))
        extra = {**MUJOCO_PLAN_OPTIONS, "reset_model": reset_label, "step_time": point.step_time}
        records.append(
            _run_record(label, point.variant, pcase, "contact", reset, extra, mj, lin, nl, cause)
        )
    return rows, records


def paper_map_run(setup: Setup, steps: int = PAPER_MAP_STEPS) -> RolloutResult:
    """The MuJoCo run of ``setup`` (its first ``steps`` steps) with only its collision model
    switched to the paper's map (17b): same plan, K and touchdown. With the reset off the
    collision model does not steer the contact walk, so MuJoCo's impacts repeat and only the
    records' collision-model impulses change."""
    th, o = setup.theory, setup.options
    paper = dataclasses.replace(th.cspec.collision, impact_model="paper")
    again = dataclasses.replace(
        setup,
        options=dataclasses.replace(o, impact_model="paper", steps=steps),
        theory=dataclasses.replace(th, cspec=dataclasses.replace(th.cspec, collision=paper)),
    )
    return mujoco_rollout(again)


def paper_map_row(label: str, setup: Setup, mj: RolloutResult) -> ComparisonRow:
    """MuJoCo's F1 against the paper's collision map on the same walk's first
    PAPER_MAP_STEPS impacts (``paper_map_run``; the note gives the largest difference of
    MuJoCo's F1 between the two runs; reported)."""
    run = paper_map_run(setup)
    same = [
        float(np.max(np.abs(np.asarray(a["impulses"]["F1"]) - b["impulses"]["F1"])))
        for a, b in zip(run.to_json()["steps"], mj.to_json()["steps"])
        if "impulses" in a and "impulses" in b
    ]
    note = "the same walk" + (f" (MuJoCo's F1 within {max(same):.1e} N s)" if same else "")
    return impulse_row(label, run, "paper", None, note)


def run_verdict(label: str, rows: list[ComparisonRow]) -> str:
    """'k of n confirmed' over the asserted (MuJoCo vs prediction) rows of the run ``label``,
    naming the rows not confirmed; 'reported' when none of its rows is asserted."""
    mine = [r for r in rows if r.quantity.startswith(f"{label}: ") and r.tolerance is not None]
    if not mine:
        return "reported"
    # a table cell: |v| written abs(v)
    bad = [
        re.sub(r"\s*\|([^|]*)\|", r" abs(\1)", r.quantity.split(": ", 1)[1])
        for r in mine
        if not r.passed
    ]
    ok = len(mine) - len(bad)
    return f"{ok} of {len(mine)} confirmed" + (f" (not: {'; '.join(bad)})" if bad else "")


def side_by_side_table(runs: list[dict[str, Any]]) -> str:
    """Markdown table of the paper's walker and the variant side by side: per run MuJoCo's
    status, steps and mean speed beside the linear and rigid nonlinear models' walks of the
    same plan, the post-impact error max |x+ - x0*| (MuJoCo / linear / nonlinear), MuJoCo's
    sole use (heel, toe), the run's verdict (``run_verdict``) and, where it did not walk, the
    cause. The paper's cases (a), (b) are
    left to the full table (``comparison_table``)."""
    head = (
        "| walker | run | MuJoCo: status, steps, speed (rad/s) | linear model | nonlinear "
        "model | post-impact max: MuJoCo / linear / nonlinear | sole used (heel, toe) | "
        "verdict | cause |\n|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in runs:
        if r.get("variant", PAPER) == PAPER and r["case"] != "nominal":
            continue
        m, lin, nl = r["mujoco"], r["linear"], r.get("nonlinear")
        walker = "paper" if r.get("variant", PAPER) == PAPER else f"variant {r['variant']}"
        run = r["label"].split(" / ", 1)[1] if " / " in r["label"] else r["label"]

        def sss(d: dict[str, Any] | None) -> str:
            if not d:
                return "-"
            return f"{d['status']}, {d.get('steps_completed')}, {cell(d.get('mean_speed'), '.4f')}"

        lin_post = linear_post_impact_max(lin)
        post = (
            f"{cell(m.get('post_impact_error_max'), '.3g')} / {cell(lin_post, '.3g')} / "
            f"{cell((nl or {}).get('post_impact_error_max'), '.3g')}"
        )
        lines.append(
            f"| {walker} | {r['speed']:g} rad/s, T {r.get('step_time', 0.5):g} s / {run} | "
            f"{sss(m)} | {sss(lin)} | {sss(nl)} | "
            f"{post} | {cell(m.get('sole_use_heel'), '.2f')}, "
            f"{cell(m.get('sole_use_toe'), '.2f')} | {r.get('verdict', '')} | "
            f"{r.get('cause', '')} |"
        )
    return head + "\n".join(lines) + "\n"


def validate_mujoco(
    out_dir: Path, quick: bool = False, variant: str = PAPER, swing_mass: str = "none"
) -> tuple[list[ComparisonRow], list[Path]]:
    """MuJoCo ball walker against the linear model on the model ``variant``: (rows, figures).
    ``swing_mass`` (``--swing-mass``): the controller's single-support model of the contact-mode
    runs (their labels name it unless it is the paper's "none"); the kinematic runs keep the
    paper's massless swing leg.

    quick: the model read-back (M, G), one single-support step against the rigid nonlinear
    model, 10 steps each of the nominal kinematic and contact runs (``validation_runs``).
    Full: every case (nominal, a, b) in both swing modes with the reset on and off, 100
    steps each, beside the linear model's walk for the same plan, plant, noise and seed (and
    the rigid nonlinear model's for the nominal runs); the nominal kinematic run with the
    reset's speed correction; the contact mode at CONTACT_POINT (the rigid linear plan) and
    on the MuJoCo plan (``mujoco_plan_section``; not with ``swing_mass`` lumped). Writes
    mujoco_runs.json, mujoco_table.md (every run) and mujoco_side_by_side.md (the paper's
    walker beside the variant, ``side_by_side_table``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nominal = plant_for(Scenario(WALKER, variant=variant))
    p = BallWalkerParams.from_model(nominal.model)
    M, G = linear_model_from_mujoco(nominal)
    lm = linear_model(p)
    one = single_step_comparison(nominal, SINGLE_STEP_X0)
    # (quantity, measured deviation from a zero prediction, abs tolerance, unit, source, note)
    model_checks = (
        (
            "M from MuJoCo's mass matrix (max rel. deviation)",
            float(np.max(np.abs(M - lm.M)) / np.max(np.abs(lm.M))),
            1e-6,
            "-",
            "linear model (1)",
            "J^T M_mj J at the upright state",
        ),
        (
            "G from MuJoCo's gravity Hessian (max rel. deviation)",
            float(np.max(np.abs(G - lm.G)) / np.max(np.abs(lm.G))),
            1e-6,
            "-",
            "corrected G (1)",
            "G22 = -(k - G1)",
        ),
        (
            "one LQR step: MuJoCo vs rigid nonlinear model",
            one["err_nonlinear"],
            1e-3,
            "rad",
            "nonlinear single-support model",
            "soft contacts vs rigid rolling",
        ),
        (
            "one LQR step: MuJoCo vs linear prediction",
            one["err_linear"],
            5e-3,
            "rad",
            "Phi(T) x0",
            "mostly the model's own nonlinearity",
        ),
    )
    rows = [
        ComparisonRow(
            walker=WALKER,
            quantity=quantity,
            predicted=0.0,
            measured=measured,
            tolerance=tol,
            tolerance_kind="abs",
            unit=unit,
            source=source,
            note=note,
        )
        for quantity, measured, tol, unit, source, note in model_checks
    ]
    steps = 10 if quick else 100
    runs = []
    plan_cases = validation_runs(quick)
    lumped = swing_mass != "none"
    mass_label = f" / swing mass {swing_mass}" if lumped else ""
    for case, swing, reset, extra in plan_cases:
        if lumped and swing == "contact":
            extra = {**extra, "swing_mass": swing_mass}
        sc = case_scenario(case, swing, reset, steps, variant=variant, **extra)
        plan_kind = "paper-literal plan" if extra.get("bounded") is False else "bounded plan"
        if extra.get("realizable") is False:
            plan_kind += ", (33) as written"
        label = (
            f"{variant}, {case.speed:g} rad/s / {case.name} / {swing} / {plan_kind} / reset "
            f"{'on' if reset else 'off'}"
            + (" / speed-corrected" if extra.get("speed_correction") else "")
            + (mass_label if swing == "contact" else "")
        )
        # the rigid nonlinear model beside the nominal runs (it has no speed correction)
        nl_steps = 0 if quick or case.name != "nominal" or extra.get("speed_correction") else steps
        try:
            setup = setup_for(sc)
            mj, lin, nl = setup_with_predictions(setup, nl_steps)
        except BallwalkError as exc:
            rows.append(_error_row(label, exc))
            continue
        cause = failure_cause(mj, setup)
        rows += _rows_for(label, case, swing, mj, lin, cause=cause)
        if nl is not None:
            rows += prediction_rows(label, mj, lin, nl, with_linear_speed=False)
        extra = {**extra, "step_time": setup.options.step_time}
        runs.append(_run_record(label, variant, case, swing, reset, extra, mj, lin, nl, cause))
    if not quick and variant in (PAPER, CONTACT_POINT.variant):
        # the contact mode where it walks on the rigid linear plan: the operating point,
        # nominal, reset on, with the rigid nonlinear model's prediction beside
        case = point_case(CASES[0], CONTACT_POINT)
        label = f"{CONTACT_POINT.label} / nominal / contact / bounded plan / reset on{mass_label}"
        try:
            mass = {"swing_mass": swing_mass} if lumped else {}
            setup = setup_for(point_scenario(CONTACT_POINT, CASES[0], True, steps, **mass))
            mj, lin, nl = setup_with_predictions(setup, NONLINEAR_STEPS)
        except BallwalkError as exc:
            rows.append(_error_row(label, exc))
        else:
            cause = failure_cause(mj, setup)
            rows += _rows_for(label, case, "contact", mj, lin, POST_IMPACT_BOUND, cause=cause)
            rows += _point_rows(label, mj, nl)
            extra = {"step_time": CONTACT_POINT.step_time}
            runs.append(
                _run_record(
                    label, CONTACT_POINT.variant, case, "contact", True, extra, mj, lin, nl, cause
                )
            )
    if not quick and not lumped and variant in (PAPER, MUJOCO_PLAN_POINT.variant):
        # the contact mode on its own plan, cyclic on MuJoCo's contact step (the paper's
        # controller: no swing-leg model in it, so not with --swing-mass lumped). Not in
        # quick: its seed plan costs ~24 s with a cold plan cache (1 s warm, 10 steps)
        plan_rows, plan_runs = mujoco_plan_section(steps)
        rows += plan_rows
        runs += plan_runs
    for run in runs:
        run["verdict"] = run_verdict(run["label"], rows)
    write_json_atomic(out / "mujoco_runs.json", runs)
    (out / "mujoco_table.md").write_text(comparison_table(runs))
    (out / "mujoco_side_by_side.md").write_text(side_by_side_table(runs))
    figures = plot_runs(runs, out)
    for run in runs:  # each run's rows link the figure of its swing mode
        swing, label = run["swing"], run["label"]
        for row in rows:
            if row.quantity.startswith(f"{label}: "):
                kind = "post_impact" if "post-impact" in row.quantity else "roll"
                row.figure = str(out / f"mujoco_{kind}_{swing}.png")
    return rows, figures
