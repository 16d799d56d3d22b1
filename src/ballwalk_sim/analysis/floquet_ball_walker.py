"""The ball walker's MuJoCo return map at the impact section (kinematic swing) and its Floquet
multipliers beside the linear model's (Y. Zheng and K. Yamane, "Optimization and Control of
Cyclic Biped Locomotion on a Rolling Ball": linear model (1), collision model (17)-(29),
swing-leg reset of Section V)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ballwalk_sim.analysis.floquet import (
    FloquetResult,
    as_many,
    floquet,
    jacobian,
    linear_map_multipliers,
)
from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_options import STATE_NAMES
from ballwalk_sim.sim.ball_walker_setup import run_linear, setup_for
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.linear_walk import touchdown_impact, zoh

BALL_WALKER_LABELS = [
    "theta0",
    "theta1",
    "theta2",
    "l",
    "theta0dot",
    "theta1dot",
    "theta2dot",
    "ldot",
]
# finite-difference steps: rad, rad, rad, m, then rad/s, rad/s, rad/s, m/s
BALL_WALKER_DELTA = (1e-4, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3)


def ball_walker_scenario(
    speed: float = 0.2,
    reset: bool = True,
    params: dict[str, float] | None = None,
    controller: str | None = None,
    step_time: float = 0.5,
):
    """The scenario whose limit cycle the ball-walker Floquet analysis linearizes: the MuJoCo
    walker in ``kinematic`` swing mode on the paper-literal (unbounded-qc-) plan, step time
    ``step_time`` (s; the paper's 0.5), no noise, no push, and the paper's reset (no speed
    correction: its window of past roll biases is a state outside the section, so the map
    would not be a function of x+)."""

    return Scenario(
        "ball-walker",
        steps=1,
        params=dict(params or {}),
        controller=controller,
        options={
            "swing": "kinematic",
            "bounded": False,
            "speed": float(speed),
            "step_time": float(step_time),
            "reset": bool(reset),
            "speed_correction": False,
        },
    )


class BallWalkerSection:
    """MuJoCo's return map of the ball walker at the impact section (kinematic swing mode).

    Section: the impact, at the walker's clock t = T after the previous one (the step is
    time-based, so the section fixes the phase, not a state coordinate). Section coordinates:
    the new stance leg's post-impact linear state x+ = (theta0, theta1, theta2, l and rates;
    rad, m, rad/s, m/s) as the walker's observer reads it. theta0 is the new foot's own
    coordinate (its contact angle on the cylinder minus theta1), re-zeroed at each step by
    the support exchange, so it is a genuine coordinate and stays in the section; what the
    section drops are the symmetries (the cylinder's horizontal position and rotation angle,
    the torso's absolute angle) and the massless swing leg (its path is re-planned from the
    support exchange every step). One evaluation = the walker's own ``BallWalkerRun.run`` for
    one step from a fresh placement at x (``init_perturbation`` = x - plan x0): single support
    under the LQR law with real contacts, then the collision model (and the Section V reset
    when on) at t = T, and the observer's x+ of the new stance leg.
    """

    def __init__(self, scenario) -> None:

        setup = setup_for(scenario)
        opts = setup.options
        if opts.swing != "kinematic" or opts.speed_correction or opts.noise_sigma > 0:
            raise NoGaitError("the ball-walker section map needs kinematic swing, no noise")
        self.opts = replace(opts, steps=1, push=None, init_perturbation={})
        self.setup = replace(setup, options=self.opts)
        self.plant = setup.plant
        self.theory = setup.theory
        if self.theory.x0 is None:
            raise NoGaitError(getattr(self.theory.plan, "message", "") or "no exact cyclic gait")
        self.x0 = np.asarray(self.theory.x0, dtype=float)
        self.evaluations = 0

    def run_one(self, x: np.ndarray):
        """One MuJoCo step from the post-impact state x (a RolloutResult)."""

        pert = {name: float(x[i] - self.x0[i]) for i, name in enumerate(STATE_NAMES)}
        opts = replace(self.opts, init_perturbation=pert)
        self.evaluations += 1
        return BallWalkerRun(self.plant, self.theory, opts).run()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x+ of step k -> x+ of step k + 1 (NaN where the step fails)."""
        res = self.run_one(np.asarray(x, dtype=float))
        if res.status != "ok" or not res.steps or res.steps[0].x_plus is None:
            return np.full(8, np.nan)
        return np.asarray(res.steps[0].x_plus, dtype=float)


class LinearBallWalkerSection:
    """The same return map on the paper's linear model (``walk_linear`` for one step from x):
    exact ZOH single support under the LQR law (eq. (1)), then the same touchdown (Section V
    reset or the plan's qc-) and the plant's collision map (17)-(29)."""

    def __init__(self, mj: BallWalkerSection) -> None:
        self.mj = mj

    def walk(self, x: np.ndarray):

        return run_linear(self.mj.setup, x_init=np.asarray(x, dtype=float))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        res = self.walk(x)
        if res.status != "ok" or res.steps[0].x_plus is None:
            return np.full(8, np.nan)
        return np.asarray(res.steps[0].x_plus, dtype=float)

    def stance_transition(self) -> np.ndarray:
        """Exact single-support map x- = Phi_d x+ of the sampled LQR loop (8x8): the ZOH
        discretization (Ad, Bd) over one control period, (Ad - Bd K)^(T / period)."""

        th = self.mj.theory
        h = th.period
        lm = linear_model(th.p_plant)
        Ad, Bd = zoh(lm.A, lm.B, h)
        n = round(th.plan.step_time / h)
        return np.linalg.matrix_power(Ad - Bd @ th.K, n)

    def chain_rule_jacobian(self, x_star: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """dP/dx at x* by the chain rule: the exact Phi_d times the central-difference
        Jacobian of the touchdown + impact map (x-, x_start) -> x+ (the reset reads x_start's
        rates in (40)): J = D_1 g Phi_d + D_2 g."""

        th, o = self.mj.theory, self.mj.opts
        phi = self.stance_transition()
        x_minus = phi @ x_star

        def g(z: np.ndarray) -> np.ndarray:
            err, imp = touchdown_impact(
                th.p_plant, th.p_nom, th.plan, th.K, th.cspec, z[:8], z[8:], o.reset, o.bounded
            )
            if err is not None or imp is None:
                return np.full(8, np.nan)
            return np.asarray(imp.x_plus, dtype=float)

        z = np.concatenate([x_minus, x_star])
        D = jacobian(as_many(g, False), z, np.concatenate([delta, delta]))
        return D[:, :8] @ phi + D[:, 8:]


def ball_walker_floquet(
    scenario,
    delta: Sequence[float] = BALL_WALKER_DELTA,
    max_iter: int = 3,
    linear: bool = True,
) -> FloquetResult:
    """Floquet multipliers of the MuJoCo ball walker's limit cycle (kinematic swing mode,
    impact section) beside the linear model's: the same finite-difference multipliers of
    ``walk_linear``'s step map at its own fixed point, and the chain-rule ones (exact Phi_d,
    finite-difference touchdown/impact map). Both fixed points start from the plan's x0."""
    section = BallWalkerSection(scenario)
    d = np.asarray(delta, dtype=float)
    res = floquet(
        section, section.x0, labels=BALL_WALKER_LABELS, delta=d, tol=1e-9, max_iter=max_iter
    )
    o = section.opts
    res.extra.update(
        {
            "variant": o.variant,
            "impact_model": o.impact_model,
            "swing_mass": o.swing_mass,
            "swing": o.swing,
            "reset": o.reset,
            "speed": o.speed,
            "step_time": o.step_time,
            "bounded_plan": o.bounded,
            "plan_x0": section.x0,
            "fixed_point_minus_plan_x0": res.fixed_point - section.x0,
            "mujoco_evaluations": section.evaluations,
        }
    )
    if linear:
        res.extra["prediction"] = ball_walker_prediction(section, d)
    return res


def ball_walker_prediction(section: BallWalkerSection, delta: np.ndarray) -> dict:
    """The linear model's multipliers of the same return map (finite differences at its own
    fixed point, with the same delta; and the chain-rule Jacobian), and Phi_d's alone."""
    lin = LinearBallWalkerSection(section)
    fd = floquet(lin, section.x0, labels=BALL_WALKER_LABELS, delta=delta, tol=1e-12, max_iter=5)
    J = lin.chain_rule_jacobian(fd.fixed_point, delta)
    chain = linear_map_multipliers(J)
    rs = section.theory.cspec.reset
    return {
        "model": "linear model (1) + collision map (walk_linear, one step)",
        # the reset aims (39)-(40) at (1 - k) times the measured CoM / rate error: with the
        # impact placing the leg where the reset asks, 1 - k_p and 1 - k_s are multipliers
        "reset_gain_multipliers": [1.0 - rs.k_p, 1.0 - rs.k_s] if section.opts.reset else None,
        "multipliers": fd.multipliers,
        "spectral_radius": fd.spectral_radius,
        "fixed_point": fd.fixed_point,
        "residual": fd.residual,
        "fd_error": fd.fd_error,
        "multipliers_fd_change": fd.extra["multipliers_fd_change"],
        "jacobian": fd.jacobian,
        "multipliers_chain_rule": chain,
        "spectral_radius_chain_rule": float(np.max(np.abs(chain))),
        "chain_rule_minus_fd": float(np.max(np.abs(J - fd.jacobian))),
        "stance_multipliers": linear_map_multipliers(lin.stance_transition()),
    }
