"""The solver of the gait NLP (33) (``gait.GaitProblem``): Gauss-Newton over QPs with an exact
active-set KKT polish, and the projection of random starts onto the linear constraints."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import proxsuite

if TYPE_CHECKING:  # the problem's type only: gait imports this module
    from ballwalk_sim.theory.ball_walker.gait import GaitProblem

FORCE_SCREEN = 400.0  # N: realizability rows above this are left out of one Gauss-Newton QP
EQ_TOL = 1e-10  # max |(27), (32) residual| of a converged Gauss-Newton point


def violation(problem: GaitProblem, v: np.ndarray, with_eq: bool = True, tol: float = 0.0) -> float:
    """l1 constraint violation (equalities optional: restore() keeps them at rounding)."""
    lo = np.array([b[0] if b[0] is not None else -np.inf for b in problem.sqp_bounds])
    hi = np.array([b[1] if b[1] is not None else np.inf for b in problem.sqp_bounds])
    out = float(
        np.sum(np.maximum(-problem.ineq(v) - tol, 0.0))
        + np.sum(np.maximum(lo - v - tol, 0.0))
        + np.sum(np.maximum(v - hi - tol, 0.0))
    )
    if with_eq:
        out += float(np.sum(np.abs(problem.eq(v))))
    return out


def gauss_newton(
    problem: GaitProblem, v: np.ndarray, max_iter: int, verbose: bool = False
) -> tuple[np.ndarray, str]:
    """Gauss-Newton over QPs (SQP with the Gauss-Newton Hessian J^T J and Levenberg
    damping): each step solves the QP of the linearized residual, equalities (27), (32)
    and inequalities (cones, approach, (31), variable bounds) with proxqp; the cone and
    approach rows are elastic (l1 slack, the standard S-l1-QP), steps are accepted on the
    l1 merit function. Zero-residual (exact) gaits converge quadratically. "converged": E <
    1e-22, the inequalities and the equalities (max |(27), (32)| < EQ_TOL) hold; a start with
    E ~ 0 that violates the equalities (an exact gait of another speed) is solved on, the
    merit then with their l1 violation added."""
    problem.sqp_bounds = problem.var_bounds()
    lo = np.array([b[0] if b[0] is not None else -1e20 for b in problem.sqp_bounds])
    hi = np.array([b[1] if b[1] is not None else 1e20 for b in problem.sqp_bounds])
    rho, mu_merit = 1e-8, 1e3
    nc = problem._pieces(v[:8])["C"].shape[0]
    nf = 1 if problem.realizable else 0  # one shared l-inf slack for the realizability rows
    nfr = problem.force_rows(v[:8])[0].shape[0]

    # the equalities enter the l1 merit only once E ~ 0 with them violated (a warm start from
    # another problem's exact gait, e.g. another speed): elsewhere the QP step's linearized
    # (27), (32) and restore() carry them, and the merit stays E + inequality violation
    with_eq = False

    def merit(w: np.ndarray) -> float:
        r, _ = problem.residual(w)
        return 0.5 * float(r @ r) + mu_merit * violation(problem, w, with_eq, 1e-13)

    phi = merit(v)
    status = "max_iter"
    n = 34 + nc + nf
    active = None
    keep_prev: np.ndarray | None = None
    for _ in range(max_iter):
        r, Jr = problem.residual(v)
        h, Jh = problem.eq(v), problem.eq_jac(v)
        g, Jg = problem.ineq(v), problem.ineq_jac(v)
        # realizability rows far from their limit are screened out of this QP (a step
        # moves them far less than FORCE_SCREEN); the merit function keeps them all
        keep = np.ones(len(g), bool)
        keep[nc : nc + nfr] = g[nc : nc + nfr] < FORCE_SCREEN
        if keep_prev is None or not np.array_equal(keep, keep_prev):
            active = None
        keep_prev = keep
        g, Jg = g[keep], Jg[keep]
        nfk = int(np.sum(keep[nc : nc + nfr]))
        if 0.5 * r @ r < 1e-22 and violation(problem, v, False, 1e-12) < 1e-10:
            if np.max(np.abs(h)) < EQ_TOL:
                status = "converged"
                break
            if not with_eq:
                with_eq = True
                phi = merit(v)
        Hx = Jr.T @ Jr + rho * np.eye(34)
        qx = Jr.T @ r
        blo, bhi = lo - v, hi - v
        # active-set step (exact KKT, deterministic); proxqp when the guess fails
        dv = kkt_step(Hx, qx, Jh, -h, Jg, -g, blo, bhi, active) if active else None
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
                polished = kkt_step(Hx, qx, Jh, -h, Jg, -g, blo, bhi, active)
                if polished is not None:
                    dv = polished
                else:
                    active = None
            else:
                active = None
        if verbose:
            print(
                f"E={0.5 * r @ r:.3e} viol={violation(problem, v):.3e} rho={rho:.1e} "
                f"|dv|={np.abs(dv).max():.2e} active={active is not None}"
            )
        if rho <= 1e-8 and np.max(np.abs(dv)) < 1e-10 * max(1.0, float(np.max(np.abs(v)))):
            status = "stationary"
            break
        accepted = False
        for step in (1.0, 0.5, 0.25, 0.1):
            w = problem.restore(v + step * dv)
            pw = merit(w)
            if verbose:
                rr, _ = problem.residual(w)
                print(
                    f"   step {step}: E={0.5 * rr @ rr:.3e} "
                    f"viol={violation(problem, w, False, 1e-13):.3e} phi={phi:.3e}"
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


def project_start(problem: GaitProblem, x: np.ndarray) -> np.ndarray:
    """Closest x0 to a random draw that satisfies the linear constraints (31), (32) and the
    box, each tightened by ``shrink`` (a fraction of its width) so that starts lie inside
    the feasible set rather than on its faces and corners (a plain projection piles the
    infeasible draws onto the boundary, biasing starts towards constrained minima)."""
    ng = problem.theta1_rows.shape[0]
    shrink = problem.start_shrink
    c, w = 0.5 * (problem.lo + problem.hi), 0.5 * (problem.hi - problem.lo) * (1.0 - shrink)
    t1c, t1w = (
        0.5 * (problem.t1_lo + problem.t1_hi),
        0.5 * (problem.t1_hi - problem.t1_lo) * (1 - shrink),
    )
    res = proxsuite.proxqp.dense.solve(
        np.eye(8),
        -x,
        problem.a_speed[None, :],
        np.array([problem.speed * problem.T]),
        problem.theta1_rows,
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
    C = np.vstack([problem.theta1_rows, -problem.theta1_rows])
    d = np.concatenate([np.full(ng, t1c - t1w), np.full(ng, -(t1c + t1w))])
    lo, hi = c - w, c + w
    for tol in (1e-9, 1e-7, 1e-5):
        act = (
            np.where(C @ xs - d < tol)[0],
            np.where(xs - lo < tol)[0],
            np.where(hi - xs < tol)[0],
        )
        exact = kkt_step(
            np.eye(8),
            -x,
            problem.a_speed[None, :],
            np.array([problem.speed * problem.T]),
            C,
            d,
            lo,
            hi,
            act,
        )
        if exact is not None:
            return exact
    return xs


def ineq_jacobian(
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


def kkt_step(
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


def random_starts(lo: np.ndarray, hi: np.ndarray, n: int, seed: int) -> np.ndarray:
    """n seeded starts drawn uniformly in the box [lo, hi] (n, 8)."""
    rng = np.random.default_rng(seed)
    return lo + (hi - lo) * rng.random((n, 8))
