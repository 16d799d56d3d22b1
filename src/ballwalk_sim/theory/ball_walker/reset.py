"""Swing-leg reset, Section V: where and how fast the swing leg must touch down so that the
planned cyclic gait is recovered after a disturbance.

1. Predict the support leg's final state x_sf = Phi(T - t_now) x_now (eq. (5)) and its lump
   position p_sf (23). With ``reset_model = "nonlinear"`` (``StepPredictor.nonlinear``) the
   prediction is the rigid nonlinear step linearized about the planned orbit instead:
   x_sf = x*(T) + D(t_now) (x_now - x*(t_now)), D the Jacobian of the nonlinear flow from
   t_now to T along the plan's orbit x*(t) (at t = 0: the Jacobian at the plan's x0), and the
   next step in (36) and (39) is the affine x*(T) + D(0) (x - x0*) in place of Phi(T) x.
   ``reset_model = "mujoco"`` (contact swing) identifies the step on MuJoCo instead
   (``reset_identified``).
2. IK (34)-(35): the swing leg's configuration theta_c0 with p_c(theta_c0) = p_sf, by damped
   least squares from the plan's theta* (J relative to the cylinder centre, spec correction).
3. QP (41): min e_CoM (39) + e_state (40) over qdot subject to (37) = (27) + (36) and the cones
   (18) (and the qc-/impulse bounds unless unbounded). p_cf is nonlinear in qdot (23), so (41)
   is solved by Gauss-Newton over QPs: linearize p_cf, solve the null-space QP, repeat.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.dynamics import com_position, jacobians, linear_model
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec


@dataclass
class ResetResult:
    """Touchdown command for the swing leg.

    qc_config: swing-leg pose at touchdown [x, y, alpha, theta2, l] (relative to the cylinder
    centre); qc_minus: its velocity [xdot, ydot, alphadot, theta2dot, ldot];
    predicted_x_plus: the new stance leg's state the reset predicts (8,).
    """

    status: str
    qc_config: np.ndarray
    qc_minus: np.ndarray
    predicted_x_plus: np.ndarray
    theta_c: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    x_sf: np.ndarray = field(default_factory=lambda: np.full(8, np.nan))
    z: np.ndarray = field(default_factory=lambda: np.full(col.N_Z, np.nan))
    e_com: float = np.nan
    e_state: float = np.nan
    ik_iterations: int = 0
    gn_iterations: int = 0


def failed(
    status: str, theta_c: np.ndarray, x_sf: np.ndarray, ik_it: int, gn_it: int = 0
) -> ResetResult:
    """A reset that found no touchdown (IK or QP failure): NaN command."""
    nan5 = np.full(5, np.nan)
    return ResetResult(
        status,
        nan5,
        nan5,
        np.full(8, np.nan),
        theta_c,
        x_sf,
        ik_iterations=ik_it,
        gn_iterations=gn_it,
    )


RESET_MODELS = ("linear", "nonlinear", "mujoco", "mujoco-deadbeat")


@dataclass
class StepPredictor:
    """The step model the reset predicts with: x(T) = c(t) + A(t) x(t) from t into the step.
    Linear (the paper's): A = Phi(T - t), c = 0. Nonlinear: the rigid nonlinear step
    (``nonlinear_flow``, u = -K x, zero-order hold) linearized about the planned orbit from
    the plan's x0 (t rounded to a control instant)."""

    model: str
    p: BallWalkerParams
    K: np.ndarray
    T: float
    x_star: np.ndarray | None = None  # the plan's x0 (nonlinear)
    period: float = 1e-3
    _affine: dict[int, tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, repr=False, compare=False
    )

    @classmethod
    def linear(cls, p: BallWalkerParams, K: np.ndarray, T: float) -> StepPredictor:
        return cls("linear", p, np.asarray(K, float), float(T))

    @classmethod
    def nonlinear(
        cls, p: BallWalkerParams, K: np.ndarray, T: float, x_star: np.ndarray, period: float
    ) -> StepPredictor:
        return cls(
            "nonlinear", p, np.asarray(K, float), float(T), np.asarray(x_star, float), float(period)
        )

    @cached_property
    def _orbit(self) -> np.ndarray:
        from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow

        f = step_flow(self.p, self.K, self.x_star, self.T, self.period, deriv=False)
        return np.real(f.traj[:, 0])

    def affine(self, t_now: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, c) with x(T) ~ c + A x(t_now)."""
        if self.model == "linear":
            lm = linear_model(self.p)
            return closed_loop_transition(lm.A, lm.B, self.K, self.T - t_now), np.zeros(8)
        from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow

        n = round(self.T / self.period)
        k = min(max(round(t_now / self.period), 0), n)
        if k not in self._affine:  # the orbit is fixed: one linearization per control instant
            xk = self._orbit[k]
            if k == n:
                self._affine[k] = (np.eye(8), np.zeros(8))
            else:
                f = step_flow(self.p, self.K, xk, (n - k) * self.period, self.period)
                self._affine[k] = (f.dxf, f.xf - f.dxf @ xk)
        return self._affine[k]

    def end_state(self, x_now: np.ndarray, t_now: float) -> np.ndarray:
        A, c = self.affine(t_now)
        return c + A @ np.asarray(x_now, float)


def com_jacobian(p: BallWalkerParams, theta: np.ndarray) -> np.ndarray:
    """d p_c / d theta of (34) relative to the cylinder centre (2x4); entry (0, 0) is
    r0 cos(theta01) + J1 (the printed r0 (1 + cos) has an extra r0, spec)."""
    J = jacobians(p, theta)
    return J["M"] - J["c"]


def inverse_kinematics(
    p: BallWalkerParams,
    target: np.ndarray,
    theta_init: np.ndarray,
    damping: float = 1e-3,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> tuple[np.ndarray, int, bool]:
    """IK (35) with damped least squares: theta_c with p_c(theta_c) = target (2,)."""
    theta = np.array(theta_init, dtype=float)
    for it in range(1, max_iter + 1):
        err = target - com_position(p, theta)
        if np.linalg.norm(err) < tol:
            return theta, it - 1, True
        J = com_jacobian(p, theta)
        step = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(2), err)
        theta = theta + step
        if np.linalg.norm(step) < 1e-15:
            break
    ok = bool(np.linalg.norm(target - com_position(p, theta)) < max(tol, 1e-9))
    return theta, max_iter, ok


def swing_reset(
    p: BallWalkerParams,
    x_now: np.ndarray,
    t_now: float,
    plan,
    K: np.ndarray,
    spec: BallWalkerSpec,
    x_step_start: np.ndarray | None = None,
    bounded: bool | None = None,
    predictor: StepPredictor | None = None,
) -> ResetResult:
    """Section V from the support leg's state x_now at time t_now into the step.

    plan: GaitPlan (its best exact optimum x0* and step time T). x_step_start: the current
    step's initial state (for theta_s0dot in (40)); default Phi(-t_now) x_now. bounded: use the
    qc-/impulse bounds in (41) (default: as the plan was computed). predictor: the step model
    of the prediction (default ``StepPredictor.linear``, the paper's Phi).
    """
    nan5 = np.full(5, np.nan)
    if plan is None or plan.best is None:
        return ResetResult("no_plan", nan5, nan5, np.full(8, np.nan))
    rs = spec.reset
    T = plan.step_time
    bounded = plan.bounded if bounded is None else bounded
    lm = linear_model(p)
    predictor = predictor or StepPredictor.linear(p, K, T)
    x_now = np.asarray(x_now, dtype=float)
    x_sf = predictor.end_state(x_now, t_now)
    if x_step_start is None:
        x_step_start = closed_loop_transition(lm.A, lm.B, K, -t_now) @ x_now
    xs = plan.best.x0
    p_sf = com_position(p, x_sf[:4])
    # (34)-(35)
    theta_c, ik_it, ik_ok = inverse_kinematics(
        p, p_sf, xs[:4], rs.ik_damping, rs.ik_tol, rs.ik_max_iter
    )
    if not ik_ok:
        return ResetResult(
            "ik_failed", nan5, nan5, np.full(8, np.nan), theta_c, x_sf, ik_iterations=ik_it
        )
    PhiT, cT = predictor.affine(0.0)  # next step: x(T) = cT + PhiT x(0)
    a1 = PhiT[0]
    sysm = col.system_for(p, theta_c, x_sf, spec.collision)
    # (36): a12^T thetadot_c0 = speed T - (a11 - e1)^T theta_c0, thetadot_c0 = P qdot
    speed_row = a1[4:] @ sysm.P
    speed_rhs = plan.speed * T - cT[0] - (a1[:4] - np.eye(4)[0]) @ theta_c
    Qa = np.vstack([sysm.Q, speed_row])
    ba = np.concatenate([sysm.b, [speed_rhs]])
    z_p, N = col.null_space(Qa, ba, rank=24)
    C, d, _names = col.inequality_rows(sysm, spec.collision, spec.bounds if bounded else None)
    Cw, dw = C @ N, d - C @ z_p
    # targets of (39), (40)
    p_star = com_position(p, xs[:4])
    p_ref = (1.0 - rs.k_p) * p_sf + rs.k_p * p_star
    rate_ref = (1.0 - rs.k_s) * np.asarray(x_step_start)[4:] + rs.k_s * xs[4:]
    Wp, Ws = rs.w_p, rs.w_s
    PN, Pz = sysm.P @ N, sysm.P @ z_p
    B_rates = PhiT[:4, 4:]  # theta_cf = PhiT[:4,:4] theta_c + PhiT[:4,4:] thetadot_c0
    w = np.zeros(N.shape[1])
    status = "ok"
    gn_it = 0
    for gn_it in range(1, rs.gn_iter + 1):
        rates = Pz + PN @ w
        theta_cf = cT[:4] + PhiT[:4, :4] @ theta_c + B_rates @ rates
        pcf = com_position(p, theta_cf)
        Jp = com_jacobian(p, theta_cf) @ B_rates @ PN  # d p_cf / d w
        # linearized objective in w_new: 1/2 Wp |pcf + Jp (w_new - w) - p_ref|^2
        #                                + 1/2 Ws |Pz + PN w_new - rate_ref|^2
        c0 = pcf - Jp @ w - p_ref
        R = np.vstack([np.sqrt(Wp) * Jp, np.sqrt(Ws) * PN])
        c = np.concatenate([np.sqrt(Wp) * c0, np.sqrt(Ws) * (Pz - rate_ref)])
        status, w_new = col.solve_lsq_qp(R, c, Cw, dw)
        if w_new is None:
            return failed(status, theta_c, x_sf, ik_it, gn_it)
        step = np.max(np.abs(w_new - w))
        w = w_new
        if step < rs.gn_tol * max(1.0, float(np.max(np.abs(w)))):
            break
    z = z_p + N @ w
    rates = sysm.P @ z
    theta_cf = cT[:4] + PhiT[:4, :4] @ theta_c + B_rates @ rates
    e_com = 0.5 * Wp * float(np.sum((com_position(p, theta_cf) - p_ref) ** 2))
    e_state = 0.5 * Ws * float(np.sum((rates - rate_ref) ** 2))
    return ResetResult(
        status=status,
        qc_config=col.swing_pose(p, theta_c),
        qc_minus=z[col.IDX["qc-"]].copy(),
        predicted_x_plus=np.concatenate([theta_c, rates]),
        theta_c=theta_c,
        x_sf=x_sf,
        z=z,
        e_com=e_com,
        e_state=e_state,
        ik_iterations=ik_it,
        gn_iterations=gn_it,
    )
