"""The biped's stability rows over T_set: the paper's analytic prediction with either inertia,
the LTI-plus-switching and nonlinear reference models and MuJoCo's own limit cycle (F. Asano,
"Stability Analysis Method Independent of Numerical Integration for Limit Cycle Walking with
Constraint on Impact Posture", section V, eqs. (33)-(46)), and the passive compass gait."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from ballwalk_sim.control.semicircular_biped import load_controller_spec
from ballwalk_sim.numerics import qbar_mean_first
from ballwalk_sim.params.semicircular_biped import load, params_from_model
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.result import OK
from ballwalk_sim.sim.semicircular_biped import (
    BipedSim,
    ImpactRecord,
    limit_value,
    mujoco_passive,
    perturb_post_impact_speed,
    snapshot_after_next_impact,
)
from ballwalk_sim.sim.semicircular_biped_rollout import build_sim
from ballwalk_sim.theory import compass_gait as cg
from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory import semicircular_biped_energy as sb_energy
from ballwalk_sim.theory import semicircular_biped_reference as ref
from ballwalk_sim.theory.compass_gait import PASSIVE_GUESS

CHECK_TSETS = (0.5, 0.7, 0.9)
DEADBEAT_TSETS = (1.0, 1.05, 1.1)  # MuJoCo Q-bar here in the full validation (deadbeat)
PASSIVE_SLOPE = 0.0524  # rad (3 degrees)
PASSIVE_FOOT_RADIUS = 0.005  # m: point-like feet; the hybrid model includes this radius

ROW_KEYS = (
    "tset",
    "valid",
    "rbar",
    "vminus_eq_analytic",
    "qbar_analytic",
    "qbar_analytic_linear_inertia",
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
    settle_steps: int = 6,
) -> tuple[dict, dict]:
    """One row (keys ROW_KEYS) and the extras behind it (reasons, (34)-(35), periods)."""

    p = params_from_model(nominal.model)
    a = sb_energy.predict(p, tset, "paper")
    al = sb_energy.predict(p, tset, "linear")
    lin = ref.reference(p, tset, "linear", v_guess=al.vminus_eq)
    nl = ref.reference(p, tset, "nonlinear", v_guess=a.vminus_eq)
    row = dict.fromkeys(ROW_KEYS)
    row.update(tset=tset, valid=a.valid, rbar=a.rbar)
    if a.valid:
        row.update(vminus_eq_analytic=a.vminus_eq, qbar_analytic=a.qbar)
    if al.valid:
        row.update(qbar_analytic_linear_inertia=al.qbar)
    if lin.valid:
        row.update(vminus_eq_linear=lin.vminus_eq, qbar_linear=lin.qbar_fd)
    if nl.valid:
        row.update(vminus_eq_nonlinear=nl.vminus_eq, qbar_nonlinear=nl.qbar_fd)
    extra: dict = {
        "reason": a.reason,
        "reason_linear_inertia": al.reason,
        "reason_linear": lin.reason,
        "reason_nonlinear": nl.reason,
        "vminus_eq_analytic_linear_inertia": al.vminus_eq if al.valid else None,
        "qbar_analytic_raw": a.qbar,
        "qbar34_linear": lin.qbar_34,
        "qbar34_nonlinear": nl.qbar_34,
        "period_nonlinear": nl.period,
        "period_linear": lin.period,
    }
    if with_mujoco and nl.valid:
        spec = load_controller_spec(controller, {"tset": float(tset)})
        sim = build_sim(plant or nominal, spec, nominal=nominal)
        ms = measure_stability(sim, nl.vminus_eq, sb.xi1_impulse(p), settle_steps=settle_steps)
        ratios = [r.ratio for r in ms.records]
        extra.update(
            mujoco_status=ms.status,
            mujoco_message=ms.message,
            ratios_mujoco=ratios,
            period_mujoco=ms.period,
            qbar34_mujoco=ms.qbar_34,
        )
        if ms.status == "ok":
            row.update(vminus_eq_mujoco=ms.vminus_eq, qbar_mujoco=ms.qbar_fd, rbar_mujoco=ms.rbar)
    return row, extra


def passive_check(
    settle_steps: int = 8,
    timestep: float | None = None,
    slope: float = PASSIVE_SLOPE,
    foot_radius: float = PASSIVE_FOOT_RADIUS,
) -> dict:
    """MuJoCo passive walking (u = 0, point-like feet) vs the hybrid-ODE compass gait."""

    over = {"slope": slope, "foot_radius": foot_radius}
    if timestep is not None:  # contact time constant 2 timesteps
        over["timestep"] = timestep
        over["solref_timeconst"] = 2 * timestep
    plant = load(over)  # the slope and feet are the experiment, not a model error
    p = params_from_model(plant.model)
    gait = cg.fixed_point(p, np.array(PASSIVE_GUESS), settle=4)
    sim = build_sim(plant, load_controller_spec(None, {"passive": True}), passive=True)
    mj = mujoco_passive(sim, gait.z, settle=settle_steps, eps=(0.01, 0.02, 0.02))
    return {
        "slope": slope,
        "foot_radius": foot_radius,
        "timestep": float(plant.model.opt.timestep),
        "model_z": gait.z.tolist(),
        "model_period": gait.period,
        "model_eigenvalues": eigs_json(gait.eigenvalues),
        "status": mj.status,
        "message": mj.message,
        "mujoco_z": None if mj.z is None else mj.z.tolist(),
        "mujoco_period": mj.period,
        "mujoco_eigenvalues": None if mj.eigenvalues is None else eigs_json(mj.eigenvalues),
        "mujoco_jacobian": None if mj.jacobian is None else mj.jacobian.tolist(),
        "mujoco_sections": [r.section.tolist() for r in mj.records],
    }


def zero_crossing(rows: list[dict], key: str) -> float | None:
    """T_set where rows[key] changes sign (linear interpolation between neighbours)."""
    pts = [(r["tset"], r[key]) for r in rows if r.get(key) is not None]
    for (t0, q0), (t1, q1) in itertools.pairwise(pts):
        if q0 == 0:
            return float(t0)
        if q0 * q1 < 0:
            return float(t0 + (t1 - t0) * q0 / (q0 - q1))
    return None


def eigs_json(e) -> list[list[float]]:
    """Eigenvalues as [re, im] pairs (JSON has no complex numbers)."""
    return [[float(complex(v).real), float(complex(v).imag)] for v in e]


# --- MuJoCo's own limit cycle and Q-bar ---------------------------------------------------


@dataclass
class BipedStability:
    """MuJoCo limit cycle and finite-difference Q-bar at one T_set."""

    tset: float
    status: str
    message: str
    vminus_eq: float | None = None
    qbar_fd: float | None = None
    rbar: float | None = None  # mean measured impact ratio over the settled steps
    period: float | None = None
    records: list[ImpactRecord] = field(default_factory=list)
    qbar_34: float | None = None  # (34)-(35)


def measure_stability(
    sim: BipedSim,
    v_start: float,
    xi1: float,
    settle_steps: int = 8,
    delta: float = 2e-3,
    paper_dv: float = 0.01,
) -> BipedStability:
    """Settle on the limit cycle from v- = v_start, then one-step re-runs with the post-impact
    speed perturbed by +-delta (qvel scaled) from a saved state: Q-bar = dv-_next / dv+;
    also the paper's (34)-(35) from v+_eq + paper_dv."""
    tset = sim.ctrl.spec.tset
    sim.start(xi1 * v_start)
    recs = sim.run(settle_steps)
    if sim.status != OK or len(recs) < settle_steps:
        return BipedStability(tset, sim.status, sim.message, records=recs)
    v_eq = limit_value([r.vminus for r in recs])
    rbar = float(np.mean([r.ratio for r in recs[1:]]))
    period = float(np.mean([r.step_time for r in recs[len(recs) // 2 :]]))
    snap = snapshot_after_next_impact(sim)
    if snap is None:
        return BipedStability(tset, sim.status, sim.message, v_eq, None, rbar, period, recs)
    outs = []
    for sgn in (1.0, -1.0):
        sim.restore(snap)
        perturb_post_impact_speed(sim, sgn * delta)
        rec = sim.run_to_impact()
        if rec is None:
            return BipedStability(tset, sim.status, sim.message, v_eq, None, rbar, period, recs)
        outs.append(rec.vminus)
    q = (outs[0] - outs[1]) / (2 * delta)
    # the paper's estimator (34)-(35): mean Q-bar_(i) of the first three steps from v+_eq + dv
    sim.restore(snap)
    perturb_post_impact_speed(sim, paper_dv)
    after = sim.run(3)
    q34 = None
    if len(after) == 3:
        vplus_eq = limit_value([r.vplus for r in recs])
        vp = [vplus_eq + paper_dv] + [r.vplus for r in after[:2]]
        q34 = qbar_mean_first(vp, [r.vminus for r in after], vplus_eq, v_eq)
    return BipedStability(tset, OK, "", v_eq, q, rbar, period, recs, q34)
