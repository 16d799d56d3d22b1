"""Floquet multipliers of the ball walker's contact-swing gait WITH the MuJoCo-identified reset
on (``--reset-model mujoco|mujoco-deadbeat``; Y. Zheng and K. Yamane, "Optimization and Control
of Cyclic Biped Locomotion on a Rolling Ball", Section V, here on the MuJoCo step): the step map
F(x) is one nominal MuJoCo contact step from the post-impact state x with the reset computing
qc- from x at the step's start, so dF/dx at its fixed point holds the reset's step-to-step
feedback. Beside it: the same map with the reset off (the servo's target on the same identified
prediction) and the multipliers the identified model predicts for the closed loop (the
deadbeat's unconstrained law on x+ = x+* + J dx + G dqc-). The plan is cyclic on the nominal
MuJoCo step (``--plan-model mujoco``). Where x <- F(x) settles on a 2-cycle instead of a fixed
point, the multipliers are those of F o F over the cycle (``period`` 2; ``per_step_radius`` the
spectral radius to the power 1/period). A one-step map holds no offset estimate (the deadbeat's
x+ bias starts at zero in each of its runs). Section coordinates: the post-impact state (rad, m,
rad/s, m/s).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ballwalk_sim.analysis.ball_walker_mujoco_reset import MUJOCO_POINT, point_setup
from ballwalk_sim.analysis.ball_walker_validation import CASES, OperatingPoint
from ballwalk_sim.analysis.floquet import FloquetResult, linear_map_multipliers
from ballwalk_sim.analysis.floquet_ball_walker import BALL_WALKER_LABELS
from ballwalk_sim.analysis.floquet_ball_walker_contact import NEWTON_TOL
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_options import STATE_NAMES
from ballwalk_sim.sim.ball_walker_setup import Setup
from ballwalk_sim.sim.ball_walker_step_map import DELTA as MAP_DELTA
from ballwalk_sim.sim.result import OK
from ballwalk_sim.theory.ball_walker.reset_identified import (
    DEADBEAT_REG,
    IDENTIFIED_RESETS,
    SERVO_QC,
    IdentifiedStep,
)

# The map has small jumps (a start change of 5e-4 m/s in ldot moved the touchdown by a physics
# step: x+ jumped, a central difference at that step gave a multiplier of 202; measured), so
# its Jacobian is the least-squares slope over start offsets OFFSETS x DELTA per coordinate,
# DELTA three times the reset-off step map's (rad, m, rad/s, m/s)
DELTA = 3.0 * MAP_DELTA
OFFSETS = (-3.0, -2.0, -1.0, 1.0, 2.0, 3.0)
PERIOD_TOL = 1e-3  # max |F(F(x)) - x| (section units) at which x is on a 2-cycle


class ResetStepMap:
    """x -> x+ of one nominal MuJoCo contact step of ``setup`` (its reset on or off) from
    the post-impact start x, noise off."""

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self.opts = dataclasses.replace(setup.options, steps=1, noise_sigma=0.0, push=None)
        self.x0 = np.asarray(setup.theory.x0, float)
        self.evaluations = 0

    def __call__(self, x: np.ndarray) -> np.ndarray | None:
        d = np.asarray(x, float) - self.x0
        offset = {n: float(v) for n, v in zip(STATE_NAMES, d) if v != 0.0}
        opts = dataclasses.replace(self.opts, init_perturbation=offset)
        self.evaluations += 1
        r = BallWalkerRun(self.setup.plant, self.setup.theory, opts).run()
        if r.status != OK or not r.steps or r.steps[0].x_plus is None:
            return None
        return np.asarray(r.steps[0].x_plus, float)

    def jacobian(
        self, x: np.ndarray, delta: np.ndarray = DELTA, offsets: tuple = OFFSETS
    ) -> np.ndarray:
        """dF/dx (8x8): per coordinate k the least-squares slope of F over the starts
        x + o delta_k e_k, o in ``offsets`` (NaN columns where a step fails)."""
        J = np.full((8, 8), np.nan)
        for k in range(8):
            t = np.asarray(offsets, float) * delta[k]
            ys = [self(x + tk * np.eye(8)[k]) for tk in t]
            if all(y is not None for y in ys):
                J[:, k] = np.polyfit(t, np.array(ys), 1)[0]
        return J

    def fixed_point(self, x: np.ndarray, iters: int) -> tuple[np.ndarray, list[float]]:
        """The fixed point by iterating the (contracting) map from x: x <- F(x), at most
        ``iters`` times, stopping at max |F(x) - x| < NEWTON_TOL. (Newton with a central
        difference Jacobian went astray on the map's jumps: residual 0.02 -> 0.26, measured.)"""
        history: list[float] = []
        for _ in range(iters):
            fx = self(x)
            if fx is None:
                raise BallwalkError("a contact step with the reset fails near the orbit")
            history.append(float(np.max(np.abs(fx - x))))
            x = fx
            if history[-1] < NEWTON_TOL:
                break
        return x, history


def predicted_closed_loop(step: IdentifiedStep, reg: float = DEADBEAT_REG) -> np.ndarray:
    """dx+'/dx of the identified model under the deadbeat's unconstrained law
    v = -(Gs' P Gs + reg I)^-1 Gs' P (J dx + r0): (I - Gs (Gs' P Gs + reg I)^-1 Gs' P) J."""
    Gs, P = step.G[:, SERVO_QC], step.cost_to_go(reg)
    gain = np.linalg.solve(Gs.T @ P @ Gs + reg * np.eye(Gs.shape[1]), Gs.T @ P)
    return (np.eye(8) - Gs @ gain) @ step.J


def reset_floquet(
    reset_model: str = "mujoco-deadbeat",
    point: OperatingPoint = MUJOCO_POINT,
    iters: int = 12,
    half_step: bool = True,
) -> FloquetResult:
    """The contact gait's MuJoCo multipliers with the identified reset on (module docstring),
    its reset-off multipliers and the identified model's predicted ones in ``extra``;
    half_step: also the Jacobians with half the step (the finite-difference error; False: J's
    own in their place).
    BallwalkError (one line) when a step fails or the reset model is not an identified one."""
    if reset_model not in IDENTIFIED_RESETS:
        raise BallwalkError(
            f"the contact Floquet map with the reset on needs --reset-model "
            f"{' or '.join(IDENTIFIED_RESETS)}, not {reset_model}"
        )
    on = ResetStepMap(point_setup(point, CASES[0], True, 1, 0, reset_model))
    off = ResetStepMap(point_setup(point, CASES[0], False, 1, 0, reset_model))
    plan = on.setup.theory.plan
    x, history = on.fixed_point(on.x0, iters)
    # the orbit's points: a fixed point, or a 2-cycle x -> F(x) -> x (measured on the plan at
    # 0.09 rad/s: the iteration alternates, max |F(x) - x| 0.055, |F(F(x)) - x| < 1e-4)
    points = [x]
    if history[-1] >= NEWTON_TOL:
        fx = on(x)
        ffx = None if fx is None else on(fx)
        if ffx is None or np.max(np.abs(ffx - x)) > PERIOD_TOL:
            raise BallwalkError(
                f"the contact step map with the reset on has no fixed point or 2-cycle near "
                f"the plan (x <- F(x) ends at max|F(x) - x| {history[-1]:.3g})"
            )
        points.append(fx)

    def monodromy(m: ResetStepMap, delta: np.ndarray) -> np.ndarray:
        M = np.eye(8)
        for pt in points:  # d(F o ... o F)/dx = J(x_p) ... J(x_1)
            M = m.jacobian(pt, delta) @ M
        return M

    J, J_off = monodromy(on, DELTA), monodromy(off, DELTA)
    J_half = monodromy(on, DELTA / 2) if half_step else J
    J_off_half = monodromy(off, DELTA / 2) if half_step else J_off
    if not all(np.all(np.isfinite(m)) for m in (J, J_half, J_off, J_off_half)):
        raise BallwalkError("a contact step near the fixed point fails (no Jacobian)")
    step = on.setup.theory.identified
    period = len(points)
    mult, mult_half = linear_map_multipliers(J), linear_map_multipliers(J_half)
    closed = np.linalg.matrix_power(predicted_closed_loop(step), period)
    pred = linear_map_multipliers(closed)

    def per_step(m: np.ndarray) -> float:
        return float(np.max(np.abs(m))) ** (1.0 / period)

    extra = {
        "swing": "contact",
        "variant": point.variant,
        "reset": True,
        "reset_model": reset_model,
        "plan_model": "mujoco",
        "speed": plan.speed,
        "step_time": point.step_time,
        "plan_x0": on.x0,
        "plan_qc_minus": on.setup.theory.qc_minus,
        "fixed_point_minus_plan_x0": x - on.x0,
        "period": period,
        "cycle_minus_plan_x0": [pt - on.x0 for pt in points],
        "per_step_radius": per_step(mult),
        "iteration_residuals": history,
        "multipliers_half_delta": mult_half,
        "multipliers_fd_change": float(np.max(np.abs(np.abs(mult) - np.abs(mult_half)))),
        "mujoco_evaluations": on.evaluations + off.evaluations,
        "map": f"MuJoCo step map (contact swing, reset {reset_model} on, plan held)",
        "reset_off": {
            "model": "the same MuJoCo step, reset off",
            "multipliers": linear_map_multipliers(J_off),
            "multipliers_half_delta": linear_map_multipliers(J_off_half),
            "spectral_radius": float(np.max(np.abs(linear_map_multipliers(J_off)))),
            "per_step_radius": per_step(linear_map_multipliers(J_off)),
            "jacobian": J_off,
        },
        "prediction": {
            "model": "identified step x+ = x+* + J dx + G dqc- under the deadbeat's "
            "unconstrained law",
            "multipliers": pred,
            "spectral_radius": float(np.max(np.abs(pred))),
            "per_step_radius": per_step(pred),
            "open_loop_multipliers": linear_map_multipliers(step.J),
        },
    }
    return FloquetResult(
        list(BALL_WALKER_LABELS),
        x,
        history[-1],
        max(len(history) - 1, 0),
        DELTA,
        J,
        mult,
        float(np.max(np.abs(J - J_half))),
        extra,
    )
