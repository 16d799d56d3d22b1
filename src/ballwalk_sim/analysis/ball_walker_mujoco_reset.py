"""The contact swing on a MuJoCo orbit with the resets side by side: off, Section V on the
linear and rigid nonlinear predictions, Section V on the MuJoCo-identified step (``mujoco``) and
its step-to-step fallback (``mujoco-deadbeat``), for the nominal case and the paper's cases (a)
(m2 = 70, I2 = 15, sigma 0.2 N m) and (b) (m2 = 80, I2 = 20, sigma 0.5; on the plant only, at the
orbit's speed), each beside the linear model's walk (same plan, bounds, noise and seed) and the
rigid nonlinear model's (same plan and bounds, no noise; its first ``nonlinear_steps`` steps).

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball": gait (33), collision model (17)-(29), reset Section V. The orbit is a fixed point of the
NOMINAL MuJoCo contact step with the reset off (``development_orbit``: the step map's fixed point
with the bounded linear plan held, ``sim.ball_walker_step_map``); every reset is identified or
linearized on the nominal model, the cases perturb the plant only. Units: rad, rad/s, s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballwalk_sim.analysis.ball_walker_contact_points import nonlinear_prediction
from ballwalk_sim.analysis.ball_walker_validation import (
    CASES,
    Case,
    OperatingPoint,
    point_case,
    point_scenario,
)
from ballwalk_sim.analysis.floquet_ball_walker_contact import NEWTON_TOL, contact_plan
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.formatting import cell
from ballwalk_sim.sim.ball_walker_setup import (
    Setup,
    identify_reset,
    mujoco_rollout,
    run_linear,
    setup_for,
)
from ballwalk_sim.sim.ball_walker_step_map import ContactStepMap
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.gait import GaitPlan, Optimum

# (row label, reset on, reset_model): the reset-off row keeps the servo's target on the
# identified MuJoCo prediction (the orbit as identified)
RESETS = (
    ("off", False, "mujoco"),
    ("linear", True, "linear"),
    ("nonlinear", True, "nonlinear"),
    ("mujoco", True, "mujoco"),
    ("mujoco-deadbeat", True, "mujoco-deadbeat"),
)
ORBIT_POINT = OperatingPoint("long-sole", 0.1, 0.6)  # the bounded linear plan held for the orbit


@dataclass(frozen=True)
class Orbit:
    """A MuJoCo orbit used as the plan: x0 (8,), qc- (5,), its speed (rad/s: roll over
    duration of the step from x0), the fixed-point residual max |F(x0) - x0| and a label."""

    x0: np.ndarray
    qc: np.ndarray
    speed: float
    residual: float
    label: str


def development_orbit(point: OperatingPoint = ORBIT_POINT, iters: int = 4) -> Orbit:
    """The contact step map's fixed point x* with the point's bounded linear plan (x0, qc-)
    held (Newton, ``ContactStepMap.fixed_point``), as the plan (x*, qc-) at the speed of the
    step from x* (measured 0.057 rad/s at long-sole, 0.1 rad/s, T 0.6 s)."""
    s, qc = contact_plan(point.variant, point.speed, point.step_time, point.starts)
    sm = ContactStepMap(s, {}, point.speed, point.step_time, variant=point.variant)
    fp = sm.fixed_point(s, qc, s, iters, NEWTON_TOL)
    rec = sm.step(s, qc, fp.x)
    if rec is None or not fp.residuals:
        raise BallwalkError("no MuJoCo fixed point of the contact step map at this point")
    label = f"MuJoCo fixed point (plan {point.label} held)"
    return Orbit(fp.x, qc, rec.roll / rec.duration, fp.residuals[-1], label)


def setup_on_orbit(scenario: Scenario, orbit: Orbit) -> Setup:
    """``setup_for(scenario)`` walking ``orbit`` as its plan (x0, qc-, speed), with the
    scenario's reset model identified about it (``identify_reset``, nominal model)."""
    o = scenario.options
    base = setup_for(dataclasses.replace(scenario, options={**o, "reset_model": "linear"}))
    th = base.theory
    opt = Optimum(orbit.x0, 0.0, 0.0, True, orbit.qc, {}, True, [])
    plan = GaitPlan([opt], opt, 1.0, 0.0, th.step_time, orbit.speed, True, th.p_nom, th.cspec)
    opts = dataclasses.replace(
        base.options, speed=orbit.speed, reset_model=o.get("reset_model") or "linear"
    )
    th = dataclasses.replace(
        th, plan=plan, x0=orbit.x0, qc_minus=orbit.qc, reset_model=opts.reset_model
    )
    return dataclasses.replace(
        base, options=opts, theory=identify_reset(scenario, opts, th), scenario=scenario
    )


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


def orbit_cases(
    orbit: Orbit,
    point: OperatingPoint = ORBIT_POINT,
    cases: tuple[Case, ...] = CASES,
    resets: tuple[tuple[str, bool, str], ...] = RESETS,
    steps: int = 100,
    seed: int = 0,
    nonlinear_steps: int = 0,
) -> list[dict[str, Any]]:
    """One row per (case, reset): the MuJoCo contact run on ``orbit`` and the linear (and,
    for ``nonlinear_steps`` > 0, the rigid nonlinear) model's walk of the same setup."""
    rows, nonlinear = [], {}
    for case in cases:
        for label, reset, model in resets:
            sc = point_scenario(point, case, reset, steps, seed, reset_model=model)
            su = setup_on_orbit(sc, orbit)
            mj, lin = mujoco_rollout(su), run_linear(su)
            if nonlinear_steps > 0 and (case.name, reset) not in nonlinear:
                nl_setup = dataclasses.replace(
                    su, options=dataclasses.replace(su.options, steps=nonlinear_steps)
                )
                nonlinear[case.name, reset] = nonlinear_prediction(nl_setup)
            rows.append(
                {
                    "case": case.name,
                    "params": point_case(case, point).params,
                    "noise": case.noise,
                    "seed": seed,
                    "reset": label,
                    "speed": orbit.speed,
                    "orbit": orbit.label,
                    "mujoco": run_summary(mj),
                    "linear": run_summary(lin),
                    "nonlinear": nonlinear.get((case.name, reset)),
                }
            )
    return rows


def cases_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of ``orbit_cases`` rows."""
    head = (
        "| case | reset | MuJoCo: status, steps, speed (rad/s) | of orbit | post-impact err "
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
