"""Walking on the paper's linear model (Section VI): N steps of single support under the LQR
balance law, impacts through the collision model, Section V on or off.

Plant / controller split: the plant's linear model and collision map use ``p_plant`` (model
error, e.g. m2 = 70, I2 = 15), the controller (K, the plan, the reset) uses ``p_nominal``.
Single support is integrated exactly with a zero-order hold of the control at
``control_period`` (expm of the augmented [A B; 0 0]); Gaussian ankle-torque noise (N m) is drawn
once per control period from ``numpy.random.default_rng(seed)``. theta0 is re-zeroed at every
step (it refers to the new foot), so the cylinder roll is accumulated per step.

Section V on: at the end of each step the reset (IK + QP (41)) computes the swing leg's touchdown
pose and velocity from the measured state. Off: the swing leg lands where the geometry forces it
(IK of the lump position from the plan's theta*, no QP) with the plan's qc-. Either way the
plant's collision map is applied to that swing velocity.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from scipy.linalg import expm

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.result import DIVERGED, ERROR, FALL, NO_GAIT, OK, SLIP, RolloutResult
from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.dynamics import com_position, linear_model
from ballwalk_sim.theory.ball_walker.gait import GaitPlan
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.reset import inverse_kinematics, swing_reset
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec, load_controller_spec

WALKER = "ball-walker"


@dataclass
class LinearStepRecord:
    """One step of the linear walk: single support from ``x0`` (state, rad, m, rad/s, m/s),
    the cylinder roll (rad) and theta1 range, then the touchdown and impact. A field left None
    was not reached (the step ended before it) and is not written to the step log."""

    roll: float
    x0: np.ndarray
    theta1_min: float
    theta1_max: float
    contact_on_sole: bool | None = None
    qc_minus: np.ndarray | None = None  # swing velocity at touchdown
    cone_ok: bool | None = None  # impact impulses inside the friction cones
    slip: bool | None = None
    x_plus: np.ndarray | None = None  # post-impact state of the new stance leg

    def to_json(self) -> dict[str, Any]:
        """The step dict of the rollout JSON (the fields reached, in this order)."""
        return {f.name: v for f in fields(self) if (v := getattr(self, f.name)) is not None}


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization: x+ = Ad x + Bd u over a period h."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = B
    E = expm(big * h)
    return E[:n, :n], E[:n, n:]


def walk_linear(
    p_plant: BallWalkerParams,
    p_nominal: BallWalkerParams,
    plan: GaitPlan | None,
    K: np.ndarray,
    steps: int = 100,
    noise_sigma: float = 0.0,
    seed: int = 0,
    reset_on: bool = True,
    control_period: float | None = None,
    spec: BallWalkerSpec | None = None,
    bounded: bool | None = None,
    x_init: np.ndarray | None = None,
    trajectory: list[tuple[int, np.ndarray]] | None = None,
) -> RolloutResult:
    """Walk ``steps`` steps from the plan's best exact optimum (or from ``x_init``, the first
    step's initial state, 8-vector in rad, m, rad/s, m/s); never raises for a fall.
    ``trajectory``: (step, state) is appended there at every control instant of every step,
    the step's initial state first (a video draws the walk from it)."""
    spec = spec or plan.spec or load_controller_spec()
    h = float(control_period or spec.walk.control_period)
    bounded = plan.bounded if bounded is None else bounded
    if plan is None or plan.best is None:
        msg = plan.message if plan is not None else "no plan"
        return RolloutResult(WALKER, NO_GAIT, msg or "no exact cyclic gait to walk")
    T = plan.step_time
    n_per = round(T / h)
    if n_per < 1 or abs(n_per * h - T) > 1e-9:
        raise BallwalkError(f"control period {h} s must divide the step time {T} s")
    lm = linear_model(p_plant)
    Ad, Bd = zoh(lm.A, lm.B, h)
    rng = np.random.default_rng(seed)
    lo1, hi1 = p_plant.theta1_limits
    x = plan.best.x0.copy() if x_init is None else np.array(x_init, dtype=float)
    records: list[LinearStepRecord] = []
    total_roll = 0.0
    status, message = OK, ""
    for k in range(int(steps)):
        x_start = x.copy()
        th1_min, th1_max = x[1], x[1]
        if trajectory is not None:
            trajectory.append((k, x_start))
        for _ in range(n_per):
            u = -K @ x
            if noise_sigma > 0:
                u[0] += noise_sigma * rng.standard_normal()
            x = Ad @ x + Bd @ u
            th1_min, th1_max = min(th1_min, x[1]), max(th1_max, x[1])
            if trajectory is not None:
                trajectory.append((k, x))
        roll = float(x[0] - x_start[0])
        rec = LinearStepRecord(roll, x_start, float(th1_min), float(th1_max))
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e3:
            status, message = DIVERGED, f"state diverged in step {k}"
            records.append(rec)
            break
        total_roll += roll
        on_sole = bool(th1_min >= lo1 - 1e-12 and th1_max <= hi1 + 1e-12)
        rec.contact_on_sole = on_sole
        if not on_sole:
            records.append(rec)
            status = FALL
            message = (
                f"contact point left the sole in step {k}: theta1 in "
                f"[{th1_min:.4f}, {th1_max:.4f}], sole [{lo1:.3f}, {hi1:.3f}] rad"
            )
            break
        # swing leg touchdown: Section V or the plan's swing velocity, then the impact
        err, imp = touchdown_impact(
            p_plant, p_nominal, plan, K, spec, x, x_start, reset_on, bounded
        )
        if imp is None:
            records.append(rec)
            status, message = ERROR, f"{err} in step {k}"
            break
        rec.qc_minus = imp.qc_minus
        rec.cone_ok = imp.cone_ok
        rec.slip = not imp.cone_ok
        records.append(rec)
        if err is not None:
            status, message = ERROR, f"{err} in step {k}"
            break
        if not imp.cone_ok:
            status = SLIP
            message = f"impact impulse outside the friction cone in step {k} (foot would slip)"
            break
        x = imp.x_plus
        rec.x_plus = x
    n_done = len(records)
    duration = n_done * T
    rolls = [r.roll for r in records]
    t1min = min((r.theta1_min for r in records), default=np.nan)
    t1max = max((r.theta1_max for r in records), default=np.nan)
    summary = {
        "sim": "linear",
        "steps_completed": n_done if status == OK else max(n_done - 1, 0),
        "mean_speed": float(np.sum(rolls) / duration) if duration else np.nan,
        "target_speed": plan.speed,
        "step_time": T,
        "control_period": h,
        "reset": bool(reset_on),
        "bounded": bool(bounded),
        "noise_sigma": float(noise_sigma),
        "seed": int(seed),
        "theta1_min": float(t1min),
        "theta1_max": float(t1max),
        "sole_limits": [lo1, hi1],
        "sole_use": float(max(t1max / hi1, t1min / lo1)) if n_done else np.nan,
        "plan_x0": plan.best.x0,
    }
    return RolloutResult(WALKER, status, message, records, summary)


def touchdown_impact(
    p_plant: BallWalkerParams,
    p_nominal: BallWalkerParams,
    plan: GaitPlan,
    K: np.ndarray,
    spec: BallWalkerSpec,
    x_minus: np.ndarray,
    x_start: np.ndarray,
    reset_on: bool,
    bounded: bool,
) -> tuple[str | None, col.ImpactResult | None]:
    """The swing leg's touchdown and the plant's impact at the end of a step.

    x_minus: the support leg's pre-impact state, x_start: the step's initial state (the reset
    (40) uses its rates). Section V on: reset (IK (34)-(35), QP (41)) with the nominal model;
    off: IK of the plant's lump position from the plan's theta* and the plan's qc-. Returns
    (error message or None, impact result; None when the touchdown itself failed).
    """
    if reset_on:
        r = swing_reset(
            p_nominal, x_minus, plan.step_time, plan, K, spec, x_step_start=x_start, bounded=bounded
        )
        if not r.status.startswith("ok"):
            return f"reset failed ({r.status})", None
        theta_c, qc_minus = r.theta_c, r.qc_minus
    else:
        theta_c, _, ok = inverse_kinematics(
            p_nominal,
            com_position(p_plant, x_minus[:4]),
            plan.best.x0[:4],
            spec.reset.ik_damping,
            spec.reset.ik_tol,
            spec.reset.ik_max_iter,
        )
        if not ok:
            return "swing-leg IK failed", None
        qc_minus = plan.best.qc_minus
    bounds = spec.bounds if bounded else None
    imp = col.solve_impact(
        p_plant, x_minus, qc_minus, col.ImpactOptions(theta_c, None, spec.collision, bounds)
    )
    if not imp.status.startswith("ok") or not np.all(np.isfinite(imp.x_plus)):
        return f"impact failed ({imp.status})", imp
    return None, imp
