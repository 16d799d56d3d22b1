"""The real swing foot's reaction on the ball walker's stance chain, predicted on the nominal
model, and the reset's step prediction corrected by it (contact swing, option
``swing_compensation``).

Zheng & Yamane's single-support model has a massless swing leg; the contact swing's servoed
swing foot (m1, I1 at its ankle) is real. It acts on the lump at the hip with the force
F = m1 (g - a_S) and the torque tau = (r x F) - I1 alphaddot_w (r: foot CoM from the hip,
a_S its acceleration, alpha_w its angle), i.e. the generalized force

    Q = J_M^T F + J_b tau   on theta = [theta0, theta1, theta2, l]

(J_M, J_b: the nominal Jacobians of the lump point and angle, ``dynamics.jacobians``).
Measured in MuJoCo (contact mode, long-sole, T 0.6 s): its mean over a step is about
-6 N m on theta0 (the cylinder roll: unactuated) and -32 N on l, and a stance-actuator
feed-forward cancelling its actuated part Q[2:4] (or its effect on the stance accelerations
in least squares) does not bring the speed back, because what slows the walk is the
unactuated part (the whole walker's centre of mass carried by a foot that swings forward).

What this module does instead ("predict"): the controller knows the swing path it commands
(the servo's reference) and the nominal model, so it predicts Q(s) over the step and adds its
effect to the reset's step prediction (the closed loop xdot = (A - B K) x + [0; M^-1 Q]):

    x(T) = Phi(T) x(0) + dx,   dx = int_0^T Phi(T - s) [0; M^-1 Q(s)] ds

for this step's pre-impact state and, the gait being cyclic, as the affine term of the next
step's roll in the speed constraint (36): the reset (Section V) then chooses qc- so that the
walk keeps its speed. What it cannot do: cancel the reaction during the step (the unactuated
theta0/theta1 part has no actuator), or see a reaction the nominal model does not have (a
plant m1 other than the nominal one).

Frames: the paper's (x forward, y up, clockwise angles positive) = MuJoCo (x, z, about +y).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from ballwalk_sim.theory.ball_walker.dynamics import jacobians, linear_model, positions
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams

SWING_COMPENSATIONS = ("none", "predict")
SAMPLES = 121  # time samples of the step for the prediction (5 ms at T = 0.6 s)


class SwingReference(Protocol):
    """What the prediction needs of the swing servo: its reference at time t (s)."""

    t0: float
    t1: float

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class SwingGeometry:
    """How the swing joints map to the swing leg: world leg angle b_w = b + q_hip - hip_lock,
    leg change l_w = leg_sign q_slide, ankle angle theta2_w = ankle_sign q_ankle."""

    hip_lock: float
    leg_sign: float
    ankle_sign: float


def swing_foot_path(
    p: BallWalkerParams, theta: np.ndarray, q: np.ndarray, geo: SwingGeometry
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The swing foot's CoM (its ankle) and angle alpha_w, and the hip (lump point), for
    stance configurations ``theta`` (n, 4) and swing joints ``q`` (n, 3) (nominal lengths)."""
    n = len(theta)
    hip = np.empty((n, 2))
    foot = np.empty((n, 2))
    alpha = np.empty(n)
    for k in range(n):
        pos = positions(p, theta[k])
        b_w = pos["b"] + q[k, 0] - geo.hip_lock
        L = p.L0 + geo.leg_sign * q[k, 1]
        hip[k] = pos["pM"]
        foot[k] = pos["pM"] - L * np.array([np.sin(b_w), np.cos(b_w)])
        alpha[k] = b_w - geo.ankle_sign * q[k, 2]
    return foot, alpha, hip


def hip_wrench(
    p: BallWalkerParams, foot: np.ndarray, alpha: np.ndarray, hip: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The swing foot's force (n, 2; N) and torque about the hip (n; N m, clockwise) on the
    lump along a sampled path (times ``s``, s): F = m1 (g - a_S), tau = r x F - I1 alphaddot."""
    acc = np.gradient(np.gradient(foot, s, axis=0, edge_order=2), s, axis=0, edge_order=2)
    add = np.gradient(np.gradient(alpha, s, edge_order=2), s, edge_order=2)
    F = p.m1 * (np.array([0.0, -p.g]) - acc)
    r = foot - hip
    tau = r[:, 1] * F[:, 0] - r[:, 0] * F[:, 1] - p.I1 * add
    return F, tau


def generalized_force(
    p: BallWalkerParams, theta: np.ndarray, F: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """Q = J_M^T F + J_b tau (n, 4) on [theta0, theta1, theta2, l] at configurations theta."""
    out = np.empty((len(theta), 4))
    for k in range(len(theta)):
        J = jacobians(p, theta[k])
        out[k] = J["M"].T @ F[k] + J["b"] * tau[k]
    return out


@dataclass(frozen=True)
class SwingReactionPredictor:
    """The swing reaction's effect dx on the stance end state (nominal model p, LQR K, step
    time T): ``offset`` for one step's commanded swing path from its start state."""

    p: BallWalkerParams
    K: np.ndarray
    T: float
    samples: int = SAMPLES

    @cached_property
    def _grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times s_k (s), the closed-loop transitions Phi(s_k) (n, 8, 8) and the trapezoid
        weights times Phi(T - s_k) [0; M^-1] (n, 8, 4)."""
        lm = linear_model(self.p)
        s = np.linspace(0.0, self.T, self.samples)
        phi = np.array([closed_loop_transition(lm.A, lm.B, self.K, t) for t in s])
        w = np.full(self.samples, s[1] - s[0])
        w[[0, -1]] *= 0.5
        inject = np.zeros((8, 4))
        inject[4:] = np.linalg.inv(lm.M)
        gain = np.array([wk * phi[-1 - k] @ inject for k, wk in enumerate(w)])
        return s, phi, gain

    def reaction(
        self, x_start: np.ndarray, servo: SwingReference, t_start: float, geo: SwingGeometry
    ) -> tuple[np.ndarray, np.ndarray]:
        """Times (s into the step) and the predicted Q(s) (n, 4) of the step that starts at
        time ``t_start`` in state ``x_start`` with the servo's reference as the swing path (the
        stance leg on its nominal closed-loop path Phi(s) x_start)."""
        s, phi, _ = self._grid
        theta = (phi @ np.asarray(x_start, float))[:, :4]
        q = np.array([servo.reference(t_start + sk)[0] for sk in s])
        foot, alpha, hip = swing_foot_path(self.p, theta, q, geo)
        F, tau = hip_wrench(self.p, foot, alpha, hip, s)
        return s, generalized_force(self.p, theta, F, tau)

    def offset(
        self, x_start: np.ndarray, servo: SwingReference, t_start: float, geo: SwingGeometry
    ) -> np.ndarray:
        """dx = int_0^T Phi(T - s) [0; M^-1 Q(s)] ds (8,), the swing reaction's share of the
        stance state at T."""
        _, Q = self.reaction(x_start, servo, t_start, geo)
        return np.einsum("kij,kj->i", self._grid[2], Q)


@dataclass(frozen=True)
class OffsetPredictor:
    """A reset step predictor (``reset.StepPredictor``'s interface) with the swing reaction's
    share dx added: to this step's end state and, the gait being cyclic, to the next step's
    affine term (x(T) = c + dx + A x(0))."""

    base: object
    dx: np.ndarray

    def affine(self, t_now: float) -> tuple[np.ndarray, np.ndarray]:
        A, c = self.base.affine(t_now)
        return A, c + self.dx

    def end_state(self, x_now: np.ndarray, t_now: float) -> np.ndarray:
        return self.base.end_state(x_now, t_now) + self.dx
