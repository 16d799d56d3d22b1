"""Cyclic-gait optimization, eq. (33): min E = e_CoM (24) + e_state (29) over the initial state
x0 of the support leg, subject to the sole constraint (31), the speed constraint (32) and the
box bounds (Section VI-A; l in [-0.1, 0.1] m, ldot in [-1, 1] m/s added, spec).

Fast formulation: min over x0 of a min over qdot is one NLP in (x0, qdot): the collision
equalities Q(x0) qdot = b(x0) (27), the enforced cones (18) and the qc-/impulse bounds become
constraints of a single SLSQP problem with exact gradients (complex-step derivatives of the
collision model, analytic elsewhere), instead of finite differences through an inner QP.
Every optimum is then re-scored with the hard inner QP (29) at its x0 (null-space QP through
proxqp); E < exact_tol (1e-10) there is an exact cyclic gait.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize

from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.contact_forces import (
    RealizabilityLimits,
    contact_forces,
    force_report,
)
from ballwalk_sim.theory.ball_walker.dynamics import com_position, jacobians, linear_model
from ballwalk_sim.theory.ball_walker.lqr import (
    closed_loop_transition,
    design_lqr,
    torque_gramian,
)
from ballwalk_sim.theory.ball_walker.nonlinear_flow import H_CS, complex_step_points
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

IMPULSE_SCALE = 100.0  # N s per NLP unit (variables are scaled for SLSQP)
FORCE_SCREEN = 400.0  # N: realizability rows above this are left out of one Gauss-Newton QP


@dataclass
class Optimum:
    """One local optimum of (33)."""

    x0: np.ndarray  # (8,) initial state of the support leg
    cost: float  # E with hard cones/bounds (re-scored)
    energy: float  # int_0^T tau2^2 dt (N^2 m^2 s), exact from Phi
    exact: bool  # cost < exact_tol and every constraint holds
    qc_minus: np.ndarray  # (5,) pre-impact swing velocity [xdot, ydot, alphadot, theta2dot, ldot]
    impulses: dict[str, np.ndarray]  # F0..F3 (N s)
    feasible: bool  # (31), (32), box and inner QP feasible
    active: list[str]  # active bounds/cones at the optimum
    nlp_cost: float = np.nan
    nlp_status: str = ""
    start: int = -1

    def to_json(self) -> dict[str, Any]:
        return {
            "x0": self.x0,
            "cost": self.cost,
            "energy": self.energy,
            "exact": self.exact,
            "qc_minus": self.qc_minus,
            "impulses": {k: v for k, v in self.impulses.items()},
            "feasible": self.feasible,
            "active": self.active,
        }


@dataclass
class GaitPlan:
    """Result of the gait optimizer over many random starts."""

    optima: list[Optimum]
    best: Optimum | None
    fraction_exact: float
    wall_s: float
    step_time: float
    speed: float
    bounded: bool
    params: BallWalkerParams | None = None
    spec: BallWalkerSpec | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    message: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "speed": self.speed,
            "step_time": self.step_time,
            "bounded": self.bounded,
            "fraction_exact": self.fraction_exact,
            "best": self.best.to_json() if self.best else None,
            "wall_s": self.wall_s,
            "message": self.message,
            **self.stats,
            "optima": [o.to_json() for o in self.optima],
        }


def x0_box(p: BallWalkerParams, speed: float, box: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Bounds on x0: the paper's (Section VI-A) for (theta0, theta1, theta2) and rates, plus
    l in [-0.1, 0.1] m and ldot in [-1, 1] m/s. box 'sole' (and 'auto' above 0.2 rad/s, where
    the printed theta1 box admits no exact gait, spec) widens theta1 to the sole limits."""
    h = np.pi / 2
    lo = np.array([-np.pi / 4, -0.15, -h, -0.1, -h, -h, -h, -1.0])
    hi = np.array([0.0, 0.15, h, 0.1, h, h, h, 1.0])
    if box == "sole" or (box == "auto" and speed > 0.2 + 1e-9):
        lo[1], hi[1] = p.theta1_limits
    elif box not in ("paper", "auto"):
        raise ValueError(f"box must be 'paper', 'sole' or 'auto', got {box}")
    return lo, hi


class GaitProblem:
    """The joint NLP of (33) in v = [x0 (8), zeta (26)], qdot = D zeta."""

    def __init__(
        self,
        p: BallWalkerParams,
        spec: BallWalkerSpec,
        speed: float,
        T: float,
        bounded: bool,
        box: str = "auto",
        method: str = "gn",
    ) -> None:
        self.p, self.spec, self.speed, self.T, self.bounded = p, spec, speed, T, bounded
        self.method = method
        self.start_shrink = spec.gait.start_shrink
        lm = linear_model(p)
        self.K = design_lqr(p, spec)
        self.Phi = closed_loop_transition(lm.A, lm.B, self.K, T)
        self.W = torque_gramian(lm.A, lm.B, self.K, T)
        ts = np.linspace(0.0, T, spec.gait.grid)
        self.theta1_rows = np.array([closed_loop_transition(lm.A, lm.B, self.K, t)[1] for t in ts])
        fine = np.linspace(0.0, T, 501)
        self.theta1_fine = np.array(
            [closed_loop_transition(lm.A, lm.B, self.K, t)[1] for t in fine]
        )
        self.a_speed = self.Phi[0] - np.eye(8)[0]  # (32): (a1 - e1) . x0 = speed T
        self.lo, self.hi = x0_box(p, speed, box)
        lo1, hi1 = p.theta1_limits
        m = spec.gait.theta1_margin
        self.t1_lo, self.t1_hi = lo1 + m, hi1 - m
        self.D = np.ones(col.N_Z)
        self.D[18:] = IMPULSE_SCALE
        self.P = col.selector_P()
        self.bounds_spec = spec.bounds if bounded else None
        self._cache_key: bytes | None = None
        self._cache: dict[str, Any] = {}
        # single-support realizability at the control instants k period, k = 0..n
        self.period = float(spec.walk.control_period)
        n = round(T / self.period)
        self.Phi_k = np.stack(
            [closed_loop_transition(lm.A, lm.B, self.K, k * self.period) for k in range(n + 1)]
        )
        self.realizable = bool(spec.gait.realizable)
        self.limits = RealizabilityLimits(
            spec.gait.normal_force_min, spec.collision.mu, spec.gait.friction_use
        )
        self._force_key: bytes | None = None
        self._force_val: tuple[np.ndarray, np.ndarray | None] | None = None

    # -- collision pieces and their x0-derivatives ------------------------------------------
    def _step_points(self, x0: np.ndarray, deriv: bool) -> tuple[np.ndarray, np.ndarray]:
        """Start states X (x0, and with deriv also x0 + i h e_k) and their end-of-step states
        XF (linear model: Phi(T) X); the nonlinear problem overrides this."""
        if deriv:
            X = complex_step_points(x0)
        else:
            X = x0[None, :]
        return X, X @ self.Phi.T

    def _pieces(self, x0: np.ndarray, deriv: bool = False) -> dict[str, Any]:
        """Q, b, C, d at x0 and (deriv) their x0-derivatives by complex steps, in one batched
        build of the collision model (batch of 9: x0 and x0 + i h e_k)."""
        key = x0.tobytes()
        if key == self._cache_key and (not deriv or "dQ" in self._cache):
            return self._cache
        coll = self.spec.collision
        X, XF = self._step_points(x0, deriv)
        sysm = col.collision_system(self.p, X[:, :4], XF, coll.beta)
        C, d, names = col.inequality_rows(sysm, coll, self.bounds_spec, include_box=False)
        out = {
            "Q": np.real(sysm.Q[0]),
            "b": np.real(sysm.b[0]),
            "C": np.real(C[0]),
            "d": np.real(d[0]),
            "names": names,
        }
        if deriv:
            out["dQ"] = np.imag(sysm.Q[1:]) / H_CS  # (8, 23, 26)
            out["db"] = np.imag(sysm.b[1:]) / H_CS  # (8, 23)
            out["dC"] = np.imag(C[1:]) / H_CS
            out["dd"] = np.imag(d[1:]) / H_CS
        self._cache, self._cache_key = out, key
        return out

    def _com(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        J = jacobians(self.p, theta)
        return com_position(self.p, theta), J["M"] - J["c"]

    # -- single-support realizability -------------------------------------------------------
    def force_path(self, x0: np.ndarray, deriv: bool = False) -> tuple[np.ndarray, Any]:
        """Contact forces [N1, T1, N0, T0] (n+1, 4) at the control instants of the step from
        x0 (the linear plan's states Phi(k period) x0, u = -K x, the rigid model's forces,
        ``contact_forces``) and (deriv) their x0-derivatives (n+1, 4, 8), else None."""
        X = complex_step_points(x0) if deriv else x0[None, :]
        traj = np.einsum("kij,bj->kbi", self.Phi_k, X)
        F = contact_forces(self.p, traj, -(traj @ self.K.T))
        return self._split(F, deriv)

    @staticmethod
    def _split(F: np.ndarray, deriv: bool) -> tuple[np.ndarray, Any]:
        """Value and complex-step derivative of a batch (n+1, 1 or 9, 4) of forces."""
        val = np.real(F[:, 0])
        if not deriv:
            return val, None
        return val, np.swapaxes(np.imag(F[:, 1:]) / H_CS, 1, 2)

    def force_rows(self, x0: np.ndarray, deriv: bool = False) -> tuple[np.ndarray, Any]:
        """Realizability rows g >= 0 ((n+1) 6,) and (deriv) dg/dx0 ((n+1) 6, 8); empty when
        realizability is off (problem (33) as written)."""
        if not self.realizable:
            return np.zeros(0), np.zeros((0, 8))
        key = x0.tobytes()
        cached = self._force_val
        if key != self._force_key or cached is None or (deriv and cached[1] is None):
            F, dF = self.force_path(x0, deriv)
            g = self.limits.rows(F).ravel()
            dg = None
            if deriv:  # the rows are affine in the forces
                zero = self.limits.rows(np.zeros(4))
                dg = np.moveaxis(self.limits.rows(np.moveaxis(dF, 2, 1)), 1, 2) - zero[:, None]
                dg = dg.reshape(-1, 8)
            cached = (g, dg)
            self._force_val, self._force_key = cached, key
        return cached

    def realizability(self, x0: np.ndarray) -> dict[str, Any]:
        """Minimum normal forces, worst friction ratios and largest commands over the step."""
        F, _ = self.force_path(np.asarray(x0, float))
        xs = self.step_states(np.asarray(x0, float))
        return {
            **force_report(F, -(xs @ self.K.T)),
            "constraints": self.realizable,
            "normal_force_min": self.limits.normal_min,
            "friction_use": self.limits.friction_use,
            "mu": self.limits.mu,
        }

    def step_states(self, x0: np.ndarray) -> np.ndarray:
        """States at the control instants of the step (n+1, 8) (linear: Phi(k period) x0)."""
        return self.Phi_k @ x0

    # -- NLP functions ----------------------------------------------------------------------
    def objective(self, v: np.ndarray) -> tuple[float, np.ndarray]:
        x0, z = v[:8], self.D * v[8:]
        xf = self.Phi @ x0
        p0, J0 = self._com(x0[:4])
        pf, Jf = self._com(xf[:4])
        dp = pf - p0
        wp = self.spec.gait.w_p
        r = self.P @ z - x0[4:]
        f = 0.5 * wp * dp @ dp + 0.5 * r @ r
        g = np.zeros_like(v)
        g[:8] = wp * (dp @ Jf) @ self.Phi[:4]
        g[:4] -= wp * dp @ J0
        g[4:8] -= r
        g[8:] = (self.P.T @ r) * self.D
        return float(f), g

    def eq(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0)
        return np.concatenate([pc["Q"] @ z - pc["b"], [self.a_speed @ x0 - self.speed * self.T]])

    def eq_jac(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0, deriv=True)
        J = np.zeros((24, 34))
        J[:23, :8] = (pc["dQ"] @ z - pc["db"]).T
        J[:23, 8:] = pc["Q"] * self.D
        J[23, :8] = self.a_speed
        return J

    def ineq(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0)
        th1 = self.theta1_rows @ x0
        g = self.force_rows(x0)[0]
        return np.concatenate([pc["C"] @ z - pc["d"], g, th1 - self.t1_lo, self.t1_hi - th1])

    def ineq_jac(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0, deriv=True)
        dg = self.force_rows(x0, deriv=True)[1]
        return _ineq_jacobian(pc, z, self.D, dg, self.theta1_rows)

    def var_bounds(self) -> list[tuple[float | None, float | None]]:
        out: list[tuple[float | None, float | None]] = list(zip(self.lo, self.hi))
        zb: list[tuple[float | None, float | None]] = [(None, None)] * col.N_Z
        if self.bounded:
            b = self.spec.bounds
            lims = (b.v_max, b.v_max, b.rate_max, b.rate_max, b.ldot_max)
            for k, lim in enumerate(lims):
                zb[13 + k] = (-lim, lim)
            for k in range(18, 26):
                lim = b.impulse_max / IMPULSE_SCALE
                zb[k] = (-lim, lim)
        return out + zb

    # -- scoring ----------------------------------------------------------------------------
    def end_state(self, x0: np.ndarray) -> np.ndarray:
        """The support leg's pre-impact state after one step from x0 (linear: Phi(T) x0)."""
        return self.Phi @ x0

    def theta1_path(self, x0: np.ndarray) -> np.ndarray:
        """theta1 over the step on the fine grid that (31) is checked on (rad)."""
        return self.theta1_fine @ x0

    def speed_residual(self, x0: np.ndarray) -> float:
        """(32): roll per step minus speed T (rad)."""
        return float(self.a_speed @ x0 - self.speed * self.T)

    def e_com(self, x0: np.ndarray) -> float:
        dp = com_position(self.p, self.end_state(x0)[:4]) - com_position(self.p, x0[:4])
        return 0.5 * self.spec.gait.w_p * float(dp @ dp)

    def score(
        self, x0: np.ndarray, nlp_cost: float = np.nan, nlp_status: str = "", start: int = -1
    ) -> Optimum:
        """Re-score x0 with the hard inner QP (29) and classify it."""
        xf = self.end_state(x0)
        sysm = col.collision_system(self.p, x0[:4], xf, self.spec.collision.beta)
        status, z, pieces = col.fit_qp(self.p, sysm, x0[4:], self.spec.collision, self.bounds_spec)
        th1 = self.theta1_path(x0)
        lo1, hi1 = self.p.theta1_limits
        tol = 1e-9
        forces_ok = bool(np.min(self.force_rows(x0)[0], initial=0.0) >= -1e-6)
        feas = bool(
            np.all(x0 >= self.lo - tol)
            and np.all(x0 <= self.hi + tol)
            and th1.min() >= lo1 - tol
            and th1.max() <= hi1 + tol
            and abs(self.speed_residual(x0)) < 1e-8
            and forces_ok
        )
        active: list[str] = []
        names = ("theta0", "theta1", "theta2", "l", "theta0dot", "theta1dot", "theta2dot", "ldot")
        for i, nm in enumerate(names):
            if x0[i] <= self.lo[i] + 1e-7:
                active.append(f"x0 {nm} lower")
            if x0[i] >= self.hi[i] - 1e-7:
                active.append(f"x0 {nm} upper")
        if th1.min() <= self.t1_lo + 1e-6:
            active.append("sole heel (31)")
        if th1.max() >= self.t1_hi - 1e-6:
            active.append("sole toe (31)")
        if not forces_ok:
            active.append("realizability violated")
        elif self.realizable and np.min(self.force_rows(x0)[0]) < 1e-6:
            active.append("realizability")
        if z is None:
            nan2 = np.full(2, np.nan)
            return Optimum(
                x0,
                np.inf,
                float(x0 @ self.W @ x0),
                False,
                np.full(5, np.nan),
                {k: nan2 for k in ("F0", "F1", "F2", "F3")},
                False,
                [*active, status],
                nlp_cost,
                nlp_status,
                start,
            )
        C, d = pieces["C"], pieces["d"]
        if C.shape[0]:
            sl = (C @ z - d) / np.maximum(np.linalg.norm(C, axis=1), 1e-300)
            active += [pieces["names"][i] for i in np.where(sl < 1e-7)[0]]
        r = self.P @ z - x0[4:]
        cost = self.e_com(x0) + 0.5 * float(r @ r)
        exact = bool(feas and status.startswith("ok") and cost < self.spec.gait.exact_tol)
        imp = {k: z[col.IDX[k]].copy() for k in ("F0", "F1", "F2", "F3")}
        return Optimum(
            x0.copy(),
            cost,
            float(x0 @ self.W @ x0),
            exact,
            z[col.IDX["qc-"]].copy(),
            imp,
            feas and status.startswith("ok"),
            active,
            nlp_cost,
            nlp_status,
            start,
        )

    # -- one start --------------------------------------------------------------------------
    def initial_z(self, x0: np.ndarray) -> np.ndarray:
        xf = self.end_state(x0)
        sysm = col.collision_system(self.p, x0[:4], xf, self.spec.collision.beta)
        _status, z, _ = col.fit_qp(self.p, sysm, x0[4:], self.spec.collision, self.bounds_spec)
        if z is None:
            z = np.linalg.lstsq(sysm.Q, sysm.b, rcond=None)[0]
        return z

    def residual(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r with E = 1/2 |r|^2: [sqrt(W_P) (p_f - p_0); P qdot - thetadot_0] and dr/dv."""
        x0, z = v[:8], self.D * v[8:]
        xf = self.Phi @ x0
        p0, J0 = self._com(x0[:4])
        pf, Jf = self._com(xf[:4])
        sw = np.sqrt(self.spec.gait.w_p)
        r = np.concatenate([sw * (pf - p0), self.P @ z - x0[4:]])
        J = np.zeros((6, 34))
        J[:2, :8] = sw * (Jf @ self.Phi[:4])
        J[:2, :4] -= sw * J0
        J[2:, 4:8] = -np.eye(4)
        J[2:, 8:] = self.P * self.D
        return r, J

    def _violation(self, v: np.ndarray, with_eq: bool = True, tol: float = 0.0) -> float:
        """l1 constraint violation (equalities optional: restore() keeps them at rounding)."""
        lo = np.array([b[0] if b[0] is not None else -np.inf for b in self._vb])
        hi = np.array([b[1] if b[1] is not None else np.inf for b in self._vb])
        out = float(
            np.sum(np.maximum(-self.ineq(v) - tol, 0.0))
            + np.sum(np.maximum(lo - v - tol, 0.0))
            + np.sum(np.maximum(v - hi - tol, 0.0))
        )
        if with_eq:
            out += float(np.sum(np.abs(self.eq(v))))
        return out

    def gauss_newton(
        self, v: np.ndarray, max_iter: int, verbose: bool = False
    ) -> tuple[np.ndarray, str]:
        """Gauss-Newton over QPs (SQP with the Gauss-Newton Hessian J^T J and Levenberg
        damping): each step solves the QP of the linearized residual, equalities (27), (32)
        and inequalities (cones, approach, (31), variable bounds) with proxqp; the cone and
        approach rows are elastic (l1 slack, the standard S-l1-QP), steps are accepted on the
        l1 merit function. Zero-residual (exact) gaits converge quadratically."""
        import proxsuite

        self._vb = self.var_bounds()
        lo = np.array([b[0] if b[0] is not None else -1e20 for b in self._vb])
        hi = np.array([b[1] if b[1] is not None else 1e20 for b in self._vb])
        rho, mu_merit = 1e-8, 1e3
        nc = self._pieces(v[:8])["C"].shape[0]
        nf = 1 if self.realizable else 0  # one shared l-inf slack for the realizability rows
        nfr = self.force_rows(v[:8])[0].shape[0]

        def merit(w: np.ndarray) -> float:
            r, _ = self.residual(w)
            return 0.5 * float(r @ r) + mu_merit * self._violation(w, False, 1e-13)

        phi = merit(v)
        status = "max_iter"
        n = 34 + nc + nf
        active = None
        keep_prev: np.ndarray | None = None
        for _ in range(max_iter):
            r, Jr = self.residual(v)
            h, Jh = self.eq(v), self.eq_jac(v)
            g, Jg = self.ineq(v), self.ineq_jac(v)
            # realizability rows far from their limit are screened out of this QP (a step
            # moves them far less than FORCE_SCREEN); the merit function keeps them all
            keep = np.ones(len(g), bool)
            keep[nc : nc + nfr] = g[nc : nc + nfr] < FORCE_SCREEN
            if keep_prev is None or not np.array_equal(keep, keep_prev):
                active = None
            keep_prev = keep
            g, Jg = g[keep], Jg[keep]
            nfk = int(np.sum(keep[nc : nc + nfr]))
            if 0.5 * r @ r < 1e-22 and self._violation(v, False, 1e-12) < 1e-10:
                status = "converged"
                break
            Hx = Jr.T @ Jr + rho * np.eye(34)
            qx = Jr.T @ r
            blo, bhi = lo - v, hi - v
            # active-set step (exact KKT, deterministic); proxqp when the guess fails
            dv = _kkt_step(Hx, qx, Jh, -h, Jg, -g, blo, bhi, active) if active else None
            if dv is None:
                H = np.zeros((n, n))
                H[:34, :34] = Hx
                H[34:, 34:] = 1e-10 * np.eye(nc + nf)
                q = np.concatenate([qx, np.full(nc + nf, mu_merit)])
                A = np.zeros((len(h), n))
                A[:, :34] = Jh
                C = np.zeros((len(g), n))
                C[:, :34] = Jg
                C[:nc, 34 : 34 + nc] = np.eye(nc)
                if nf:
                    C[nc : nc + nfk, 34 + nc] = 1.0
                lb = np.concatenate([blo, np.zeros(nc + nf)])
                ub = np.concatenate([bhi, np.full(nc + nf, 1e20)])
                res = proxsuite.proxqp.dense.solve(
                    H,
                    q,
                    A,
                    -h,
                    C,
                    -g,
                    np.full(len(g), 1e20),
                    l_box=lb,
                    u_box=ub,
                    eps_abs=1e-10,
                    eps_rel=0.0,
                    max_iter=100,
                )
                x_qp = np.asarray(res.x)
                if not np.all(np.isfinite(x_qp)):
                    rho *= 10.0
                    if rho > 1e8:
                        status = "qp_failed"
                        break
                    continue
                dv = x_qp[:34]
                if np.max(x_qp[34:], initial=0.0) < 1e-9:
                    tol = 1e-8
                    active = (
                        np.where(Jg @ dv + g < tol)[0],
                        np.where(dv - blo < tol)[0],
                        np.where(bhi - dv < tol)[0],
                    )
                    polished = _kkt_step(Hx, qx, Jh, -h, Jg, -g, blo, bhi, active)
                    if polished is not None:
                        dv = polished
                    else:
                        active = None
                else:
                    active = None
            if verbose:
                print(
                    f"E={0.5 * r @ r:.3e} viol={self._violation(v):.3e} rho={rho:.1e} "
                    f"|dv|={np.abs(dv).max():.2e} active={active is not None}"
                )
            if rho <= 1e-8 and np.max(np.abs(dv)) < 1e-10 * max(1.0, float(np.max(np.abs(v)))):
                status = "stationary"
                break
            accepted = False
            for step in (1.0, 0.5, 0.25, 0.1):
                w = self.restore(v + step * dv)
                pw = merit(w)
                if verbose:
                    rr, _ = self.residual(w)
                    print(
                        f"   step {step}: E={0.5 * rr @ rr:.3e} "
                        f"viol={self._violation(w, False, 1e-13):.3e} phi={phi:.3e}"
                    )
                if pw < phi or (step == 1.0 and pw <= phi * (1 + 1e-12)):
                    v, phi, accepted = w, pw, True
                    break
            if accepted:
                rho = max(rho / 10.0, 1e-15)
                if np.max(np.abs(step * dv)) < 1e-13:
                    status = "small_step"
                    break
            else:
                rho *= 10.0
                if rho > 1e8:
                    status = "stalled"
                    break
        return v, status

    def restore(self, w: np.ndarray) -> np.ndarray:
        """Second-order correction: (27) is linear in qdot for fixed x0, so the qdot part of a
        trial point is moved (min-norm, in the scaled variables) back onto Q(x0) qdot = b(x0)."""
        pc = self._pieces(w[:8])
        z = self.D * w[8:]
        QD = pc["Q"] * self.D
        corr = np.linalg.lstsq(QD, pc["b"] - pc["Q"] @ z, rcond=None)[0]
        out = w.copy()
        out[8:] += corr
        return out

    def project_start(self, x: np.ndarray) -> np.ndarray:
        """Closest x0 to a random draw that satisfies the linear constraints (31), (32) and the
        box, each tightened by ``shrink`` (a fraction of its width) so that starts lie inside
        the feasible set rather than on its faces and corners (a plain projection piles the
        infeasible draws onto the boundary, biasing starts towards constrained minima)."""
        import proxsuite

        ng = self.theta1_rows.shape[0]
        shrink = self.start_shrink
        c, w = 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo) * (1.0 - shrink)
        t1c, t1w = 0.5 * (self.t1_lo + self.t1_hi), 0.5 * (self.t1_hi - self.t1_lo) * (1 - shrink)
        res = proxsuite.proxqp.dense.solve(
            np.eye(8),
            -x,
            self.a_speed[None, :],
            np.array([self.speed * self.T]),
            self.theta1_rows,
            np.full(ng, t1c - t1w),
            np.full(ng, t1c + t1w),
            l_box=c - w,
            u_box=c + w,
            eps_abs=1e-12,
            eps_rel=0.0,
            max_iter=1000,
        )
        xs = np.asarray(res.x)
        if not np.all(np.isfinite(xs)):
            return x
        # exact, deterministic answer on proxqp's active set (proxqp's last bits vary run to run)
        C = np.vstack([self.theta1_rows, -self.theta1_rows])
        d = np.concatenate([np.full(ng, t1c - t1w), np.full(ng, -(t1c + t1w))])
        lo, hi = c - w, c + w
        for tol in (1e-9, 1e-7, 1e-5):
            act = (
                np.where(C @ xs - d < tol)[0],
                np.where(xs - lo < tol)[0],
                np.where(hi - xs < tol)[0],
            )
            exact = _kkt_step(
                np.eye(8),
                -x,
                self.a_speed[None, :],
                np.array([self.speed * self.T]),
                C,
                d,
                lo,
                hi,
                act,
            )
            if exact is not None:
                return exact
        return xs

    def solve_from(self, x_start: np.ndarray, start: int = -1) -> Optimum:
        """Local solve from x_start (projected onto the linear constraints; the collision
        unknowns start at the inner fit).

        With realizability on, (33) as written is solved first and its optimum kept where it
        is realizable; otherwise the realizable problem is solved from that optimum (so the
        constraints change only the optima a real contact cannot carry)."""
        if not self.realizable:
            return self._solve_from(x_start, start)
        self.realizable = False
        try:
            first = self._solve_from(x_start, start)
        finally:
            self.realizable = True
            self._force_key = None
        if np.min(self.force_rows(first.x0)[0], initial=0.0) >= 0.0:
            return self.score(first.x0, first.nlp_cost, first.nlp_status, start)
        return self._solve_from(first.x0, start, project=False)

    def _solve_from(self, x_start: np.ndarray, start: int = -1, project: bool = True) -> Optimum:
        """One local solve of the problem as configured (see ``solve_from``); ``project``
        False: a warm start used as given (clipped to the box)."""
        if project:
            x_start = self.project_start(x_start)
        else:
            x_start = np.clip(np.asarray(x_start, float), self.lo, self.hi)
        z0 = self.initial_z(x_start)
        # per-start scaling of the collision unknowns (the unbounded fit sits at |qdot| ~ 1e2
        # to 1e3): velocities and impulses in units of their initial size
        self.D = np.ones(col.N_Z)
        self.D[18:] = IMPULSE_SCALE
        if not self.bounded:
            self.D = np.maximum(self.D, np.abs(z0))
        vb = self.var_bounds()
        zeta = z0 / self.D
        for k in range(col.N_Z):
            lo, hi = vb[8 + k]
            if lo is not None:
                zeta[k] = np.clip(zeta[k], lo, hi)
        v0 = np.concatenate([x_start, zeta])
        try:
            if self.method == "slsqp":
                res = minimize(
                    self.objective,
                    v0,
                    jac=True,
                    method="SLSQP",
                    bounds=vb,
                    constraints=[
                        {"type": "eq", "fun": self.eq, "jac": self.eq_jac},
                        {"type": "ineq", "fun": self.ineq, "jac": self.ineq_jac},
                    ],
                    options={"maxiter": self.spec.gait.maxiter, "ftol": self.spec.gait.ftol},
                )
                v, msg = res.x, str(res.message)
            else:
                v, msg = self.gauss_newton(v0, self.spec.gait.maxiter)
            x_opt, fun = v[:8], self.objective(v)[0]
        except (ValueError, np.linalg.LinAlgError) as exc:
            x_opt, fun, msg = x_start, np.nan, f"solver error: {exc}"
        return self.score(np.clip(x_opt, self.lo, self.hi), fun, msg, start)


def _ineq_jacobian(
    pc: dict[str, Any], z: np.ndarray, D: np.ndarray, dg: np.ndarray, dth1: np.ndarray
) -> np.ndarray:
    """Jacobian (rows, 34) of the inequalities [cones/approach (C z - d); realizability rows
    (dg = their x0-derivatives); theta1 - lower (31); upper - theta1], dth1 = dtheta1/dx0."""
    nc, nf, ng = pc["C"].shape[0], dg.shape[0], dth1.shape[0]
    J = np.zeros((nc + nf + 2 * ng, 34))
    if nc:
        J[:nc, :8] = (pc["dC"] @ z - pc["dd"]).T
        J[:nc, 8:] = pc["C"] * D
    J[nc : nc + nf, :8] = dg
    J[nc + nf : nc + nf + ng, :8] = dth1
    J[nc + nf + ng :, :8] = -dth1
    return J


def _kkt_step(
    H: np.ndarray,
    q: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    d: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    active: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray | None:
    """min 1/2 x^T H x + q^T x s.t. A x = b, C x >= d, lo <= x <= hi, solved exactly as the
    equality-constrained KKT system of a guessed active set; None unless the guess is right
    (all constraints hold and the multipliers of the active inequalities are >= 0)."""
    rows, at_lo, at_hi = active
    n = H.shape[0]
    E = np.eye(n)
    G = np.vstack([A, C[rows], E[at_lo], E[at_hi]])
    rhs = np.concatenate([b, d[rows], lo[at_lo], hi[at_hi]])
    m = G.shape[0]
    if m > n:
        return None
    K = np.block([[H, -G.T], [G, np.zeros((m, m))]])
    try:
        sol = np.linalg.solve(K, np.concatenate([-q, rhs]))
    except np.linalg.LinAlgError:
        return None
    x, lam = sol[:n], sol[n:]
    ne, nr, nl = A.shape[0], len(rows), len(at_lo)
    mu_rows = lam[ne : ne + nr]
    mu_lo = lam[ne + nr : ne + nr + nl]
    mu_hi = -lam[ne + nr + nl :]
    tol = 1e-9
    if (
        np.min(C @ x - d, initial=0.0) < -tol
        or np.min(x - lo, initial=0.0) < -tol
        or np.min(hi - x, initial=0.0) < -tol
        or np.min(mu_rows, initial=0.0) < -tol
        or np.min(mu_lo, initial=0.0) < -tol
        or np.min(mu_hi, initial=0.0) < -tol
        or not np.all(np.isfinite(x))
    ):
        return None
    return x


def _random_starts(lo: np.ndarray, hi: np.ndarray, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return lo + (hi - lo) * rng.random((n, 8))


_WORKER_PROBLEM: GaitProblem | None = None


def _init_worker(problem: GaitProblem) -> None:
    global _WORKER_PROBLEM
    _WORKER_PROBLEM = problem


def _solve_index(args: tuple[int, np.ndarray]) -> Optimum:
    i, x = args
    assert _WORKER_PROBLEM is not None
    return _WORKER_PROBLEM.solve_from(x, i)


def distinct_minima(optima: list[Optimum], tol: float = 1e-4) -> int:
    """Number of distinct x0 among optima (greedy clustering, max-norm distance tol)."""
    centres: list[np.ndarray] = []
    for o in optima:
        if not any(np.max(np.abs(o.x0 - c)) < tol for c in centres):
            centres.append(o.x0)
    return len(centres)


def plan_statistics(optima: list[Optimum]) -> dict[str, Any]:
    """Fractions below thresholds, distinct minima, rank correlation |theta0+theta1| ~ energy."""
    from scipy.stats import spearmanr

    costs = np.array([o.cost if o.feasible else np.inf for o in optima])
    exact = [o for o in optima if o.exact]
    n = max(len(optima), 1)
    out: dict[str, Any] = {
        "starts": len(optima),
        "fraction_below_1e-8": float(np.sum(costs < 1e-8) / n),
        "fraction_below_1e-10": float(np.sum(costs < 1e-10) / n),
        "fraction_below_1e-12": float(np.sum(costs < 1e-12) / n),
        "distinct_minima": distinct_minima(optima),
        "distinct_exact": distinct_minima(exact),
        "spearman_abs_theta01_energy": None,
    }
    if len(exact) >= 3:
        a = np.abs([o.x0[0] + o.x0[1] for o in exact])
        e = np.array([o.energy for o in exact])
        out["spearman_abs_theta01_energy"] = float(spearmanr(a, e).statistic)
    if exact:
        qmax = np.max([np.max(np.abs(o.qc_minus)) for o in exact])
        out["max_abs_qc_minus_exact"] = float(qmax)
    return out


def plan_gait(
    p: BallWalkerParams,
    speed: float = 0.2,
    step_time: float = 0.5,
    starts: int = 100,
    seed: int = 0,
    workers: int = 1,
    bounded: bool = True,
    spec: BallWalkerSpec | None = None,
    box: str = "auto",
) -> GaitPlan:
    """Solve (33) from ``starts`` seeded random starts (uniform in the x0 box), in parallel.

    The result does not depend on ``workers`` (starts are drawn up front from the seed).
    """
    spec = spec or BallWalkerSpec()
    t0 = time.perf_counter()
    problem = GaitProblem(p, spec, float(speed), float(step_time), bounded, box)
    xs = _random_starts(problem.lo, problem.hi, int(starts), int(seed))
    jobs = list(enumerate(xs))
    if workers > 1 and len(jobs) > 1:
        ctx = mp.get_context("fork")
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(problem,)
        ) as ex:
            optima = list(ex.map(_solve_index, jobs, chunksize=max(1, len(jobs) // (4 * workers))))
    else:
        _init_worker(problem)
        optima = [_solve_index(j) for j in jobs]
    no_gait = (
        f"no exact cyclic gait (E < {spec.gait.exact_tol:g}) found at speed {speed} rad/s, "
        f"T = {step_time} s{' with the qc-/impulse bounds' if bounded else ''}"
    )
    plan = assemble_plan(
        optima, plan_statistics(optima), no_gait, t0, speed, step_time, bounded, p, spec
    )
    return with_realizability(plan, problem)


def with_realizability(plan: GaitPlan, problem: GaitProblem) -> GaitPlan:
    """plan.stats['realizability']: the best optimum's minimum normal forces, worst friction
    ratios and largest commands over its step on the plan's model (None without a gait)."""
    plan.stats["realizability"] = None if plan.best is None else problem.realizability(plan.best.x0)
    return plan


def assemble_plan(
    optima: list[Optimum],
    stats: dict[str, Any],
    no_gait_message: str,
    t0: float,
    speed: float,
    step_time: float,
    bounded: bool,
    p: BallWalkerParams,
    spec: BallWalkerSpec,
) -> GaitPlan:
    """The GaitPlan of a set of optima: best = the lowest-energy exact one; the message is
    ``no_gait_message`` when none is exact; wall time since ``t0`` (perf_counter, s)."""
    exact = [o for o in optima if o.exact]
    best = min(exact, key=lambda o: o.energy) if exact else None
    return GaitPlan(
        optima,
        best,
        len(exact) / max(len(optima), 1),
        time.perf_counter() - t0,
        float(step_time),
        float(speed),
        bounded,
        p,
        spec,
        stats,
        "" if exact else no_gait_message,
    )
