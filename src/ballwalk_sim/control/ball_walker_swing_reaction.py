"""The real swing foot's reaction on the ball walker's stance chain, predicted on the nominal
model, and the stance feed-forward that compensates it (contact swing, option
``swing_compensation``).

Zheng & Yamane's single-support model has a massless swing leg; the contact swing's servoed
swing foot (m1, I1 at its ankle) is real. It acts on the lump at the hip with the force
F = m1 (g - a_S) and the torque tau = (r x F) - I1 alphaddot_w (r: foot CoM from the hip,
a_S its acceleration, alpha_w its angle), i.e. the generalized force

    Q = J_M^T F + J_b tau   on theta = [theta0, theta1, theta2, l]

(J_M, J_b: the nominal Jacobians of the lump point and angle, ``dynamics.jacobians``).
The compensation ``actuated`` (the controller knows the swing path it commands, the servo's
reference, and the nominal model): at each step's start Q(s) is predicted along the stance
leg's nominal closed-loop path Phi(s) x(0) and the servo's reference, and the stance law
u = -K x (eq. (3)) gets the feed-forward u_ff(s) = -[Q_theta2(s), Q_l(s)] (ankle torque,
leg force): the reaction's generalized force on the actuated coordinates is cancelled.

What it cannot do: cancel the unactuated part Q_theta0, Q_theta1 (no actuator acts on the
cylinder roll or on the foot's roll on it: the swing foot moves the whole walker's centre of
mass), or see a reaction the nominal model does not have (a plant m1 other than the nominal).
Measured (contact mode, long-sole, T 0.6 s, 0.05 rad/s, rigid-lump): the mean of Q over a
step is about -8 N m on theta0 and -33 N on l (the prediction within 10 % of MuJoCo's
cfrc_int); cancelling the whole reaction (a diagnostic xfrc_applied on the lump, not
realizable) brings the speed from 0.09 to 1.00 of the plan, this feed-forward to 0.12: the
speed is lost through the unactuated part (README, ball walker, contact mode).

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

SWING_COMPENSATIONS = ("none", "actuated")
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
    """The swing foot's reaction Q(s) over one step (nominal model p, LQR K, step time T),
    predicted for the swing path the servo commands (``reaction``)."""

    p: BallWalkerParams
    K: np.ndarray
    T: float
    samples: int = SAMPLES

    @cached_property
    def _grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Times s_k (s) and the closed-loop transitions Phi(s_k) (n, 8, 8)."""
        lm = linear_model(self.p)
        s = np.linspace(0.0, self.T, self.samples)
        return s, np.array([closed_loop_transition(lm.A, lm.B, self.K, t) for t in s])

    def reaction(
        self, x_start: np.ndarray, servo: SwingReference, t_start: float, geo: SwingGeometry
    ) -> tuple[np.ndarray, np.ndarray]:
        """Times (s into the step) and the predicted Q(s) (n, 4) of the step that starts at
        time ``t_start`` in state ``x_start`` with the servo's reference as the swing path (the
        stance leg on its nominal closed-loop path Phi(s) x_start)."""
        s, phi = self._grid
        theta = (phi @ np.asarray(x_start, float))[:, :4]
        q = np.array([servo.reference(t_start + sk)[0] for sk in s])
        foot, alpha, hip = swing_foot_path(self.p, theta, q, geo)
        F, tau = hip_wrench(self.p, foot, alpha, hip, s)
        return s, generalized_force(self.p, theta, F, tau)


def feedforward_table(
    predictor: SwingReactionPredictor,
    mode: str,
    x_start: np.ndarray,
    servo: SwingReference,
    t_start: float,
    geo: SwingGeometry,
) -> np.ndarray:
    """The stance feed-forward [tau2 (N m), f (N)] of compensation ``mode`` at the predictor's
    time samples (``SAMPLES`` over [0, T] from t_start, spacing T / (SAMPLES - 1))."""
    if mode == "actuated":
        _, Q = predictor.reaction(x_start, servo, t_start, geo)
        return -Q[:, 2:4].copy()
    raise ValueError(f"swing compensation must be one of {SWING_COMPENSATIONS}, not {mode!r}")
