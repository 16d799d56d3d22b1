"""The contact swing on the MuJoCo plan with the resets side by side: off, Section V on the
linear and rigid nonlinear predictions, Section V on the MuJoCo-identified step (``mujoco``) and
its step-to-step fallback (``mujoco-deadbeat``), for the nominal case and the paper's cases (a)
(m2 = 70, I2 = 15, sigma 0.2 N m) and (b) (m2 = 80, I2 = 20, sigma 0.5; on the plant only, at the
plan's speed), each beside the linear model's walk (same plan, bounds, noise and seed) and the
rigid nonlinear model's (same plan and bounds, no noise; its first ``nonlinear_steps`` steps).

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball": gait (33), collision model (17)-(29), reset Section V. The plan is cyclic on the NOMINAL
MuJoCo contact step with the reset off (``--plan-model mujoco``, ``sim.ball_walker_mujoco_plan``);
every reset is identified or linearized on the nominal model, the cases perturb the plant only.
Units: rad, rad/s, s.
"""

from __future__ import annotations

from typing import Any

from ballwalk_sim.analysis.ball_walker_contact_points import nonlinear_prediction
from ballwalk_sim.analysis.ball_walker_validation import (
    CASES,
    MUJOCO_PLAN_POINT,
    Case,
    OperatingPoint,
    point_case,
    point_scenario,
)
from ballwalk_sim.formatting import cell
from ballwalk_sim.sim.ball_walker_setup import (
    Setup,
    mujoco_rollout,
    run_linear,
    setup_for,
)

# (row label, reset on, reset_model)
RESETS = (
    ("off", False, "linear"),
    ("linear", True, "linear"),
    ("nonlinear", True, "nonlinear"),
    ("mujoco", True, "mujoco"),
    ("mujoco-deadbeat", True, "mujoco-deadbeat"),
)
# the MuJoCo plan's point (validate's, a committed warm start: seconds to plan) and its options
MUJOCO_POINT = MUJOCO_PLAN_POINT
PLAN = {"plan_model": "mujoco"}


def point_setup(
    point: OperatingPoint, case: Case, reset: bool, steps: int, seed: int, reset_model: str
) -> Setup:
    """The setup of ``case`` at ``point`` on its MuJoCo plan with the reset (model) given."""
    sc = point_scenario(point, case, reset, steps, seed, reset_model=reset_model, **PLAN)
    return setup_for(sc)


def run_summary(result) -> dict[str, Any]:
    """status, message, steps, mean speed, post-impact error (max, median), sole use."""
    s = result.summary
    keys = ("steps_completed", "mean_speed", "post_impact_error_max", "post_impact_error_median")
    return {
        "status": result.status,
        "message": result.message,
        **{k: s.get(k) for k in keys},
        "sole_use": [s.get("sole_use_heel"), s.get("sole_use_toe")],
    }


def point_cases(
    point: OperatingPoint = MUJOCO_POINT,
    cases: tuple[Case, ...] = CASES,
    resets: tuple[tuple[str, bool, str], ...] = RESETS,
    steps: int = 100,
    seed: int = 0,
    nonlinear_steps: int = 0,
) -> list[dict[str, Any]]:
    """One row per (case, reset): the MuJoCo contact run on the point's MuJoCo plan and the
    linear (and, for ``nonlinear_steps`` > 0, the rigid nonlinear) model's walk of the same
    setup."""
    rows, nonlinear = [], {}
    for case in cases:
        for label, reset, model in resets:
            su = point_setup(point, case, reset, steps, seed, model)
            mj, lin = mujoco_rollout(su), run_linear(su)
            if nonlinear_steps > 0 and (case.name, reset) not in nonlinear:
                nonlinear[case.name, reset] = nonlinear_prediction(su, nonlinear_steps)
            rows.append(
                {
                    "case": case.name,
                    "params": point_case(case, point).params,
                    "noise": case.noise,
                    "seed": seed,
                    "reset": label,
                    "speed": su.theory.plan.speed,
                    "plan": f"{point.label}, plan model mujoco",
                    "mujoco": run_summary(mj),
                    "linear": run_summary(lin),
                    "nonlinear": nonlinear.get((case.name, reset)),
                }
            )
    return rows


def cases_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of ``point_cases`` rows."""
    head = (
        "| case | reset | MuJoCo: status, steps, speed (rad/s) | of plan | post-impact err "
        "max / median | sole used (heel, toe) | linear: status, steps, speed | nonlinear: "
        "status, steps, speed | MuJoCo failure |\n|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        m, lin, nl = r["mujoco"], r["linear"], r["nonlinear"]
        ratio = m["mean_speed"] / r["speed"] if m["mean_speed"] is not None else None
        nl_cell = (
            f"{nl['status']}, {nl['steps_completed']}, {cell(nl['mean_speed'], '.4f')}"
            if nl
            else "-"
        )
        lines.append(
            f"| {r['case']} | {r['reset']} | {m['status']}, {m['steps_completed']}, "
            f"{cell(m['mean_speed'], '.4f')} | {cell(ratio, '.3f')} | "
            f"{cell(m['post_impact_error_max'], '.3g')} / "
            f"{cell(m['post_impact_error_median'], '.3g')} | "
            f"{cell(m['sole_use'][0], '.2f')}, {cell(m['sole_use'][1], '.2f')} | "
            f"{lin['status']}, {lin['steps_completed']}, {cell(lin['mean_speed'], '.4f')} | "
            f"{nl_cell} | {m['message']} |"
        )
    return head + "\n".join(lines) + "\n"
