"""Single-support dynamics of the ball walker: the paper's linear model (1)-(2) and a nonlinear
reference model of the same system (used to check the linearization).

Coordinates (spec): theta = [theta0, theta1, theta2, l] (rad, rad, rad, m), clockwise positive,
x forward, y up, floor y = 0. theta0: cylinder roll; theta1: foot roll on the cylinder; theta2:
ankle angle; l: leg-length change (L = L0 + l). State x = [theta, thetadot]; input
u = [tau2 (ankle torque, N m), f (leg force beyond the static m2 g, N)].

Kinematics (no slip): cylinder centre c = (r0 theta0, r0); contact angle a = theta0 + theta1;
ankle pA = c + r0 (sin a - theta1 cos a, cos a + theta1 sin a); lump mass
pM = pA + L (sin b, cos b), b = a + theta2; the lump (m2, I2) rotates with the leg (angle b).

Swing leg (``params.with_swing_mass``; the paper's model has none): with m_swing > 0 the swing
leg is a rigid part of the lump, its CoM d_swing below the hip along the stance leg,
pS = pM - d_swing (sin b, cos b) = pA + (L - d_swing) (sin b, cos b), its inertia I_swing turning
with b: a second lump at e = L0 - d_swing + l from the ankle. The stance leg's static force is
then (m2 + m_swing) g (``BallWalkerParams.m_carried``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ballwalk_sim.theory.ball_walker.params import BallWalkerParams


@dataclass(frozen=True)
class LinearModel:
    """M theta'' + G theta = [0, 0, tau2, f], eq. (1); xdot = A x + B u, eq. (2)."""

    M: np.ndarray  # (4, 4) kg m^2 / kg
    G: np.ndarray  # (4, 4) N m / rad
    A: np.ndarray  # (8, 8)
    B: np.ndarray  # (8, 2)


def mass_matrix_linear(p: BallWalkerParams) -> np.ndarray:
    """M of eq. (1), with M3 = m2 L0^2 + I2 (the seed's 'm2 l0^2' is an OCR error)."""
    L1 = 2.0 * p.r0 + p.L0
    M1 = p.m0 * p.r0**2 + 4.0 * p.m1 * p.r0**2 + p.m2 * L1**2
    M2 = p.m2 * p.L0 * L1 + p.I2
    M3 = p.m2 * p.L0**2 + p.I2
    inertia = p.I0 + p.I1 + p.I2
    M = np.array(
        [
            [M1 + inertia, M2 + p.I1, M2, 0.0],
            [M2 + p.I1, M3 + p.I1, M3, 0.0],
            [M2, M3, M3, 0.0],
            [0.0, 0.0, 0.0, p.m2],
        ]
    )
    if p.m_swing:
        M += _swing_mass_linear(p)
    return M


def _swing_mass_linear(p: BallWalkerParams) -> np.ndarray:
    """The swing leg's part of M at the upright state (module docstring): m_swing v v^T on the
    ankle-relative lever v = (2 r0 + e0, e0, e0, 0), m_swing on l and I_swing on b, with
    e0 = L0 - d_swing (the lump's terms of (1) with m2, I2, L0 -> m_swing, I_swing, e0)."""
    e0 = p.L0 - p.d_swing
    v = np.array([2.0 * p.r0 + e0, e0, e0, 0.0])
    eb = np.array([1.0, 1.0, 1.0, 0.0])
    out = p.m_swing * np.outer(v, v) + p.I_swing * np.outer(eb, eb)
    out[3, 3] += p.m_swing
    return out


def stiffness_linear(p: BallWalkerParams) -> np.ndarray:
    """G of eq. (1), corrected: G22 = -(k - G1) (the flat sole rolling on the cylinder raises
    the ankle, a restoring stiffness the printed G misses). k = m2 g L0, G1 = (m1 + m2) g r0."""
    k = p.m2 * p.g * p.L0
    G1 = (p.m1 + p.m2) * p.g * p.r0
    if p.m_swing:  # the swing leg: a second lump at e0 = L0 - d_swing (module docstring)
        k += p.m_swing * p.g * (p.L0 - p.d_swing)
        G1 += p.m_swing * p.g * p.r0
    return -np.array(
        [
            [G1 + k, k, k, 0.0],
            [k, k - G1, k, 0.0],
            [k, k, k, 0.0],
            [0.0, 0.0, 0.0, 0.0],
        ]
    )


INPUT_SELECT = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])  # tau2 -> theta2, f -> l


def linear_model(p: BallWalkerParams) -> LinearModel:
    """M, G, A, B of eqs. (1)-(2)."""
    M = mass_matrix_linear(p)
    G = stiffness_linear(p)
    Minv = np.linalg.inv(M)
    A = np.zeros((8, 8))
    A[:4, 4:] = np.eye(4)
    A[4:, :4] = -Minv @ G
    B = np.zeros((8, 2))
    B[4:, :] = Minv @ INPUT_SELECT
    return LinearModel(M, G, A, B)


# --- nonlinear single-support model ---------------------------------------------------------


def positions(p: BallWalkerParams, theta: np.ndarray) -> dict[str, np.ndarray]:
    """World positions (x, y) of the cylinder centre, ankle and lump mass, and the angles
    (cylinder theta0, foot a, lump b), for configuration ``theta`` (4,)."""
    t0, t1, t2, l = theta
    a = t0 + t1
    b = a + t2
    c = np.array([p.r0 * t0, p.r0])
    pA = c + p.r0 * np.array([np.sin(a) - t1 * np.cos(a), np.cos(a) + t1 * np.sin(a)])
    pM = pA + (p.L0 + l) * np.array([np.sin(b), np.cos(b)])
    return {"c": c, "pA": pA, "pM": pM, "a": a, "b": b}


def jacobians(p: BallWalkerParams, theta: np.ndarray) -> dict[str, np.ndarray]:
    """Jacobians d(position or angle)/d theta: 'c', 'A', 'M' (2x4) and 'a', 'b', 'th0' (4,)."""
    t0, t1, t2, l = theta
    r0, L = p.r0, p.L0 + l
    a = t0 + t1
    b = a + t2
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    Jc = np.array([[r0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    # eq. (26): R11 = r0 (1 + cos a + theta1 sin a), R12 = r0 theta1 sin a, ...
    JA = np.array(
        [
            [r0 * (1.0 + ca + t1 * sa), r0 * t1 * sa, 0.0, 0.0],
            [r0 * (t1 * ca - sa), r0 * t1 * ca, 0.0, 0.0],
        ]
    )
    Jb = np.array([1.0, 1.0, 1.0, 0.0])
    JM = JA + np.array([[L * cb, L * cb, L * cb, sb], [-L * sb, -L * sb, -L * sb, cb]])
    e = L - p.d_swing  # the swing leg's CoM from the ankle along the leg
    JS = JA + np.array([[e * cb, e * cb, e * cb, sb], [-e * sb, -e * sb, -e * sb, cb]])
    return {
        "c": Jc,
        "A": JA,
        "M": JM,
        "S": JS,
        "th0": np.array([1.0, 0.0, 0.0, 0.0]),
        "a": np.array([1.0, 1.0, 0.0, 0.0]),
        "b": Jb,
    }


def mass_matrix(p: BallWalkerParams, theta: np.ndarray) -> np.ndarray:
    """Configuration-dependent mass matrix of the nonlinear model (4x4)."""
    J = jacobians(p, theta)
    M = (
        p.m0 * J["c"].T @ J["c"]
        + p.I0 * np.outer(J["th0"], J["th0"])
        + p.m1 * J["A"].T @ J["A"]
        + p.I1 * np.outer(J["a"], J["a"])
        + p.m2 * J["M"].T @ J["M"]
        + p.I2 * np.outer(J["b"], J["b"])
    )
    if p.m_swing:
        M += p.m_swing * J["S"].T @ J["S"] + p.I_swing * np.outer(J["b"], J["b"])
    return M


def potential(p: BallWalkerParams, theta: np.ndarray) -> float:
    """Gravitational potential energy (J), floor at y = 0."""
    pos = positions(p, theta)
    V = p.g * (p.m0 * pos["c"][1] + p.m1 * pos["pA"][1] + p.m2 * pos["pM"][1])
    if p.m_swing:
        V += p.g * p.m_swing * (pos["pM"][1] - p.d_swing * np.cos(pos["b"]))
    return V


def gravity_force(p: BallWalkerParams, theta: np.ndarray) -> np.ndarray:
    """Generalized gravity force dV/dtheta (4,) (analytic, via the Jacobians)."""
    J = jacobians(p, theta)
    down = np.array([0.0, 1.0])
    out = p.g * (p.m0 * down @ J["c"] + p.m1 * down @ J["A"] + p.m2 * down @ J["M"])
    if p.m_swing:
        out += p.g * p.m_swing * down @ J["S"]
    return out


def bias_force(
    p: BallWalkerParams, theta: np.ndarray, thetadot: np.ndarray, h: float = 1e-6
) -> np.ndarray:
    """Velocity-product (Coriolis/centripetal) force sum m J^T (Jdot thetadot) (4,).

    Jdot thetadot is the directional derivative of J along thetadot (central difference,
    error O(h^2)); angular Jacobians are constant, so only the point masses contribute.
    """
    Jp = jacobians(p, theta + h * thetadot)
    Jm = jacobians(p, theta - h * thetadot)
    J = jacobians(p, theta)
    out = np.zeros(4)
    masses = (("A", p.m1), ("M", p.m2)) + ((("S", p.m_swing),) if p.m_swing else ())
    for key, mass in masses:
        jdot_qdot = (Jp[key] - Jm[key]) @ thetadot / (2.0 * h)
        out += mass * J[key].T @ jdot_qdot
    return out


def nonlinear_rhs(p: BallWalkerParams, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """xdot of the nonlinear single-support model; u = [tau2, f] with f beyond the static m2 g.

    M(theta) theta'' + C(theta, thetadot) + dV/dtheta = [0, 0, tau2, f + m2 g], so that the
    upright state with u = 0 is an equilibrium (the static leg force balances the lump and the
    swing leg, ``m_carried``).
    """
    theta, thetadot = x[:4], x[4:]
    tau = np.array([0.0, 0.0, u[0], u[1] + p.m_carried * p.g])
    qdd = np.linalg.solve(
        mass_matrix(p, theta), tau - bias_force(p, theta, thetadot) - gravity_force(p, theta)
    )
    return np.concatenate([thetadot, qdd])


def com_position(p: BallWalkerParams, theta: np.ndarray) -> np.ndarray:
    """Lump-mass position relative to the cylinder centre, eq. (23) (2,)."""
    t0, t1, t2, l = theta[0], theta[1], theta[2], theta[3]
    a = t0 + t1
    b = a + t2
    L = p.L0 + l
    return np.array(
        [
            p.r0 * (np.sin(a) - t1 * np.cos(a)) + L * np.sin(b),
            p.r0 * (np.cos(a) + t1 * np.sin(a)) + L * np.cos(b),
        ]
    )


def linearize_nonlinear(p: BallWalkerParams, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """A, B of the nonlinear model at the upright equilibrium by central finite differences."""
    x0 = np.zeros(8)
    u0 = np.zeros(2)
    A = np.zeros((8, 8))
    B = np.zeros((8, 2))
    for i in range(8):
        e = np.zeros(8)
        e[i] = h
        A[:, i] = (nonlinear_rhs(p, x0 + e, u0) - nonlinear_rhs(p, x0 - e, u0)) / (2 * h)
    for i in range(2):
        e = np.zeros(2)
        e[i] = h * 1e3
        B[:, i] = (nonlinear_rhs(p, x0, u0 + e) - nonlinear_rhs(p, x0, u0 - e)) / (2 * h * 1e3)
    return A, B


def stiffness_fd(p: BallWalkerParams, h: float = 1e-5) -> np.ndarray:
    """Hessian of the potential at theta = 0 by central differences of dV/dtheta (4x4).

    At the equilibrium the static leg force m2 g does work on l, so the stiffness seen by
    (1) is d/dtheta (dV/dtheta - [0, 0, 0, m2 g])."""
    Gm = np.zeros((4, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        Gm[:, i] = (gravity_force(p, e) - gravity_force(p, -e)) / (2 * h)
    return Gm
