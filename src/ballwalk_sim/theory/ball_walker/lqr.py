"""Balance law u = K (x* - x), x* = 0 (eq. (3)), designed per decoupled block.

The linear model is block-decoupled: (theta0..theta2, rates) is driven by tau2 only and
(l, ldot) by f only, so K is designed per block (a joint 8-pole design with the 2-input B gives
meaningless gains, spec). Closed loop xdot = (A - B K) x, eq. (4); x(t) = Phi(t) x0, eq. (5).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_continuous_are, solve_continuous_lyapunov
from scipy.signal import place_poles

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec, LQRSpec, load_controller_spec

THETA_IDX = np.array([0, 1, 2, 4, 5, 6])
L_IDX = np.array([3, 7])


def design_lqr(p: BallWalkerParams, spec: BallWalkerSpec | LQRSpec | None = None) -> np.ndarray:
    """K (2x8): row 0 gives tau2 (N m), row 1 the leg force f (N), from the nominal ``p``."""
    lq = spec.lqr if isinstance(spec, BallWalkerSpec) else (spec or load_controller_spec().lqr)
    lm = linear_model(p)
    A, B = lm.A, lm.B
    K = np.zeros((2, 8))
    blocks = ((THETA_IDX, 0, lq.poles_theta), (L_IDX, 1, lq.poles_l))
    for idx, col, poles in blocks:
        Ab = A[np.ix_(idx, idx)]
        Bb = B[idx, col : col + 1]
        if lq.method == "lqr":
            if len(lq.q) != 8 or len(lq.r) != 2 or min(lq.q) < 0 or min(lq.r) <= 0:
                raise BallwalkError("lqr weights: q needs 8 values >= 0 and r 2 values > 0")
            Qb = np.diag(np.asarray(lq.q, dtype=float)[idx])
            Rb = np.array([[float(lq.r[col])]])
            X = solve_continuous_are(Ab, Bb, Qb, Rb)
            Kb = np.linalg.solve(Rb, Bb.T @ X)
        elif lq.method == "place":
            if len(poles) != len(idx) or max(np.real(poles)) >= 0:
                raise BallwalkError(
                    f"pole placement needs {len(idx)} poles with negative real part, got {poles}"
                )
            Kb = place_poles(Ab, Bb, np.asarray(poles, dtype=float)).gain_matrix
        else:
            raise BallwalkError(f"lqr.method must be 'lqr' or 'place', got '{lq.method}'")
        K[col, idx] = Kb.ravel()
    return K


def closed_loop_matrix(p: BallWalkerParams, K: np.ndarray) -> np.ndarray:
    """A - B K of eq. (4)."""
    lm = linear_model(p)
    return lm.A - lm.B @ K


def closed_loop_transition(A: np.ndarray, B: np.ndarray, K: np.ndarray, t: float) -> np.ndarray:
    """Phi(t) = expm((A - B K) t), eq. (5) (8x8)."""
    return expm((A - B @ K) * float(t))


def torque_gramian(A: np.ndarray, B: np.ndarray, K: np.ndarray, T: float) -> np.ndarray:
    """W with x0^T W x0 = int_0^T tau2(t)^2 dt, tau2 = -K[0] Phi(t) x0 (exact).

    With Acl = A - B K Hurwitz, X solving Acl^T X + X Acl = -k^T k gives
    int_0^T Phi^T k^T k Phi dt = X - Phi(T)^T X Phi(T) (no cancellation, unlike Van Loan's
    block exponential with the fast -44 rad/s poles)."""
    Acl = A - B @ K
    k = K[0:1, :]
    X = solve_continuous_lyapunov(Acl.T, -(k.T @ k))
    Phi = expm(Acl * float(T))
    W = X - Phi.T @ X @ Phi
    return 0.5 * (W + W.T)
