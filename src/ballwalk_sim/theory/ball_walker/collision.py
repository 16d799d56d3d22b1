"""Collision model of the support exchange, eqs. (9)-(29), corrected as in the spec.

Unknowns qdot = [qo+ (3) | qs+ (5) | qc+ (5) | qc- (5) | F0 | F1 | F2 | F3] (26); 23 rows
Q qdot = b, eq. (27): momentum (17a)-(17c), rolling (19b), no slip of the new foot (20) and of
the old foot (21b), hip velocity equal from both legs before (22a) and after (22b).
qo = [xo, yo, theta0] (cylinder), a leg q = [x, y, alpha, theta2, l] (ankle position, foot
angle, ankle angle, leg change), positions relative to the cylinder centre (xo = yo = 0).
Impulses (N s, world frame): F0 floor -> cylinder, F1 cylinder -> new (swing) foot,
F2 cylinder -> old (support) foot, F3 support leg -> swing leg at the hip.

Q has rank 23 and a 3-dim null space: the fit (29) min 1/2 |P qdot - thetadot_target|^2 over
Q qdot = b and the cones (18) is solved in the null-space parametrization (equalities
eliminated first), as a 3-variable QP through qpsolvers' "proxqp" (proxsuite), then polished
on its active set (an exact KKT solve). Every function here accepts complex inputs, so the gait
optimizer differentiates it by complex steps (exact to rounding).

Impact model (controller spec ``[collision] impact_model``): "paper" is (17b) as written, the
swing leg's lump share beta I2 turning at the swing leg's rate b_c- = alphadot + theta2dot of
qc- before the impact. "rigid-lump" gives that share the rate of the lump the walker actually
has before the impact, the stance leg's b_s- = theta0dot + theta1dot + theta2dot of x- (the
single-support model's lump, and MuJoCo's): (17b)'s pre-impact momentum M_C qc- becomes
(M_C - beta I2 e_b e_b^T) qc- + beta I2 b_s- e_b. Measured (analysis.ball_walker_impact): the
paper's map starts with beta I2 (b_c- - b_s-) = 1.34 N m s no rigid lump has at the nominal
contact-mode impact and misses MuJoCo's F1 by 0.22 relative; the rigid-lump map by 0.014.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BoundsSpec, CollisionSpec

N_Z = 26
PAPER_IMPACT = "paper"
RIGID_LUMP = "rigid-lump"
IMPACT_MODELS = (PAPER_IMPACT, RIGID_LUMP)
IDX = {
    "qo+": slice(0, 3),
    "qs+": slice(3, 8),
    "qc+": slice(8, 13),
    "qc-": slice(13, 18),
    "F0": slice(18, 20),
    "F1": slice(20, 22),
    "F2": slice(22, 24),
    "F3": slice(24, 26),
}


@dataclass(frozen=True)
class ImpactOptions:
    """What the impact needs beyond the old support leg's final state.

    theta_c: the swing leg's configuration at touchdown in its own linear coordinates
        [theta0, theta1, theta2, l] (theta0 relative to the new foot).
    target_rates: thetadot the fit (29) aims at (the plan's initial rates); needed when
        qc_minus is None.
    collision: mu, which cones are enforced, the lump-mass share beta.
    bounds: bounds on qc- and the impulses; None = unbounded (paper-literal).
    """

    theta_c: np.ndarray
    target_rates: np.ndarray | None = None
    collision: CollisionSpec = field(default_factory=CollisionSpec)
    bounds: BoundsSpec | None = field(default_factory=BoundsSpec)


@dataclass
class ImpactResult:
    """Outcome of one impact. x_plus: the new stance leg's linear state (8,)."""

    status: str
    x_plus: np.ndarray
    qc_minus: np.ndarray
    qo_plus: np.ndarray
    qs_plus: np.ndarray
    qc_plus: np.ndarray
    F0: np.ndarray
    F1: np.ndarray
    F2: np.ndarray
    F3: np.ndarray
    z: np.ndarray
    e_state: float
    residual: float  # max |Q z - b|
    active: list[str]
    cone_ok: bool  # all cones (18) that are enforced hold (always checked for F0, F1)


# --- kinematics of one leg --------------------------------------------------------------------


def leg_geometry(p: BallWalkerParams, theta: np.ndarray) -> dict:
    """Ankle position (relative to the cylinder centre), foot angle alpha, lambda = -r0 theta1,
    lump angle b and length L of a leg in configuration theta = [theta0, theta1, theta2, l]
    (theta may carry leading batch axes: theta[..., k])."""
    theta = np.asarray(theta)
    t0, t1, t2, l = theta[..., 0], theta[..., 1], theta[..., 2], theta[..., 3]
    a = t0 + t1
    b = a + t2
    sa, ca = np.sin(a), np.cos(a)
    x = p.r0 * (sa - t1 * ca)
    y = p.r0 * (ca + t1 * sa)
    return {
        "x": x,
        "y": y,
        "alpha": a,
        "lam": -p.r0 * t1,
        "b": b,
        "L": p.L0 + l,
        "sa": sa,
        "ca": ca,
        "sb": np.sin(b),
        "cb": np.cos(b),
        "t1": t1,
    }


def _dtype(*arrays) -> type:
    return np.result_type(float, *[np.asarray(a).dtype for a in arrays])


def _T(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def leg_jacobians(p: BallWalkerParams, g: dict, dt: type) -> dict[str, np.ndarray]:
    """J_OC (14) foot material point at the contact, J_CO (12) cylinder point at the contact,
    J_MC (16) hip (batch axes first)."""
    lam, sa, ca, sb, cb, L = g["lam"], g["sa"], g["ca"], g["sb"], g["cb"], g["L"]
    batch = np.shape(sa)
    J_OC = np.zeros((*batch, 2, 5), dtype=dt)
    J_OC[..., 0, 0] = 1.0
    J_OC[..., 1, 1] = 1.0
    J_OC[..., 0, 2] = lam * sa
    J_OC[..., 1, 2] = lam * ca
    J_CO = np.zeros((*batch, 2, 3), dtype=dt)
    J_CO[..., 0, 0] = 1.0
    J_CO[..., 1, 1] = 1.0
    J_CO[..., 0, 2] = p.r0 * ca
    J_CO[..., 1, 2] = -p.r0 * sa
    J_M = np.zeros((*batch, 2, 5), dtype=dt)
    J_M[..., 0, 0] = 1.0
    J_M[..., 1, 1] = 1.0
    J_M[..., 0, 2] = L * cb
    J_M[..., 0, 3] = L * cb
    J_M[..., 1, 2] = -L * sb
    J_M[..., 1, 3] = -L * sb
    J_M[..., 0, 4] = sb
    J_M[..., 1, 4] = cb
    return {"OC": J_OC, "CO": J_CO, "M": J_M}


def leg_mass_matrix(p: BallWalkerParams, J_M: np.ndarray, beta: float) -> np.ndarray:
    """M_leg = m1 J_A^T J_A + I1 e_a e_a^T + beta (m2 J_M^T J_M + I2 e_b e_b^T) (spec)."""
    M = beta * p.m2 * (_T(J_M) @ J_M)
    M[..., 0, 0] += p.m1
    M[..., 1, 1] += p.m1
    M[..., 2, 2] += p.I1 + beta * p.I2
    M[..., 2, 3] += beta * p.I2
    M[..., 3, 2] += beta * p.I2
    M[..., 3, 3] += beta * p.I2
    return M


def support_velocities(p: BallWalkerParams, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """qo- (25) and qs- (26) from the support leg's linear state x (8,) (batch axes first)."""
    x = np.asarray(x)
    t0, t1 = x[..., 0], x[..., 1]
    d0, d1, d2, dl = x[..., 4], x[..., 5], x[..., 6], x[..., 7]
    a = t0 + t1
    sa, ca = np.sin(a), np.cos(a)
    R11 = p.r0 * (1.0 + ca + t1 * sa)
    R12 = p.r0 * t1 * sa
    R21 = p.r0 * (t1 * ca - sa)
    R22 = p.r0 * t1 * ca
    qo = np.stack([p.r0 * d0, 0.0 * d0, d0], axis=-1)
    qs = np.stack([R11 * d0 + R12 * d1, R21 * d0 + R22 * d1, d0 + d1, d2, dl], axis=-1)
    return qo, qs


@dataclass
class CollisionSystem:
    """Q qdot = b (27), the selector P of (28) and the geometry the constraints need."""

    Q: np.ndarray
    b: np.ndarray
    P: np.ndarray
    geo_c: dict
    geo_s: dict
    J_c: dict
    J_s: dict
    qo_minus: np.ndarray
    qs_minus: np.ndarray


def _mv(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (M @ v[..., None])[..., 0]


def collision_system(
    p: BallWalkerParams,
    theta_c: np.ndarray,
    x_sf: np.ndarray,
    beta: float = 0.5,
    impact_model: str = PAPER_IMPACT,
) -> CollisionSystem:
    """Build (27) for a swing leg touching down in configuration theta_c (4,) while the support
    leg is in state x_sf (8,) (complex inputs and leading batch axes allowed); impact_model
    "paper" | "rigid-lump" sets the swing leg's lump momentum before the impact (module doc)."""
    if impact_model not in IMPACT_MODELS:
        raise ValueError(
            f"impact model must be one of {', '.join(IMPACT_MODELS)}, got '{impact_model}'"
        )
    theta_c, x_sf = np.asarray(theta_c), np.asarray(x_sf)
    dt = _dtype(theta_c, x_sf)
    batch = np.broadcast_shapes(theta_c.shape[:-1], x_sf.shape[:-1])
    gc = leg_geometry(p, theta_c)
    gs = leg_geometry(p, x_sf[..., :4])
    Jc = leg_jacobians(p, gc, dt)
    Js = leg_jacobians(p, gs, dt)
    MC = leg_mass_matrix(p, Jc["M"], beta)
    MS = leg_mass_matrix(p, Js["M"], beta)
    MO = np.diag([p.m0, p.m0, p.I0]).astype(dt)
    JFO = np.array([[1.0, 0.0, -p.r0], [0.0, 1.0, 0.0]], dtype=dt)
    qo_m, qs_m = support_velocities(p, x_sf)
    Q = np.zeros((*batch, 23, N_Z), dtype=dt)
    b = np.zeros((*batch, 23), dtype=dt)
    o, s, c, cm = slice(0, 3), slice(3, 8), slice(8, 13), slice(13, 18)
    f0, f1, f2, f3 = slice(18, 20), slice(20, 22), slice(22, 24), slice(24, 26)
    # (17a) M_O qo+ - J_FO^T F0 + J_CO^T F1 + J_SO^T F2 = M_O qo-
    r = slice(0, 3)
    Q[..., r, o] = MO
    Q[..., r, f0] = -JFO.T
    Q[..., r, f1] = _T(Jc["CO"])
    Q[..., r, f2] = _T(Js["CO"])
    b[..., r] = _mv(MO, qo_m)
    # (17b) M_C (qc+ - qc-) - J_OC^T F1 - J_MC^T F3 = 0
    r = slice(3, 8)
    Q[..., r, c] = MC
    Q[..., r, cm] = -MC
    Q[..., r, f1] = -_T(Jc["OC"])
    Q[..., r, f3] = -_T(Jc["M"])
    if impact_model == RIGID_LUMP:
        # the lump share beta I2 turns at b_s- (the stance leg's lump), not at e_b . qc-
        # e_b = d b / d qc = the alpha and theta2 rows/columns
        lump = beta * p.I2
        Q[..., 5:7, 15:17] += lump
        b_s = x_sf[..., 4] + x_sf[..., 5] + x_sf[..., 6]
        b[..., 5] += lump * b_s
        b[..., 6] += lump * b_s
    # (17c) M_S qs+ - J_OS^T F2 + J_MS^T F3 = M_S qs-
    r = slice(8, 13)
    Q[..., r, s] = MS
    Q[..., r, f2] = -_T(Js["OC"])
    Q[..., r, f3] = _T(Js["M"])
    b[..., r] = _mv(MS, qs_m)
    # (19b) J_FO qo+ = 0
    Q[..., 13:15, o] = JFO
    # (20) J_CO qo+ - J_OC qc+ = 0
    Q[..., 15:17, o] = Jc["CO"]
    Q[..., 15:17, c] = -Jc["OC"]
    # (21b) J_SO qo+ - J_OS qs+ = 0
    Q[..., 17:19, o] = Js["CO"]
    Q[..., 17:19, s] = -Js["OC"]
    # (22a) -J_MC qc- = -J_MS qs-
    Q[..., 19:21, cm] = -Jc["M"]
    b[..., 19:21] = -_mv(Js["M"], qs_m)
    # (22b) J_MS qs+ - J_MC qc+ = 0
    Q[..., 21:23, s] = Js["M"]
    Q[..., 21:23, c] = -Jc["M"]
    return CollisionSystem(Q, b, selector_P(), gc, gs, Jc, Js, qo_m, qs_m)


def system_for(
    p: BallWalkerParams, theta_c: np.ndarray, x_sf: np.ndarray, coll: CollisionSpec
) -> CollisionSystem:
    """``collision_system`` with the spec's lump share beta and impact model."""
    return collision_system(p, theta_c, x_sf, coll.beta, coll.impact_model)


def selector_P() -> np.ndarray:
    """P of (28): thetadot_c0 = [theta0dot, alphadot_c - theta0dot, theta2dot_c, ldot_c]."""
    P = np.zeros((4, N_Z))
    P[0, 2] = 1.0
    P[1, 2] = -1.0
    P[1, 10] = 1.0
    P[2, 11] = 1.0
    P[3, 12] = 1.0
    return P


def inequality_rows(
    sysm: CollisionSystem,
    coll: CollisionSpec,
    bounds: BoundsSpec | None,
    include_box: bool = True,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """C z >= d: the enforced cones (18) and, when bounded, the bounds on qc- and impulses
    (include_box False leaves out the plain component bounds, for callers that impose them as
    variable bounds; the approach-speed rows stay). Batch axes of sysm come first."""
    dt = sysm.Q.dtype
    batch = sysm.Q.shape[:-2]
    rows: list[np.ndarray] = []
    rhs: list = []
    names: list[str] = []

    def add(sl: slice, v, value, name: str) -> None:
        row = np.zeros((*batch, N_Z), dtype=dt)
        row[..., sl] = v
        rows.append(row)
        rhs.append(np.broadcast_to(np.asarray(value, dtype=dt), batch))
        names.append(name)

    mu = coll.mu
    if coll.cone_f0:
        add(IDX["F0"], np.array([1.0, mu]), 0.0, "cone F0+")
        add(IDX["F0"], np.array([-1.0, mu]), 0.0, "cone F0-")
    for on, geo, key in ((coll.cone_f1, sysm.geo_c, "F1"), (coll.cone_f2, sysm.geo_s, "F2")):
        if on:
            sa, ca = geo["sa"], geo["ca"]
            add(IDX[key], np.stack([mu * sa + ca, mu * ca - sa], axis=-1), 0.0, f"cone {key}+")
            add(IDX[key], np.stack([mu * sa - ca, mu * ca + sa], axis=-1), 0.0, f"cone {key}-")
    if bounds is not None and include_box:
        lims = (
            (0, bounds.v_max, "xdot"),
            (1, bounds.v_max, "ydot"),
            (2, bounds.rate_max, "alphadot"),
            (3, bounds.rate_max, "theta2dot"),
            (4, bounds.ldot_max, "ldot"),
        )
        for k, lim, nm in lims:
            add(slice(13 + k, 14 + k), -1.0, -lim, f"qc- {nm} <= max")
            add(slice(13 + k, 14 + k), 1.0, -lim, f"qc- {nm} >= -max")
    if bounds is not None:
        # approach speed into the cylinder surface: -n . (J_OC qc- - J_CO qo-) in [0, max]
        n = np.stack([sysm.geo_c["sa"], sysm.geo_c["ca"]], axis=-1)
        coef = -(n[..., None, :] @ sysm.J_c["OC"])[..., 0, :]
        shift = -_mv(sysm.J_c["CO"], sysm.qo_minus)
        shift = -np.sum(n * shift, axis=-1)  # approach = coef . qc- - shift
        add(IDX["qc-"], coef, shift, "approach >= 0")
        add(IDX["qc-"], -coef, -shift - bounds.approach_max, "approach <= max")
    if bounds is not None and include_box:
        for key in ("F0", "F1", "F2", "F3"):
            start = IDX[key].start
            for k in range(2):
                sl = slice(start + k, start + k + 1)
                add(sl, -1.0, -bounds.impulse_max, f"{key}[{k}] <= max")
                add(sl, 1.0, -bounds.impulse_max, f"{key}[{k}] >= -max")
    if not rows:
        return np.zeros((*batch, 0, N_Z), dtype=dt), np.zeros((*batch, 0), dtype=dt), names
    return np.stack(rows, axis=-2), np.stack(rhs, axis=-1), names


# --- small QPs ------------------------------------------------------------------------------


def null_space(Q: np.ndarray, b: np.ndarray, rank: int = 23) -> tuple[np.ndarray, np.ndarray]:
    """Particular (min-norm) solution z_p and an orthonormal null-space basis N of Q z = b."""
    U, sv, Vt = np.linalg.svd(Q)
    z_p = Vt[:rank].T @ ((U[:, :rank].T @ b) / sv[:rank])
    return z_p, Vt[rank:].T


def solve_small_qp(
    H: np.ndarray, g: np.ndarray, C: np.ndarray, d: np.ndarray
) -> tuple[str, np.ndarray | None]:
    """min 1/2 w^T H w + g^T w s.t. C w >= d (H symmetric PSD): see solve_lsq_qp."""
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    lam = np.maximum(lam, 1e-14 * max(float(np.sum(np.abs(lam))), 1e-300))
    R = np.sqrt(lam)[:, None] * V.T
    c = (V.T @ g) / np.sqrt(lam)
    return solve_lsq_qp(R, c, C, d)


# a singular value of the fit (29) below this fraction of the largest is a flat direction (the
# rigid-lump map has one: a swing velocity that changes no post-impact rate); it is given this
# weight, so the QP stays strictly convex and well conditioned. The paper's map's smallest
# singular value is ~1e-4 of the largest (measured), far above: its fit is unchanged.
FLAT_FIT = 1e-6


def whiten(R: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """w = S u with |R w + c|^2 = |u + g_u|^2 + const (thin SVD of R, no squaring of its
    condition number; a flat direction weighted FLAT_FIT); returns (S, g_u)."""
    U, sv, Vt = np.linalg.svd(R, full_matrices=False)
    sv = np.maximum(sv, FLAT_FIT * max(float(sv.max(initial=0.0)), 1e-300))
    return Vt.T / sv, U.T @ c


def solve_lsq_qp(
    R: np.ndarray, c: np.ndarray, C: np.ndarray, d: np.ndarray
) -> tuple[str, np.ndarray | None]:
    """min 1/2 |R w + c|^2 s.t. C w >= d with proxqp, polished on the active set.

    The fit has a nearly flat direction (singular value ~1e-5 of R in the unbounded fit,
    whose optimum lies at |w| ~ 1e3), so it is solved in whitened variables w = S u (the
    objective becomes 1/2 |u + g_u|^2) with unit-norm constraint rows; proxqp then converges
    at tight tolerance and the KKT polish is well conditioned."""
    S, gu = whiten(R, c)
    n = S.shape[1]
    if C.shape[0] == 0:
        return "ok", S @ (-gu)
    Cu = C @ S
    scale = np.maximum(np.linalg.norm(Cu, axis=1), 1e-300)
    Cu, du = Cu / scale[:, None], d / scale
    Hu = np.eye(n)
    status, u = _proxqp(Hu, gu, Cu, du)
    if u is None:
        # proxqp gave up (it is slow to certify infeasibility): the exact active-set
        # enumeration decides, small problems only
        if n <= 3 and Cu.shape[0] <= 40:
            u = enumerate_active_sets(Hu, gu, Cu, du)
            if u is None:
                return "qp_infeasible", None
            status = "ok (active-set enumeration after proxqp failure)"
        else:
            return status, None
    u = _polish(Hu, gu, Cu, du, u)
    w = S @ u
    # feasibility in the problem's own units (rows of C normalized), not only the whitened ones
    row = np.maximum(np.linalg.norm(C, axis=1), 1e-300)
    if np.min(Cu @ u - du) < -1e-7 or np.min((C @ w - d) / row) < -1e-7:
        return "qp_infeasible", w
    return status, w


def _proxqp(H, g, C, d) -> tuple[str, np.ndarray | None]:
    """proxqp through qpsolvers (G w <= h form); if it reports failure, the same solver once more
    through proxsuite's dense API in the two-sided form d <= C w (measured: on some of these
    problems proxqp flags a feasible one-sided G w <= h problem as primal infeasible)."""
    from qpsolvers import Problem, solve_problem

    try:
        sol = solve_problem(
            Problem(H, g, -C, -d), solver="proxqp", eps_abs=1e-11, eps_rel=0.0, max_iter=300
        )
        if sol.found and np.all(np.isfinite(sol.x)):
            return "ok", np.asarray(sol.x)
        import proxsuite

        res = proxsuite.proxqp.dense.solve(
            H, g, None, None, C, d, np.full(len(d), 1e30), eps_abs=1e-11, eps_rel=0.0, max_iter=300
        )
    except Exception as exc:  # a solver crash is reported as a status
        return f"qp_error: {type(exc).__name__}: {exc}", None
    status = str(res.info.status).rsplit(".", 1)[-1].lower()
    if status == "proxqp_solved" and np.all(np.isfinite(res.x)):
        return "ok", np.asarray(res.x)
    return f"qp_failed: {status}", None


def _polish(H, g, C, d, w) -> np.ndarray:
    """Exact KKT solve on the active set proxqp found (several identification tolerances);
    if none gives a KKT point, the exact active-set enumeration (small problems)."""
    n = H.shape[0]
    for tol in (1e-9, 1e-7, 1e-5, 1e-3):
        act = np.where(C @ w - d < tol)[0]
        k = len(act)
        if k > n:
            continue
        Ca = C[act]
        K = np.block([[H, -Ca.T], [Ca, np.zeros((k, k))]])
        try:
            sol = np.linalg.solve(K, np.concatenate([-g, d[act]]))
        except np.linalg.LinAlgError:
            continue
        w_new, lam = sol[:n], sol[n:]
        if np.min(C @ w_new - d, initial=0.0) >= -1e-10 and (k == 0 or np.min(lam) >= -1e-9):
            return w_new
    if n <= 3 and C.shape[0] <= 12:
        w_e = enumerate_active_sets(H, g, C, d)
        if w_e is not None:
            return w_e
    return w


def enumerate_active_sets(
    H: np.ndarray, g: np.ndarray, C: np.ndarray, d: np.ndarray
) -> np.ndarray | None:
    """Independent solve of min 1/2 w^T H w + g^T w s.t. C w >= d by enumerating active sets
    (small n only): the feasible KKT point with nonnegative multipliers of lowest cost."""
    n = H.shape[0]
    best, best_cost = None, np.inf
    m = C.shape[0]
    for k in range(0, min(n, m) + 1):
        for act in itertools.combinations(range(m), k):
            Ca = C[list(act)]
            K = np.block([[H, -Ca.T], [Ca, np.zeros((k, k))]])
            try:
                sol = np.linalg.solve(K, np.concatenate([-g, d[list(act)]]))
            except np.linalg.LinAlgError:
                continue
            w, lam = sol[:n], sol[n:]
            if np.min(C @ w - d, initial=0.0) < -1e-9 * (1 + np.abs(d).max(initial=0)):
                continue
            if k and np.min(lam) < -1e-9:
                continue
            cost = 0.5 * w @ H @ w + g @ w
            if cost < best_cost - 1e-15:
                best, best_cost = w, cost
    return best


# --- the impact -----------------------------------------------------------------------------


def fit_qp(
    p: BallWalkerParams,
    sysm: CollisionSystem,
    target: np.ndarray,
    coll: CollisionSpec,
    bounds: BoundsSpec | None,
) -> tuple[str, np.ndarray | None, dict]:
    """The fit (29) in the null-space parametrization: returns (status, z, pieces)."""
    z_p, N = null_space(sysm.Q, sysm.b)
    PN = sysm.P @ N
    c = sysm.P @ z_p - target
    C, d, names = inequality_rows(sysm, coll, bounds)
    Cw, dw = C @ N, d - C @ z_p
    status, w = solve_lsq_qp(PN, c, Cw, dw)
    pieces = {
        "z_p": z_p,
        "N": N,
        "R": PN,
        "c": c,
        "Cw": Cw,
        "dw": dw,
        "names": names,
        "C": C,
        "d": d,
    }
    if w is None:
        return status, None, pieces
    return status, z_p + N @ w, pieces


def project_qc_minus(sysm: CollisionSystem, qc: np.ndarray) -> np.ndarray:
    """Closest qc- satisfying the hip-velocity constraint (22a) J_MC qc- = J_MS qs-."""
    J = sysm.J_c["M"]
    r = J @ qc - sysm.J_s["M"] @ sysm.qs_minus
    return qc - J.T @ np.linalg.solve(J @ J.T, r)


def solve_impact(
    p: BallWalkerParams,
    xs_minus: np.ndarray,
    qc_minus: np.ndarray | None,
    options: ImpactOptions,
) -> ImpactResult:
    """Support exchange: old support leg state xs_minus (8,) -> new stance leg state x_plus.

    qc_minus None: fit it by the QP (29) towards options.target_rates, with the enforced cones
    and (unless options.bounds is None) the bounds. qc_minus given: apply the collision map to
    that swing velocity (projected onto (22a)); the cones are then only checked (cone_ok).
    """
    xs_minus = np.asarray(xs_minus, dtype=float)
    theta_c = np.asarray(options.theta_c, dtype=float)
    coll = options.collision
    sysm = system_for(p, theta_c, xs_minus, coll)
    if qc_minus is None:
        if options.target_rates is None:
            raise ValueError("solve_impact: target_rates needed to fit qc-")
        target = np.asarray(options.target_rates, dtype=float)
        status, z, pieces = fit_qp(p, sysm, target, coll, options.bounds)
        C, d, names = pieces["C"], pieces["d"], pieces["names"]
    else:
        target = None
        qc = project_qc_minus(sysm, np.asarray(qc_minus, dtype=float))
        Sel = np.zeros((5, N_Z))
        Sel[:, 13:18] = np.eye(5)
        A_ = np.vstack([sysm.Q, Sel])
        z = np.linalg.lstsq(A_, np.concatenate([sysm.b, qc]), rcond=None)[0]
        status = "ok"
        C, d, names = inequality_rows(sysm, coll, None)
    if z is None:
        nan5 = np.full(5, np.nan)
        return ImpactResult(
            status,
            np.full(8, np.nan),
            nan5,
            np.full(3, np.nan),
            nan5,
            nan5,
            *(np.full(2, np.nan) for _ in range(4)),
            np.full(N_Z, np.nan),
            np.nan,
            np.nan,
            [],
            False,
        )
    slack = C @ z - d if C.shape[0] else np.zeros(0)
    scale = np.maximum(np.linalg.norm(C, axis=1), 1e-300) if C.shape[0] else np.zeros(0)
    active = [names[i] for i in range(len(names)) if slack[i] / scale[i] < 1e-7]
    cone_ok = all(
        slack[i] / scale[i] >= -1e-7 for i in range(len(names)) if names[i].startswith("cone")
    )
    rates = sysm.P @ z
    e_state = 0.5 * float(np.sum((rates - target) ** 2)) if target is not None else 0.0
    return ImpactResult(
        status=status,
        x_plus=np.concatenate([theta_c, rates]),
        qc_minus=z[IDX["qc-"]].copy(),
        qo_plus=z[IDX["qo+"]].copy(),
        qs_plus=z[IDX["qs+"]].copy(),
        qc_plus=z[IDX["qc+"]].copy(),
        F0=z[IDX["F0"]].copy(),
        F1=z[IDX["F1"]].copy(),
        F2=z[IDX["F2"]].copy(),
        F3=z[IDX["F3"]].copy(),
        z=z,
        e_state=e_state,
        residual=float(np.max(np.abs(sysm.Q @ z - sysm.b))),
        active=active,
        cone_ok=bool(cone_ok),
    )


def swing_pose(p: BallWalkerParams, theta_c: np.ndarray) -> np.ndarray:
    """Swing-leg pose [x, y, alpha, theta2, l] (relative to the cylinder centre) of theta_c."""
    g = leg_geometry(p, np.asarray(theta_c, dtype=float))
    return np.array([g["x"], g["y"], g["alpha"], theta_c[2], theta_c[3]], dtype=float)
