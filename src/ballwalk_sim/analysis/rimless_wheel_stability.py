"""The rimless wheel's stability rows over T_set: the paper's analytic prediction, the
linear and nonlinear reference models and MuJoCo's own limit cycle (F. Asano, "Stability
Analysis Method Independent of Numerical Integration for Limit Cycle Walking with Constraint on
Impact Posture", eqs. (5), (22), (33)-(35)), and the passive-walking check."""

from __future__ import annotations

import itertools
from dataclasses import replace

from ballwalk_sim.analysis.stability_table import tset_grid
from ballwalk_sim.control.rimless_wheel import load_controller_spec
from ballwalk_sim.params.rimless_wheel import load, wheel_params
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.rimless_wheel import measure_stability
from ballwalk_sim.sim.rimless_wheel_rollout import build_sim
from ballwalk_sim.theory import rimless_wheel as rw

ROW_KEYS = (
    "tset",
    "valid",
    "rbar",
    "vminus_eq_analytic",
    "qbar_analytic",
    "vminus_eq_linear",
    "qbar_linear",
    "vminus_eq_nonlinear",
    "qbar_nonlinear",
    "vminus_eq_mujoco",
    "qbar_mujoco",
    "rbar_mujoco",
)


def stability_row(
    nominal: Plant,
    tset: float,
    with_mujoco: bool = False,
    plant: Plant | None = None,
    controller: str | None = None,
    settle_steps: int = 8,
) -> tuple[dict, dict]:
    """One row of the comparison table (keys ROW_KEYS) and the extras behind it.

    analytic: the paper's point-foot model with M, l, I read from the MJCF (eqs. 5, 22, 33);
    linear: numeric step map of the linearized model (13), finite-difference Q-bar;
    nonlinear: numeric step map of model (1) with the MJCF's foot radius and wheel inertia;
    mujoco: the MuJoCo rollout's own limit cycle and finite-difference Q-bar (on ``plant``,
    default the nominal plant). Extras: validity reason, (34)-(35) estimates, ratio spread.
    """

    p = wheel_params(nominal)
    pp = p.point_foot()
    a = rw.analytic(pp, tset)
    lin = rw.numeric(pp, tset, linear=True, v_guess=a.vminus_eq)
    nl = rw.numeric(p, tset, linear=False, v_guess=a.vminus_eq)
    row = dict.fromkeys(ROW_KEYS)
    row.update(tset=tset, valid=a.valid, rbar=a.rbar)
    if a.valid:
        row.update(vminus_eq_analytic=a.vminus_eq, qbar_analytic=a.qbar)
    if lin.valid:
        row.update(vminus_eq_linear=lin.vminus_eq, qbar_linear=lin.qbar_fd)
    if nl.valid:
        row.update(vminus_eq_nonlinear=nl.vminus_eq, qbar_nonlinear=nl.qbar_fd)
    extra: dict = {
        "reason": a.reason,
        "qbar_analytic_raw": a.qbar,
        "vminus_eq_analytic_raw": a.vminus_eq,
        "qbar34_linear": lin.qbar_34,
        "qbar34_nonlinear": nl.qbar_34,
        "reason_linear": lin.reason,
        "reason_nonlinear": nl.reason,
        "rbar_nonlinear": nl.rbar,
        "step_period_analytic": a.step_period,
    }
    if with_mujoco and nl.valid:
        spec = load_controller_spec(controller, None, tset)
        sim = build_sim(plant or nominal, spec, nominal=nominal if plant is not None else None)
        ms = measure_stability(sim, nl.vplus_eq, settle_steps=settle_steps)
        extra.update(
            mujoco_status=ms.status,
            mujoco_message=ms.message,
            qbar34_mujoco=ms.qbar_34,
            ratio_max_dev_mujoco=ms.ratio_max_dev,
            ratios_mujoco=ms.ratios,
            vplus_eq_mujoco=ms.vplus_eq,
        )
        if ms.status == "ok":
            row.update(vminus_eq_mujoco=ms.vminus_eq, qbar_mujoco=ms.qbar_fd, rbar_mujoco=ms.rbar)
    return row, extra


def stability_table(
    tsets: list[float],
    with_mujoco: bool = False,
    overrides: dict[str, float] | None = None,
    model: str | None = None,
    controller: str | None = None,
    show_progress: bool = True,
):
    """Rows and extras over a T_set grid (plant overrides only reach the MuJoCo plant)."""

    return tset_grid(
        load, stability_row, tsets, with_mujoco, overrides, model, controller, show_progress
    )


CHECK_TSETS = (0.5, 0.7, 1.0)
PASSIVE_SLOPE = 0.05  # rad, for the passive-walking check


def passive_check(steps: int = 12, slope: float = PASSIVE_SLOPE) -> dict:
    """MuJoCo passive walking (torso welded, u = 0) vs the closed-form passive fixed point."""
    # the slope is part of the experiment (not a model error): the nominal model has it too
    plant = load({"slope": slope}, passive=True)
    p = wheel_params(plant)
    closed = rw.passive_fixed_point(p)
    # point feet, keeping the wheel inertia and slope (the paper's geometry, hub inertia in
    # the impact factor)
    closed_point = rw.passive_fixed_point(replace(p, foot_radius=0.0))
    sim = build_sim(plant, load_controller_spec(None), passive=True)
    sim.set_post_impact(rw.nonlinear_rbar(p) * closed * 1.02)
    res = sim.run(steps)
    return {
        "status": res.status,
        "message": res.message,
        "closed_form": closed,
        "closed_form_point_foot": closed_point,
        "mujoco": res.summary.get("vminus_limit"),
        "steps": res.steps,
        "rbar_mujoco": res.summary.get("ratio_mean"),
        "rbar_closed": rw.nonlinear_rbar(p),
    }


def mujoco_deadbeat(table: list[dict], max_gap: float = 0.051) -> float | None:
    """Zero of MuJoCo's finite-difference Q-bar by linear interpolation between grid points."""
    pts = [(r["tset"], r["qbar_mujoco"]) for r in table if r["qbar_mujoco"] is not None]
    for (t0, q0), (t1, q1) in itertools.pairwise(pts):
        if q0 > 0 >= q1 and t1 - t0 <= max_gap:
            return t0 + (t1 - t0) * q0 / (q0 - q1)
    return None
