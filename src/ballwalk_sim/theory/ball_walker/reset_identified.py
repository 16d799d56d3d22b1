"""Section V on the MuJoCo-identified step (``--reset-model mujoco``, contact swing).

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball", Section V: predict the stance leg's state at touchdown (here x- = c + A x_start, eq. (5)'s
role), place the swing leg there by IK (34)-(35), and choose the pre-impact swing velocity qc- by
the QP (41): min e_CoM (39) + e_state (40) subject to the next step's roll (36) and the qc-
bounds. In place of the rigid collision model (17)-(29), whose map from qc- to x+ is off MuJoCo's
soft impact with the real swing foot (measured: the reset then oscillates step to step and its QP
goes infeasible), the post-impact state is MuJoCo's contact step linearized about the plan's
orbit: x+ = x+* + J (x_start - x0*) + G (qc- - qc-*). All pieces (``IdentifiedStep``) are
identified on the NOMINAL model (``sim.ball_walker_mujoco_reset``); the reset is computed once
per step, at its start. Only [alphadot, theta2dot, ldot] of qc- reach the swing servo
(``SERVO_QC``): the QP varies those. p_cf is nonlinear in qc- (23): Gauss-Newton over QPs.

Units: rad, m, s; states [theta0, theta1, theta2, l, rates]; qc- [xdot, ydot, alphadot,
theta2dot, ldot] (m/s, rad/s).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.dynamics import com_position
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.reset import (
    ResetResult,
    com_jacobian,
    failed,
    inverse_kinematics,
)
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

SERVO_QC = (2, 3, 4)  # the qc- entries the swing servo takes (alphadot, theta2dot, ldot)
# ((rad/s)^2 per (rad/s)^2): weight of |qc- - qc-*|^2 in the deadbeat fallback, keeping qc- where
# the linearization holds
DEADBEAT_REG = 1e-3
# the deadbeat's trust region about qc-* (alphadot, theta2dot rad/s; ldot m/s): where the
# linearized step holds (measured on the MuJoCo plan at 0.09 rad/s, case (b): with 1, 1, 0.3 the
# second step overshoots x0 by 3 rad/s and the walk falls in step 2; with these it walks 100)
TRUST = np.array([0.5, 0.5, 0.15])


@dataclass(frozen=True)
class IdentifiedStep:
    """The nominal MuJoCo contact step about the plan's orbit (x0*, qc-*):

    x- = c + A x_start (the stance state at MuJoCo's touchdown; A 8x8, c (8,)),
    x+ = x_plus + J (x_start - x0) + G (qc- - qc) (J 8x8, G 8x5; x_plus the orbit's x+).
    """

    A: np.ndarray
    c: np.ndarray
    x0: np.ndarray
    qc: np.ndarray
    x_plus: np.ndarray
    J: np.ndarray
    G: np.ndarray

    def end_state(self, x_start: np.ndarray) -> np.ndarray:
        """The predicted stance state at touchdown x- (8,)."""
        return self.c + self.A @ np.asarray(x_start, float)

    def post_impact(
        self, x_start: np.ndarray, qc: np.ndarray, bias: np.ndarray | None = None
    ) -> np.ndarray:
        """The predicted post-impact state x+ (8,), plus ``bias`` (the run's estimate of the
        plant's persistent x+ offset from this nominal model; None: none)."""
        dx, dq = np.asarray(x_start, float) - self.x0, np.asarray(qc, float) - self.qc
        xp = self.x_plus + self.J @ dx + self.G @ dq
        return xp if bias is None else xp + np.asarray(bias, float)

    def cost_to_go(self, reg: float) -> np.ndarray:
        """P (8x8) of the discrete algebraic Riccati equation of e+ = J e + G v (v the servo's
        qc- entries), state weight I, input weight reg I (computed once per reg)."""
        cache = self.__dict__.setdefault("_cost_to_go", {})
        if reg not in cache:
            Gs, n = self.G[:, SERVO_QC], len(SERVO_QC)
            cache[reg] = scipy.linalg.solve_discrete_are(self.J, Gs, np.eye(8), reg * np.eye(n))
        return cache[reg]

    def arrays(self) -> dict[str, np.ndarray]:
        """The fields as arrays by name (the disk cache's npz members)."""
        return {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}


def qc_box(spec: BallWalkerSpec) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of qc-[SERVO_QC] (rate_max on alphadot, theta2dot; ldot_max on ldot)."""
    b = spec.bounds
    hi = np.array([b.rate_max, b.rate_max, b.ldot_max])
    return -hi, hi


def touchdown_pose(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    xs: np.ndarray,
    x_sf: np.ndarray,
    x_pose: np.ndarray | None,
) -> tuple[np.ndarray, int, bool]:
    """IK (34)-(35): the touchdown pose theta_c placing the swing leg at the CoM of ``x_pose``
    (default x_sf), from the plan's x0* ``xs``; (theta_c, iterations, converged)."""
    rs = spec.reset
    pose = x_sf if x_pose is None else np.asarray(x_pose, float)
    return inverse_kinematics(
        p, com_position(p, pose[:4]), xs[:4], rs.ik_damping, rs.ik_tol, rs.ik_max_iter
    )


def identified_reset(
    p: BallWalkerParams,
    x_start: np.ndarray,
    plan,
    spec: BallWalkerSpec,
    step: IdentifiedStep,
    bounded: bool = True,
    bias: np.ndarray | None = None,
    x_pose: np.ndarray | None = None,
) -> ResetResult:
    """Section V at the step's start from the measured start state x_start with the
    identified step (module docstring). plan: GaitPlan (its x0*, speed, T); bounded: the qc-
    box in (41); bias: added to the predicted x+ (``IdentifiedStep.post_impact``); x_pose: the
    stance state the touchdown pose is placed for by IK (35) (default the identified x-; the
    run passes the plan model's prediction, with which the orbit was walked and identified)."""
    rs = spec.reset
    T = plan.step_time
    xs = np.asarray(plan.best.x0, float)
    x_start = np.asarray(x_start, float)
    x_sf = step.end_state(x_start)
    theta_c, ik_it, ik_ok = touchdown_pose(p, spec, xs, x_sf, x_pose)
    if not ik_ok:
        return failed("ik_failed", theta_c, x_sf, ik_it)
    # x+ = xp0 + Gs v, v = qc-[SERVO_QC] - qc*[SERVO_QC]
    Gs = step.G[:, SERVO_QC]
    xp0 = step.post_impact(x_start, step.qc, bias)
    # next step x(T) = c + A x+; (36): x(T)[0] - x+[0] = speed T
    row = step.A[0] - np.eye(8)[0]
    Qa, ba = (row @ Gs)[None, :], np.array([plan.speed * T - step.c[0] - row @ xp0])
    v_p, N = col.null_space(Qa, ba, rank=1)
    C, d = np.zeros((0, N.shape[1])), np.zeros(0)
    if bounded:  # lo <= qc* + v_p + N w <= hi
        lo, hi = qc_box(spec)
        q0 = step.qc[list(SERVO_QC)] + v_p
        C = np.vstack([N, -N])
        d = np.concatenate([lo - q0, q0 - hi])
    # targets of (39), (40)
    p_ref = (1.0 - rs.k_p) * com_position(p, x_sf[:4]) + rs.k_p * com_position(p, xs[:4])
    rate_ref = (1.0 - rs.k_s) * x_start[4:] + rs.k_s * xs[4:]
    Wp, Ws = rs.w_p, rs.w_s
    An = step.A[:4]  # theta_cf = c[:4] + A[:4] x+
    w = np.zeros(N.shape[1])
    status, gn_it = "ok", 0
    for gn_it in range(1, rs.gn_iter + 1):
        xp = xp0 + Gs @ (v_p + N @ w)
        theta_cf = step.c[:4] + An @ xp
        Jp = com_jacobian(p, theta_cf) @ An @ Gs @ N  # d p_cf / d w
        c0 = com_position(p, theta_cf) - Jp @ w - p_ref
        R = np.vstack([np.sqrt(Wp) * Jp, np.sqrt(Ws) * (Gs[4:] @ N)])
        cc = np.concatenate([np.sqrt(Wp) * c0, np.sqrt(Ws) * (xp0[4:] + Gs[4:] @ v_p - rate_ref)])
        status, w_new = col.solve_lsq_qp(R, cc, C, d)
        if w_new is None:
            return failed(status, theta_c, x_sf, ik_it, gn_it)
        move = float(np.max(np.abs(w_new - w)))
        w = w_new
        if move < rs.gn_tol * max(1.0, float(np.max(np.abs(w)))):
            break
    qc = step.qc.copy()
    qc[list(SERVO_QC)] += v_p + N @ w
    xp = step.post_impact(x_start, qc, bias)
    theta_cf = step.c[:4] + An @ xp
    return ResetResult(
        status=status,
        qc_config=col.swing_pose(p, theta_c),
        qc_minus=qc,
        predicted_x_plus=xp,
        theta_c=theta_c,
        x_sf=x_sf,
        e_com=0.5 * Wp * float(np.sum((com_position(p, theta_cf) - p_ref) ** 2)),
        e_state=0.5 * Ws * float(np.sum((xp[4:] - rate_ref) ** 2)),
        ik_iterations=ik_it,
        gn_iterations=gn_it,
    )


def deadbeat_reset(
    p: BallWalkerParams,
    x_start: np.ndarray,
    plan,
    spec: BallWalkerSpec,
    step: IdentifiedStep,
    bounded: bool = True,
    bias: np.ndarray | None = None,
    x_pose: np.ndarray | None = None,
    reg: float = DEADBEAT_REG,
) -> ResetResult:
    """The fallback of Section V (``--reset-model mujoco-deadbeat``): step-to-step feedback
    on the identified MuJoCo Poincare map x+ - x0* = (x+* - x0*) + J (x_start - x0*) +
    G (qc- - qc-*), qc- by the bounded least squares min e' P e + reg |qc- - qc-*|^2 over the
    servo's entries, e = x+ - x0* predicted and P the map's LQR cost-to-go (``cost_to_go``;
    towards deadbeat as reg -> 0, as far as the three inputs reach); the touchdown pose by the
    same IK (35) of the identified x- = c + A x_start. (36)-(40) are not used. bias: added to
    the predicted x+ (offset-free: the run's median x+ prediction error of the last steps, so a
    model error's persistent offset is corrected too); x_pose: as ``identified_reset``."""
    xs = np.asarray(plan.best.x0, float)
    x_sf = step.end_state(x_start)
    theta_c, ik_it, ik_ok = touchdown_pose(p, spec, xs, x_sf, x_pose)
    if not ik_ok:
        return failed("ik_failed", theta_c, x_sf, ik_it)
    Gs = step.G[:, SERVO_QC]
    r0 = step.post_impact(x_start, step.qc, bias) - xs  # x+ - x0* at qc-*
    n = len(SERVO_QC)
    # the step's cost: the infinite-horizon LQR cost-to-go e' P e of the next start's error
    # (P of the discrete Riccati equation of (J, G), Q = I, R = reg I): the constrained
    # one-step problem of a stabilizing LQR on the Poincare map
    L = np.linalg.cholesky(step.cost_to_go(reg)).T
    R = np.vstack([L @ Gs, np.sqrt(reg) * np.eye(n)])
    cc = np.concatenate([L @ r0, np.zeros(n)])
    # the box: the trust region |v| <= TRUST about qc-* (where the linearized step holds),
    # within the qc- bounds when bounded
    q0 = step.qc[list(SERVO_QC)]
    lo, hi = -TRUST, TRUST
    if bounded:
        qlo, qhi = qc_box(spec)
        lo, hi = np.maximum(lo, qlo - q0), np.minimum(hi, qhi - q0)
    C, d = np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([lo, -hi])
    # inside the box the least squares' own solution (exact, smooth in x_start); else the QP
    v = np.linalg.lstsq(R, -cc, rcond=None)[0]
    status = "ok"
    if np.any(C @ v < d):
        status, v = col.solve_lsq_qp(R, cc, C, d)
    if v is None:
        return failed(status, theta_c, x_sf, ik_it)
    qc = step.qc.copy()
    qc[list(SERVO_QC)] += v
    return ResetResult(
        status=status,
        qc_config=col.swing_pose(p, theta_c),
        qc_minus=qc,
        predicted_x_plus=step.post_impact(x_start, qc, bias),
        theta_c=theta_c,
        x_sf=x_sf,
        ik_iterations=ik_it,
    )


# reset_model -> the reset on the identified MuJoCo step
IDENTIFIED_RESETS = {"mujoco": identified_reset, "mujoco-deadbeat": deadbeat_reset}
