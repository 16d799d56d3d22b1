"""The controller's nominal model of the ball walker: parameters, LQR gain, Phi(T) and the plan.

What a MuJoCo run or a linear walk receives from theory and plan (Yu Zheng and Katsu Yamane,
"Optimization and Control of Cyclic Biped Locomotion on a Rolling Ball"): the nominal
parameters (the unmodified model or the named variant), the plant's parameters (with any
``--param`` model error), the controller spec, K of the LQR balance law (3), the closed loop's
transition Phi(T) of the linear model (1)-(2) and the cyclic gait (33) to walk.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.gait import GaitPlan
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition, design_lqr
from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.reset import RESET_MODELS, StepPredictor
from ballwalk_sim.theory.ball_walker.reset_identified import IdentifiedStep
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

# the model gait (33) is cyclic on: the paper's linear model, the rigid nonlinear single-support
# model, or MuJoCo's contact step itself (sim.ball_walker_mujoco_plan; the stance end state is
# then predicted by the nonlinear step, as for "nonlinear")
PLAN_MODELS = ("linear", "nonlinear", "mujoco")


@dataclass(frozen=True)
class Theory:
    """The controller's nominal model and what it derives: K, Phi(T), the plan.

    ``x0``/``qc_minus`` are the plan's best exact optimum (None when the plan has none);
    ``plan`` is None only for single-step checks that walk from a given state.
    """

    p_nom: BallWalkerParams  # nominal model (the unmodified MJCF or the variant)
    p_plant: BallWalkerParams  # the (possibly perturbed) plant
    cspec: BallWalkerSpec
    K: np.ndarray  # LQR gain of eq. (3), u = -K x
    plan: GaitPlan | None
    x0: np.ndarray | None  # the plan's initial state (best exact optimum), rad, m, rad/s, m/s
    qc_minus: np.ndarray | None  # its pre-impact swing velocity [xdot, ydot, alphadot, ...]
    phi_T: np.ndarray  # Phi(T) of the nominal closed loop
    plan_model: str = "linear"  # model the plan is cyclic on: PLAN_MODELS
    step_time: float = 0.5  # s
    period: float = 1e-3  # s, control period of the nonlinear prediction (zero-order hold)
    # the step model of the Section V reset's prediction: "linear" (the paper's Phi) or
    # "nonlinear" (the rigid nonlinear step linearized about the planned orbit, reset.py) or
    # "mujoco" / "mujoco-deadbeat" (the nominal MuJoCo contact step identified about the plan's
    # orbit, ``identified``: Section V on it / the step-to-step fallback, reset_identified)
    reset_model: str = "linear"
    identified: IdentifiedStep | None = None  # sim.ball_walker_mujoco_reset (reset_model mujoco)

    @cached_property
    def reset_predictor(self) -> StepPredictor:
        """The reset's step model (``reset_model``) about the plan's x0."""
        if self.reset_model != "nonlinear" or self.x0 is None:  # the identified: unused
            return StepPredictor.linear(self.p_nom, self.K, self.step_time)
        return StepPredictor.nonlinear(self.p_nom, self.K, self.step_time, self.x0, self.period)

    def end_state(self, x: np.ndarray) -> np.ndarray:
        """The stance leg's predicted state one step time T after x, by the plan's model:
        Phi(T) x (linear) or the nonlinear single-support step (nominal model, u = -K x;
        plan models nonlinear and mujoco). The identified resets keep it for the touchdown
        pose and the servo: the plan's orbit is walked, and identified, with it."""
        if self.plan_model == "linear":
            return self.phi_T @ x
        return step_flow(self.p_nom, self.K, x, self.step_time, self.period, deriv=False).xf


def build_theory(
    p_nom: BallWalkerParams,
    p_plant: BallWalkerParams,
    cspec: BallWalkerSpec,
    plan: GaitPlan | None,
    *,
    step_time: float,
    control_period: float,
    plan_model: str = "linear",
    x0: np.ndarray | None = None,
    reset_model: str = "linear",
) -> Theory:
    """K (LQR, nominal model), Phi(T) and the plan's best optimum bundled for a run.

    ``x0`` overrides the plan's initial state (a check from a given state, no plan)."""
    K = design_lqr(p_nom, cspec)
    lm = linear_model(p_nom)
    phi_T = closed_loop_transition(lm.A, lm.B, K, step_time)
    best = None if plan is None else plan.best
    qc = None
    if x0 is not None:
        x0 = np.asarray(x0, float)
        qc = np.zeros(5)
    elif best is not None:
        x0, qc = np.asarray(best.x0, float), np.asarray(best.qc_minus, float)
    if reset_model not in RESET_MODELS:
        raise ValueError(f"reset model must be one of {RESET_MODELS}, got '{reset_model}'")
    return Theory(
        p_nom,
        p_plant,
        cspec,
        K,
        plan,
        x0,
        qc,
        phi_T,
        plan_model,
        step_time,
        control_period,
        reset_model,
    )
