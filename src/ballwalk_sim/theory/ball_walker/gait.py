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
from ballwalk_sim.theory.ball_walker.gait_sqp import (
    gauss_newton,
    ineq_jacobian,
    project_start,
    random_starts,
)
from ballwalk_sim.theory.ball_walker.gait_statistics import plan_statistics
from ballwalk_sim.theory.ball_walker.lqr import (
    closed_loop_transition,
    design_lqr,
    torque_gramian,
)
from ballwalk_sim.theory.ball_walker.nonlinear_flow import H_CS, complex_step_points
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec, load_controller_spec

IMPULSE_SCALE = 100.0  # N s per NLP unit (variables are scaled for SLSQP)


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
        self.sqp_bounds = self.var_bounds()  # set again by each Gauss-Newton solve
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
        sysm = col.system_for(self.p, X[:, :4], XF, coll)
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
        return ineq_jacobian(pc, z, self.D, dg, self.theta1_rows)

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
        sysm = col.system_for(self.p, x0[:4], xf, self.spec.collision)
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
        sysm = col.system_for(self.p, x0[:4], xf, self.spec.collision)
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
        """x projected into the shrunk linear constraints (``gait_sqp.project_start``)."""
        return project_start(self, x)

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
                v, msg = gauss_newton(self, v0, self.spec.gait.maxiter)
            x_opt, fun = v[:8], self.objective(v)[0]
        except (ValueError, np.linalg.LinAlgError) as exc:
            x_opt, fun, msg = x_start, np.nan, f"solver error: {exc}"
        return self.score(np.clip(x_opt, self.lo, self.hi), fun, msg, start)


_WORKER_PROBLEM: GaitProblem | None = None


def _init_worker(problem: GaitProblem) -> None:
    global _WORKER_PROBLEM
    _WORKER_PROBLEM = problem


def _solve_index(args: tuple[int, np.ndarray]) -> Optimum:
    i, x = args
    assert _WORKER_PROBLEM is not None
    return _WORKER_PROBLEM.solve_from(x, i)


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
    spec = spec or load_controller_spec()
    t0 = time.perf_counter()
    problem = GaitProblem(p, spec, float(speed), float(step_time), bounded, box)
    xs = random_starts(problem.lo, problem.hi, int(starts), int(seed))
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
