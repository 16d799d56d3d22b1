"""The ball walker's swing-leg touchdown: the Section V reset (Yu Zheng and Katsu Yamane,
"Optimization and Control of Cyclic Biped Locomotion on a Rolling Ball") or, with the reset
off, the plan's pre-impact swing velocity and an IK touchdown pose.

The controller's half of a support exchange, on the nominal model only: from the measured
stance state it decides the swing leg's touchdown configuration theta_c and pre-impact swing
velocity qc- (what the collision model then applies to the plant). Used by the native MuJoCo
run (``sim.ball_walker``) and by the environment policy (``policies.BallWalkerLQR``), so both
plan the same touchdown from the same state.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass

import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.theory.ball_walker.dynamics import com_position, linear_model
from ballwalk_sim.theory.ball_walker.gait import GaitPlan
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition
from ballwalk_sim.theory.ball_walker.nominal import Theory
from ballwalk_sim.theory.ball_walker.reset import ResetResult, inverse_kinematics, swing_reset
from ballwalk_sim.theory.ball_walker.reset_identified import IDENTIFIED_RESETS

BIAS_WINDOW = 5  # steps averaged by the reset's speed correction


@dataclass(frozen=True)
class SwingPlan:
    """The touchdown for one impact: pose theta_c, pre-impact swing velocity qc-, and the
    reset's prediction (reset on); ``error`` when it could not be planned."""

    theta_c: np.ndarray | None
    qc_minus: np.ndarray | None
    predicted_x_plus: np.ndarray | None
    reset_status: str
    reset_wall_s: float
    error: str | None = None


class TouchdownPlanner:
    """Touchdown of each impact from the nominal theory (K, Phi(T), the plan).

    step_time: T (s); reset: Section V on (else the plan's qc- and an IK pose);
    reset_bounded: qc-/impulse bounds in the reset (None: as the plan); speed_correction: the
    reset's speed lowered by the mean measured roll bias of the last ``BIAS_WINDOW`` steps.
    """

    def __init__(
        self,
        theory: Theory,
        step_time: float,
        reset: bool = True,
        reset_bounded: bool | None = None,
        speed_correction: bool = False,
    ) -> None:
        self.th = theory
        self.step_time = step_time
        self.reset = reset
        self.reset_bounded = reset_bounded
        self.speed_correction = speed_correction
        self.roll_bias: list[float] = []
        # the identified resets: x+ measured minus the x+ they predicted, per step; the median
        # of the last BIAS_WINDOW is added to their prediction (offset-free: a model error's
        # persistent x+ offset; the median passes over a single odd impact)
        self.x_plus_bias: list[np.ndarray] = []
        self._predicted_x_plus: np.ndarray | None = None

    def note_roll(self, measured: float, predicted: float) -> None:
        """One finished single support: cylinder roll measured and predicted by the plan's
        model from the step's start state (rad); their difference feeds the speed
        correction."""
        self.roll_bias.append(measured - predicted)

    def plan(self, x_now: np.ndarray, t_in_step: float, x_step_start: np.ndarray) -> SwingPlan:
        """Touchdown configuration theta_c and pre-impact swing velocity qc- for this impact.

        Reset on: Section V (``swing_reset``: IK (34)-(35), QP (41)) with the nominal model from
        the measured state x_now at t_in_step into the step (the stance end state is predicted
        by Phi(T - t)). Reset off: the plan's qc- and the touchdown pose reached by IK from the
        plan's x0 (the leg must reach from the lump mass to the cylinder).
        """
        th = self.th
        T = self.step_time
        if self.reset:
            t0 = time.perf_counter()
            rr = self._reset(x_now, t_in_step, x_step_start)
            wall = time.perf_counter() - t0
            # "ok" or "ok (active-set enumeration after proxqp failure)": a solved QP (41),
            # as the linear walk accepts it (theory.ball_walker.linear_walk)
            if rr.status.startswith("ok") and np.all(np.isfinite(rr.qc_minus)):
                return SwingPlan(
                    np.asarray(rr.theta_c, float),  # the touchdown pose, IK (35)
                    np.asarray(rr.qc_minus, float),
                    np.asarray(rr.predicted_x_plus, float),
                    rr.status,
                    wall,
                )
            # as the linear walk: a failed reset ends the run (no silent fallback)
            return SwingPlan(None, None, None, str(rr.status), wall, f"reset failed: {rr.status}")
        if abs(t_in_step) < 1e-12:
            x_sf = th.end_state(np.asarray(x_now, float))
        elif abs(T - t_in_step) > 1e-12:
            lm_A = self._lm_AB
            x_sf = closed_loop_transition(lm_A[0], lm_A[1], th.K, T - t_in_step) @ x_now
        else:
            x_sf = np.asarray(x_now, float)
        rs = th.cspec.reset
        theta_c, _, ok = inverse_kinematics(
            th.p_nom,
            com_position(th.p_nom, x_sf[:4]),
            th.x0[:4],
            rs.ik_damping,
            rs.ik_tol,
            rs.ik_max_iter,
        )
        return SwingPlan(
            np.asarray(theta_c, float),
            np.asarray(th.qc_minus, float),
            None,
            "off",
            0.0,
            None if ok else "swing-leg IK failed",
        )

    def _reset(self, x_now: np.ndarray, t_in_step: float, x_step_start: np.ndarray) -> ResetResult:
        """Section V on the theory's reset model (``reset_model``): the rigid predictions
        (``swing_reset``) or the identified MuJoCo step (``identified_reset``, at the step's
        start only: the contact swing plans its touchdown there)."""
        th = self.th
        if th.reset_model in IDENTIFIED_RESETS:
            if th.identified is None or abs(t_in_step) > 1e-12:
                raise BallwalkError(f"--reset-model {th.reset_model}: no identified MuJoCo step")
            bounded = self.reset_bounded
            bounded = (th.plan is None or th.plan.bounded) if bounded is None else bounded
            if self._predicted_x_plus is not None:
                self.x_plus_bias.append(np.asarray(x_now, float) - self._predicted_x_plus)
            bias = np.median(self.x_plus_bias[-BIAS_WINDOW:], axis=0) if self.x_plus_bias else None
            reset = IDENTIFIED_RESETS[th.reset_model]
            pose = th.end_state(np.asarray(x_now, float))  # as the orbit was identified
            plan = self._reset_plan()
            rr = reset(th.p_nom, x_now, plan, th.cspec, th.identified, bounded, bias, pose)
            if np.all(np.isfinite(rr.qc_minus)):  # the model's own x+ (the bias's reference)
                self._predicted_x_plus = th.identified.post_impact(x_now, rr.qc_minus)
            return rr
        return swing_reset(
            th.p_nom,
            x_now,
            t_in_step,
            self._reset_plan(),
            th.K,
            th.cspec,
            x_step_start=x_step_start,
            bounded=self.reset_bounded,
            predictor=th.reset_predictor,
        )

    def _reset_plan(self) -> GaitPlan:
        """The plan the reset aims at; with speed correction, its speed lowered by the mean
        bias (measured roll - linear prediction) per step over the last steps."""
        plan = self.th.plan
        if not self.speed_correction or not self.roll_bias:
            return plan
        bias = float(np.mean(self.roll_bias[-BIAS_WINDOW:]))
        return dataclasses.replace(plan, speed=plan.speed - bias / self.step_time)

    @functools.cached_property
    def _lm_AB(self) -> tuple[np.ndarray, np.ndarray]:
        lm = linear_model(self.th.p_nom)
        return lm.A, lm.B
