"""The MuJoCo ball walker against the linear model: the validation cases (nominal, (a), (b)),
their comparison rows and table, and the `ballwalk validate` section that runs them.

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball", Section VI: case (a) plant m2 = 70 kg, I2 = 15 kg m^2, ankle-torque noise
0.2 N m; case (b) 0.4 rad/s, m2 = 80, I2 = 20, noise 0.5. Every MuJoCo run is set beside the
linear model's walk of the same plan, plant, noise and seed.
"""

from __future__ import annotations

import dataclasses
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
from ballwalk_sim.sim.ball_walker_setup import mujoco_rollout, plant_for, run_linear, setup_for
from ballwalk_sim.sim.result import NO_GAIT, RolloutResult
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
NONLINEAR_STEPS = 3  # steps of the rigid nonlinear model's walk in validate (~1.2 s a step)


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


def _rows_for(
    label: str,
    case: Case,
    swing: str,
    mj: RolloutResult,
    lin: RolloutResult,
    post_impact_tol: float | None = None,
) -> list[ComparisonRow]:
    """Speed, steps survived, post-impact error (asserted within ``post_impact_tol`` when
    given) and theta1 range of one MuJoCo run beside the linear model's walk of the same
    scenario."""
    ms, ls = mj.summary, lin.summary
    nominal = case.name == "nominal"
    # asserted targets (issue): kinematic nominal 1 %, contact nominal 2 %; the rest reported
    target = nominal and (
        bool(ms.get("speed_correction")) if swing == "kinematic" else bool(ms.get("reset"))
    )
    speed_tol = (0.01 if swing == "kinematic" else 0.02) if target else None
    src = f"linear model, same plan/seed ({lin.status})"
    note = f"MuJoCo status {mj.status}" + (f": {mj.message}" if mj.message else "")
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
            predicted=float(ls.get("steps_completed", 0)),
            measured=float(ms.get("steps_completed", 0)),
            # asserted for the nominal case, unless there is no gait to walk (then neither
            # MuJoCo nor the linear model took a step: nothing was checked)
            tolerance=0.0 if nominal and mj.status != NO_GAIT else None,
            tolerance_kind="abs",
            unit="steps",
            source=src,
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
    setup = setup_for(sc)
    mj, lin = mujoco_rollout(setup), run_linear(setup)
    nl = None
    if nonlinear_steps > 0 and setup.theory.x0 is not None:
        opts = dataclasses.replace(setup.options, steps=nonlinear_steps)
        nl = nonlinear_prediction(dataclasses.replace(setup, options=opts))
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
    }


def _point_rows(label: str, mj: RolloutResult, nl: dict[str, Any] | None) -> list[ComparisonRow]:
    """The contact mode's impact against the collision model (median relative F1 error,
    asserted within IMPULSE_TOL) and its speed beside the rigid nonlinear model's."""
    rel = impulse_relative_errors(mj.to_json()["steps"])
    note = f"{rel.size} impacts; F1 = swing foot-cylinder impulse, eq. (17)-(29)"
    rows = [
        ComparisonRow(
            walker=WALKER,
            quantity=f"{label}: MuJoCo impact impulse F1 vs collision model (median rel. error)",
            predicted=0.0,
            measured=float(np.median(rel)) if rel.size else None,
            tolerance=IMPULSE_TOL,
            tolerance_kind="abs",
            unit="-",
            source="collision model (29) on the measured pre-impact state",
            note=note,
        )
    ]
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


def validate_mujoco(
    out_dir: Path, quick: bool = False, variant: str = PAPER, swing_mass: str = "none"
) -> tuple[list[ComparisonRow], list[Path]]:
    """MuJoCo ball walker against the linear model on the model ``variant``: (rows, figures).
    ``swing_mass`` (``--swing-mass``): the controller's single-support model of the contact-mode
    runs (their labels name it unless it is the paper's "none"); the kinematic runs keep the
    paper's massless swing leg.

    quick: the model read-back (M, G), one single-support step against the rigid nonlinear
    model, and 10 kinematic-swing steps (nominal, reset on). Full: every case (nominal, a, b)
    in both swing modes with the reset on and off, 100 steps each, beside the linear model's
    walk for the same plan, plant, noise and seed; plus the nominal kinematic run with the
    reset's speed correction.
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
        try:
            mj, lin, _ = run_with_predictions(sc)
        except BallwalkError as exc:
            rows.append(_error_row(label, exc))
            continue
        rows += _rows_for(label, case, swing, mj, lin)
        runs.append(_run_record(label, variant, case, swing, reset, extra, mj, lin))
    if not quick and variant in (PAPER, CONTACT_POINT.variant):
        # the contact mode where it walks: the operating point, nominal, reset on, with the
        # rigid nonlinear model's prediction (its first NONLINEAR_STEPS steps) beside
        case = point_case(CASES[0], CONTACT_POINT)
        label = f"{CONTACT_POINT.label} / nominal / contact / bounded plan / reset on{mass_label}"
        try:
            mass = {"swing_mass": swing_mass} if lumped else {}
            sc = point_scenario(CONTACT_POINT, CASES[0], True, steps, **mass)
            mj, lin, nl = run_with_predictions(sc, NONLINEAR_STEPS)
        except BallwalkError as exc:
            rows.append(_error_row(label, exc))
        else:
            rows += _rows_for(label, case, "contact", mj, lin, POST_IMPACT_BOUND)
            rows += _point_rows(label, mj, nl)
            run = _run_record(label, CONTACT_POINT.variant, case, "contact", True, {}, mj, lin)
            runs.append({**run, "nonlinear": nl, "step_time": CONTACT_POINT.step_time})
    write_json_atomic(out / "mujoco_runs.json", runs)
    (out / "mujoco_table.md").write_text(comparison_table(runs))
    figures = plot_runs(runs, out)
    for run in runs:  # each run's rows link the figure of its swing mode
        swing, label = run["swing"], run["label"]
        for row in rows:
            if row.quantity.startswith(f"{label}: "):
                kind = "post_impact" if "post-impact" in row.quantity else "roll"
                row.figure = str(out / f"mujoco_{kind}_{swing}.png")
    return rows, figures
