"""Floquet multipliers of the ball walker's contact-swing gait (Y. Zheng and K. Yamane,
"Optimization and Control of Cyclic Biped Locomotion on a Rolling Ball": LQR balance, collision
model (17)-(29); the Section V reset off): the fixed point x* = F(x*) of the MuJoCo step map
``ContactStepMap`` (servoed real swing foot placed as planned at rest relative to the torso,
MuJoCo's own impact, touchdown predicted by the rigid step linearized about the plan's x0) with
the plan (x0, qc-) held, found by Newton, and |eig dF/dx| at x* beside the same step on the
rigid models (the rigid nonlinear single-support step or Phi(T), the same IK touchdown, the
collision model) at the same x*. Section coordinates: the post-impact state (rad, m, rad/s,
m/s)."""

from __future__ import annotations

import numpy as np

from ballwalk_sim.analysis.floquet import FloquetResult, linear_map_multipliers
from ballwalk_sim.analysis.floquet_ball_walker import BALL_WALKER_LABELS
from ballwalk_sim.errors import BallwalkError, NoGaitError
from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.sim.ball_walker_step_map import DELTA, ContactStepMap
from ballwalk_sim.sim.scenario import Scenario

RIGID_MODELS = ("nonlinear", "linear")
NEWTON_TOL = 1e-6  # max |F(x) - x| (section units) at which Newton stops


def contact_plan(variant: str, speed: float, step_time: float, starts: int | None = None):
    """The plan (x0 (8,), qc- (5,)) the contact swing walks at (variant, speed rad/s, T s):
    the bounded-qc- linear plan of ``rollout --swing contact`` (``starts`` random starts;
    None: the options' default). NoGaitError when there is no exact gait."""
    options = {"swing": "contact", "bounded": True, "speed": speed, "step_time": step_time}
    if starts is not None:
        options["starts"] = int(starts)
    th = setup_for(Scenario("ball-walker", steps=1, options=options, variant=variant)).theory
    if th.x0 is None or th.qc_minus is None:
        raise NoGaitError(getattr(th.plan, "message", "") or "no exact cyclic gait")
    return np.asarray(th.x0, float), np.asarray(th.qc_minus, float)


def rigid_model_floquet(
    sm: ContactStepMap, s: np.ndarray, qc: np.ndarray, x: np.ndarray
) -> dict[str, dict]:
    """Per rigid model ("nonlinear", "linear"): max |G(x) - x| and the eigenvalues (largest
    modulus first; None where a step fails) of the central-difference dG/dx at x of the same
    step G on that model (``ContactStepMap.model_step``) with the plan (x0 = s, qc-) held."""
    out = {}
    for model in RIGID_MODELS:
        xp = sm.model_step(s, qc, x, model)
        J = sm.model_jacobian(s, qc, x, model)
        mult = linear_map_multipliers(J) if np.all(np.isfinite(J)) else None
        out[model] = {
            "residual_max": float(np.max(np.abs(xp - x))),
            "multipliers": mult,
            "spectral_radius": None if mult is None else float(np.max(np.abs(mult))),
            "jacobian": J,
        }
    return out


def contact_floquet(
    variant: str = "long-sole",
    speed: float = 0.1,
    step_time: float = 0.6,
    *,
    starts: int | None = None,
    iters: int = 4,
) -> FloquetResult:
    """The contact-swing gait's MuJoCo Floquet multipliers (reset off) at the fixed point of
    the step map with the plan held (Newton from the plan's x0, at most ``iters`` steps), with
    the finite-difference error max |J(d) - J(d/2)|, and the rigid nonlinear and linear
    models' multipliers of the same step at the same x* (``extra["prediction"]`` is the
    nonlinear model's, ``extra["linear_model"]`` the linear one's). BallwalkError (one line)
    when there is no gait or a step from the plan fails."""
    s, qc = contact_plan(variant, speed, step_time, starts)
    sm = ContactStepMap(s, {}, speed, step_time, variant=variant)
    fp = sm.fixed_point(s, qc, s, iters, NEWTON_TOL)
    if not fp.residuals:
        r = sm.walk(s, qc, 1)
        why = f"{r.status}: {r.message}" if r.message else r.status
        raise BallwalkError(f"the contact-swing step from the plan's x0 fails ({variant}; {why})")
    x = fp.x
    J = sm.jacobian_at(s, qc, x)
    J_half = sm.jacobian_at(s, qc, x, DELTA / 2)
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(J_half))):
        raise BallwalkError("a contact-swing step near the fixed point fails (no Jacobian)")
    rec = sm.step(s, qc, x)
    residual = np.inf if rec is None else float(np.max(np.abs(rec.x_plus - x)))
    mult, mult_half = linear_map_multipliers(J), linear_map_multipliers(J_half)
    models = rigid_model_floquet(sm, s, qc, x)
    o = sm.options(1)
    extra = {
        "swing": "contact",
        "variant": variant,
        "impact_model": sm.cspec.collision.impact_model,
        "swing_mass": o.swing_mass,
        "reset": False,
        "speed": speed,
        "step_time": step_time,
        "bounded_plan": True,
        "plan_x0": s,
        "plan_qc_minus": qc,
        "fixed_point_minus_plan_x0": x - s,
        "newton_residuals": fp.residuals,
        "multipliers_half_delta": mult_half,
        "multipliers_fd_change": float(np.max(np.abs(np.abs(mult) - np.abs(mult_half)))),
        "mujoco_evaluations": sm.evaluations,
        "map": "MuJoCo step map (contact swing, reset off, plan held; ContactStepMap)",
        "prediction": {
            "model": "rigid nonlinear single-support step + same IK touchdown + collision "
            "model (17)-(29), at the MuJoCo fixed point",
            **models["nonlinear"],
        },
        "linear_model": {
            "model": "linear model (1) Phi(T) + same IK touchdown + collision model "
            "(17)-(29), at the MuJoCo fixed point",
            **models["linear"],
        },
    }
    return FloquetResult(
        list(BALL_WALKER_LABELS),
        x,
        residual,
        max(len(fp.residuals) - 1, 0),
        DELTA,
        J,
        mult,
        float(np.max(np.abs(J - J_half))),
        extra,
    )
