"""The rimless wheel's stability rows over T_set: the paper's analytic prediction, the
linear and nonlinear reference models and MuJoCo's own limit cycle (F. Asano, "Stability
Analysis Method Independent of Numerical Integration for Limit Cycle Walking with Constraint on
Impact Posture", eqs. (5), (22), (33)-(35)), and the passive-walking check."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np

from ballwalk_sim.control.rimless_wheel import load_controller_spec
from ballwalk_sim.numerics import qbar_mean_first
from ballwalk_sim.params.rimless_wheel import load, wheel_params
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.result import OK
from ballwalk_sim.sim.rimless_wheel import WheelSim
from ballwalk_sim.sim.rimless_wheel_record import RimlessImpact
from ballwalk_sim.sim.rimless_wheel_rollout import build_sim
from ballwalk_sim.theory import rimless_wheel as rw
from ballwalk_sim.theory import rimless_wheel_reference as rw_ref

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
    lin = rw_ref.numeric(pp, tset, linear=True, v_guess=a.vminus_eq)
    nl = rw_ref.numeric(p, tset, linear=False, v_guess=a.vminus_eq)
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


CHECK_TSETS = (0.5, 0.7, 1.0)
PASSIVE_SLOPE = 0.05  # rad, for the passive-walking check


def passive_check(steps: int = 12, slope: float = PASSIVE_SLOPE) -> dict:
    """MuJoCo passive walking (torso welded, u = 0) vs the closed-form passive fixed point."""
    # the slope is part of the experiment (not a model error): the nominal model has it too
    plant = load({"slope": slope}, passive=True)
    p = wheel_params(plant)
    closed = rw_ref.passive_fixed_point(p)
    # point feet, keeping the wheel inertia and slope (the paper's geometry, hub inertia in
    # the impact factor)
    closed_point = rw_ref.passive_fixed_point(replace(p, foot_radius=0.0))
    sim = build_sim(plant, load_controller_spec(None), passive=True)
    sim.set_post_impact(rw_ref.nonlinear_rbar(p) * closed * 1.02)
    res = sim.run(steps)
    return {
        "status": res.status,
        "message": res.message,
        "closed_form": closed,
        "closed_form_point_foot": closed_point,
        "mujoco": res.summary.get("vminus_limit"),
        "steps": [r.details() for r in res.steps],
        "rbar_mujoco": res.summary.get("ratio_mean"),
        "rbar_closed": rw_ref.nonlinear_rbar(p),
    }


def mujoco_deadbeat(table: list[dict], max_gap: float = 0.051) -> float | None:
    """Zero of MuJoCo's finite-difference Q-bar by linear interpolation between grid points."""
    pts = [(r["tset"], r["qbar_mujoco"]) for r in table if r["qbar_mujoco"] is not None]
    for (t0, q0), (t1, q1) in itertools.pairwise(pts):
        if q0 > 0 >= q1 and t1 - t0 <= max_gap:
            return t0 + (t1 - t0) * q0 / (q0 - q1)
    return None


# --- MuJoCo's own limit cycle and Q-bar ---------------------------------------------------


@dataclass
class WheelStability:
    """MuJoCo's own limit cycle and Q-bar at one T_set (speeds rad/s).

    vminus_eq: mean pre-impact speed of the last ``tail`` impacts of a settled rollout;
    rbar: mean measured v+/v- over the impacts after the first; ratio_max_dev: the largest
    per-impact deviation from it; qbar_fd: central difference of the one-stance map
    v+ -> v-_next re-run from the last saved post-impact state with v+ changed by +-delta;
    qbar_34: eqs. (34)-(35) from that state with v+ raised by ``perturbation``.
    """

    tset: float
    status: str
    message: str
    vminus_eq: float | None = None
    vplus_eq: float | None = None
    rbar: float | None = None
    ratio_max_dev: float | None = None
    qbar_fd: float | None = None
    qbar_34: float | None = None
    qbar_fd_spread: float | None = None
    ratios: list[float] = field(default_factory=list)
    steps: list[RimlessImpact] = field(default_factory=list)


def measure_stability(
    sim: WheelSim,
    vplus_start: float,
    settle_steps: int = 8,
    delta: float = 5e-3,
    perturbation: float = 0.01,
    tail: int = 3,
    fd_states: int = 3,
) -> WheelStability:
    """Settle on MuJoCo's limit cycle, then Q-bar by finite differences and by (34)-(35).

    The finite difference (v+ changed by +-``delta``) is taken from each of the last
    ``fd_states`` saved post-impact states and averaged (the per-state spread, ~5e-4, comes
    from the discrete impact detection and is kept in ``qbar_fd_spread``).
    """
    tset = sim.controller.spec.tset
    sim.set_post_impact(vplus_start)
    res = sim.run(settle_steps, save_states=True)
    if not res.ok or len(res.steps) < settle_steps:
        return WheelStability(tset, res.status, res.message or "too few impacts", steps=res.steps)
    saved = sim.saved[-1]
    vm_eq = float(np.mean([r.vminus for r in res.steps[-tail:]]))
    vp_eq = float(np.mean([r.vplus for r in res.steps[-tail:]]))
    ratios = [float(r.ratio) for r in res.steps[1:]]
    rbar = float(np.mean(ratios))
    out = WheelStability(
        tset,
        OK,
        "",
        vm_eq,
        vp_eq,
        rbar,
        float(np.max(np.abs(np.array(ratios) - rbar))),
        ratios=ratios,
        steps=res.steps,
    )
    try:
        qs = []
        for state in sim.saved[-fd_states:]:
            vp1, vm1 = sim.stance_vminus(state, delta)
            vp0, vm0 = sim.stance_vminus(state, -delta)
            qs.append((vm1 - vm0) / (vp1 - vp0))
        out.qbar_fd = float(np.mean(qs))
        out.qbar_fd_spread = float(np.ptp(qs))
        sim.restore(saved, perturbation)
        pert = sim.run(4)
        if pert.ok and len(pert.steps) >= 3:
            vps = [saved.vplus + perturbation] + [r.vplus for r in pert.steps[:2]]
            vms = [r.vminus for r in pert.steps[:3]]
            out.qbar_34 = qbar_mean_first(vps, vms, vp_eq, vm_eq, 3)
    except RuntimeError as exc:
        out.message = str(exc)
    return out
