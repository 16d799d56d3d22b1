"""The underactuated planar biped with semicircular feet: the paper's analytic prediction.

F. Asano, "Stability Analysis Method Independent of Numerical Integration for Limit Cycle
Walking with Constraint on Impact Posture", section V. Conventions (the paper's):
theta = [theta1, theta2] are the absolute angles of the stance and swing legs from the ground
normal, positive when the hip is ahead of that leg's foot (walking towards +x).
y = theta_H = theta1 - theta2 = S^T theta, S = [1, -1]; u_H enters (36) as
S u_H. Impact at theta1 = -theta2 = alpha; after relabelling theta1 = -theta2 = -alpha.

Geometry: leg length l = a + b; each leg is a point mass m at a above the foot end (b below the
hip) with an optional rotational inertia J about its own centre of mass (0 in the paper; the MJCF
carries a small one and the nonlinear reference includes it); point hip mass mH; feet are arcs of
radius r whose centre lies on the leg axis at l - r from the hip. The stance foot rolls without
slipping, so its arc centre is at (x0 + r theta1, r). Gravity may be tilted by ``slope`` (rad,
downhill towards +x) for passive walking; the controlled gait and its linearization are on level
ground.

No ODE solver is used for the analytic prediction: the restored energy (46) is one augmented
matrix exponential (Van Loan). Reference numeric step maps live in
``semicircular_biped_reference``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ballwalk_sim.errors import BallwalkError

S = np.array([1.0, -1.0])
ONES = np.array([1.0, 1.0])


@dataclass(frozen=True)
class BipedParams:
    """Physical parameters (SI): masses kg, lengths m, inertia kg m^2, angles rad."""

    m: float = 5.0  # leg point mass
    mH: float = 10.0  # hip point mass
    a: float = 0.5  # leg CoM above the foot end
    b: float = 0.5  # leg CoM below the hip
    r: float = 0.2  # foot arc radius
    alpha: float = 0.2  # half inter-leg angle at impact
    g: float = 9.81
    slope: float = 0.0  # ground incline, downhill towards +x
    J: float = 0.0  # leg rotational inertia about its own CoM

    @property
    def l(self) -> float:  # noqa: E743
        """Leg length (m)."""
        return self.a + self.b

    @property
    def K(self) -> float:
        """K = m (a - r) + (m + mH)(l - r) (kg m), the stance-leg gravity moment arm sum."""
        return self.m * (self.a - self.r) + (self.m + self.mH) * (self.l - self.r)

    def with_(self, **changes: float) -> BipedParams:
        return replace(self, **changes)

    def check(self) -> None:
        """Raise BallwalkError when the impact posture theta1 = -theta2 = alpha is unreachable."""
        if not (self.m > 0 and self.mH >= 0 and self.a > 0 and self.b > 0):
            raise BallwalkError("biped: leg_mass, a and b must be positive, hip_mass >= 0")
        if not 0.0 <= self.r < self.l:
            raise BallwalkError(
                f"biped: foot_radius {self.r:g} m must lie in [0, l) with l = a + b = {self.l:g} m"
            )
        if not 0.0 < self.alpha < math.pi / 2:
            raise BallwalkError(
                f"biped: alpha {self.alpha:g} rad must lie in (0, pi/2): the semicircular foot "
                "cannot touch down at a contact angle of 90 degrees or more"
            )
        hip_height = self.r + (self.l - self.r) * math.cos(self.alpha)
        if hip_height <= 0:
            raise BallwalkError("biped: the hip is below the ground at the impact posture")


# --- nonlinear model (36) -----------------------------------------------------------------


def gravity_vector(p: BipedParams) -> np.ndarray:
    """Gravity in the ground frame (x forward along the floor, z along its normal), m/s^2."""
    return p.g * np.array([math.sin(p.slope), -math.cos(p.slope)])


def _unit(th: float) -> np.ndarray:
    return np.array([math.sin(th), math.cos(th)])


def _dunit(th: float) -> np.ndarray:
    return np.array([math.cos(th), -math.sin(th)])


def points(p: BipedParams, th: np.ndarray) -> dict[str, np.ndarray]:
    """Positions (x, z) of the arc centres, masses, hip and feet with the stance contact at
    x = r theta1 (zero at theta1 = 0). Ground frame."""
    t1, t2 = float(th[0]), float(th[1])
    c1 = np.array([p.r * t1, p.r])
    hip = c1 + (p.l - p.r) * _unit(t1)
    c2 = hip - (p.l - p.r) * _unit(t2)
    return {
        "c1": c1,
        "contact1": c1 - np.array([0.0, p.r]),
        "m1": c1 + (p.a - p.r) * _unit(t1),
        "hip": hip,
        "m2": hip - p.b * _unit(t2),
        "c2": c2,
        "contact2": c2 - np.array([0.0, p.r]),
    }


def _mass_jacobians(p: BipedParams, th: np.ndarray) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(mass, J (2x2), dJ/dtheta contraction helpers) for the three point masses.

    Returns (mass, J, H) where J = d pos / d theta and H[k] = d J / d theta_k (2x2 each).
    """
    t1, t2 = float(th[0]), float(th[1])
    out = []
    for mass, arm in ((p.m, p.a - p.r), (p.mH, p.l - p.r)):
        J = np.zeros((2, 2))
        J[:, 0] = np.array([p.r, 0.0]) + arm * _dunit(t1)
        H0 = np.zeros((2, 2))
        H0[:, 0] = -arm * _unit(t1)
        out.append((mass, J, (H0, np.zeros((2, 2)))))
    J = np.zeros((2, 2))
    J[:, 0] = np.array([p.r, 0.0]) + (p.l - p.r) * _dunit(t1)
    J[:, 1] = -p.b * _dunit(t2)
    H0 = np.zeros((2, 2))
    H0[:, 0] = -(p.l - p.r) * _unit(t1)
    H1 = np.zeros((2, 2))
    H1[:, 1] = p.b * _unit(t2)
    out.append((p.m, J, (H0, H1)))
    return out


def mass_matrix(p: BipedParams, th: np.ndarray) -> np.ndarray:
    """M(theta) of (36) (kg m^2), including the legs' own rotational inertia J."""
    M = p.J * np.eye(2)
    for mass, J, _ in _mass_jacobians(p, th):
        M += mass * J.T @ J
    return M


def potential(p: BipedParams, th: np.ndarray) -> float:
    """Gravitational potential energy (J), zero reference at the ground-frame origin."""
    g = gravity_vector(p)
    pts = points(p, th)
    return float(-(p.m * g @ pts["m1"] + p.mH * g @ pts["hip"] + p.m * g @ pts["m2"]))


def bias(p: BipedParams, th: np.ndarray, thd: np.ndarray) -> np.ndarray:
    """h(theta, thetadot) of (36): Coriolis/centrifugal plus gravity terms (N m)."""
    g = gravity_vector(p)
    h = np.zeros(2)
    for mass, J, (H0, H1) in _mass_jacobians(p, th):
        jdot = H0 * thd[0] + H1 * thd[1]
        h += mass * J.T @ (jdot @ thd)
        h -= mass * J.T @ g
    return h


def energy(p: BipedParams, th: np.ndarray, thd: np.ndarray) -> float:
    """Total mechanical energy of the nonlinear model (J)."""
    return float(0.5 * thd @ mass_matrix(p, th) @ thd + potential(p, th))


def mass_matrix_closed_form(p: BipedParams, th: np.ndarray) -> np.ndarray:
    """M(theta) of the paper's equation of motion (36) written out (J = 0): an independent check."""
    t1, t2 = th
    m, mH, a, b, r, l = p.m, p.mH, p.a, p.b, p.r, p.l
    M11 = m * ((a - r) ** 2 + r**2 + 2 * r * (a - r) * math.cos(t1)) + (m + mH) * (
        (l - r) ** 2 + r**2 + 2 * r * (l - r) * math.cos(t1)
    )
    M12 = -m * b * (r * math.cos(t2) + (l - r) * math.cos(t1 - t2))
    return np.array([[M11, M12], [M12, m * b**2]]) + p.J * np.eye(2)


def bias_closed_form(p: BipedParams, th: np.ndarray, thd: np.ndarray) -> np.ndarray:
    """h(theta, thetadot) of (36) written out (level ground): an independent check."""
    t1, t2 = th
    d1, d2 = thd
    m, b, r, l, g, K = p.m, p.b, p.r, p.l, p.g, p.K
    h1 = (
        -r * K * math.sin(t1) * d1**2
        + m * b * (r * math.sin(t2) - (l - r) * math.sin(t1 - t2)) * d2**2
        - g * K * math.sin(t1)
    )
    h2 = m * b * ((l - r) * math.sin(t1 - t2) * d1**2 + g * math.sin(t2))
    return np.array([h1, h2])


def dynamics_scalar(
    p: BipedParams, t1: float, t2: float, d1: float, d2: float
) -> tuple[float, float, float, float, float]:
    """(M11, M12, M22, h1, h2) of (36) in plain floats (hot path of the ODE references).

    The closed forms of (36) extended by the legs' inertia J and a slope
    (gravity tilted by gamma: the potential gains -g sin(gamma) x terms); tests check them
    against the generic Jacobian form of ``mass_matrix`` / ``bias``.
    """
    m, mH, a, b, r, J = p.m, p.mH, p.a, p.b, p.r, p.J
    l = a + b
    K = m * (a - r) + (m + mH) * (l - r)
    c1, s1 = math.cos(t1), math.sin(t1)
    c2, s2 = math.cos(t2), math.sin(t2)
    c12, s12 = math.cos(t1 - t2), math.sin(t1 - t2)
    gc, gs = p.g * math.cos(p.slope), p.g * math.sin(p.slope)
    M11 = (
        m * ((a - r) ** 2 + r * r + 2 * r * (a - r) * c1)
        + (m + mH) * ((l - r) ** 2 + r * r + 2 * r * (l - r) * c1)
        + J
    )
    M12 = -m * b * (r * c2 + (l - r) * c12)
    M22 = m * b * b + J
    h1 = (
        -r * K * s1 * d1 * d1
        + m * b * (r * s2 - (l - r) * s12) * d2 * d2
        - gc * K * s1
        - gs * ((2 * m + mH) * r + K * c1)
    )
    h2 = m * b * ((l - r) * s12 * d1 * d1 + gc * s2 + gs * c2)
    return M11, M12, M22, h1, h2


# --- impact (38) -----------------------------------------------------------------------------


def impact_posture(p: BipedParams) -> np.ndarray:
    """theta^- = [alpha, -alpha] (rad)."""
    return np.array([p.alpha, -p.alpha])


def _extended(p: BipedParams, th: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floating-base model q_e = (x_hip, z_hip, theta1, theta2): mass matrix M_e, the rolling
    Jacobian of the new (swing) foot's contact point and that of the old stance foot."""
    t1, t2 = float(th[0]), float(th[1])
    Me = np.zeros((4, 4))
    Me[:2, :2] = p.mH * np.eye(2)
    for k, t in ((2, t1), (3, t2)):
        Jm = np.zeros((2, 4))
        Jm[:, :2] = np.eye(2)
        Jm[:, k] = -p.b * _dunit(t)
        Me += p.m * Jm.T @ Jm
        Me[k, k] += p.J

    def contact_jac(k: int, t: float) -> np.ndarray:
        # material point of the arc touching the ground: v_c - r thetadot e_x
        Jc = np.zeros((2, 4))
        Jc[:, :2] = np.eye(2)
        Jc[:, k] = -(p.l - p.r) * _dunit(t) - np.array([p.r, 0.0])
        return Jc

    return Me, contact_jac(3, t2), contact_jac(2, t1)


def impact_map(
    p: BipedParams, hip_locked: bool = True, theta_minus: np.ndarray | None = None
) -> np.ndarray:
    """Xi of (38): post-impact [new stance, new swing] rates from pre-impact [stance, swing].

    Solves the impulse equations of the floating-base model: M_e (qd+ - qd-) = A^T Lambda with
    A qd+ = 0, A = rolling contact of the new foot (+ the hip lock S^T qd+ = 0 when hip_locked);
    the old stance foot leaves the ground without impulse. Relabelling included.
    theta_minus: pre-impact posture [phi, -phi] (default [alpha, -alpha]); with
    hip_locked=False this is the classic passive compass-gait impact (two momentum balances).
    """
    th = impact_posture(p) if theta_minus is None else np.asarray(theta_minus, dtype=float)
    Me, Jnew, _ = _extended(p, th)
    A = np.vstack([Jnew, [0.0, 0.0, 1.0, -1.0]]) if hip_locked else Jnew
    nc = A.shape[0]
    kkt = np.zeros((4 + nc, 4 + nc))
    kkt[:4, :4] = Me
    kkt[:4, 4:] = -A.T
    kkt[4:, :4] = A
    Xi = np.zeros((2, 2))
    for j in range(2):
        thd = np.eye(2)[j]
        qd = _pre_impact_extended_velocity(p, th, thd)
        sol = np.linalg.solve(kkt, np.concatenate([Me @ qd, np.zeros(nc)]))
        Xi[:, j] = [sol[3], sol[2]]  # relabel: old swing -> new stance
    return Xi


def _pre_impact_extended_velocity(p: BipedParams, th: np.ndarray, thd: np.ndarray) -> np.ndarray:
    """Floating-base velocity while rolling on the stance foot (hip velocity from theta1dot)."""
    hip_vel = thd[0] * (np.array([p.r, 0.0]) + (p.l - p.r) * _dunit(th[0]))
    return np.array([hip_vel[0], hip_vel[1], thd[0], thd[1]])


def xi1_impulse(p: BipedParams) -> float:
    """xi_1 of (38)-(39) from the impulse equations: (Xi [1, 1]^T)_1."""
    return float((impact_map(p) @ ONES)[0])


def xi1_angular_momentum(p: BipedParams) -> float:
    """xi_1 from conservation of angular momentum about the new contact point.

    Before impact the locked body rotates about the old contact point P_o, after about the new
    one P_n: xi1 = (sum m (q - P_n).(q - P_o) + 2 J) / (sum m |q - P_n|^2 + 2 J).
    """
    pts = points(p, impact_posture(p))
    po, pn = pts["contact1"], pts["contact2"]
    num = 2 * p.J
    den = 2 * p.J
    for key, mass in (("m1", p.m), ("hip", p.mH), ("m2", p.m)):
        q = pts[key]
        num += mass * (q - pn) @ (q - po)
        den += mass * (q - pn) @ (q - pn)
    return float(num / den)


def old_foot_liftoff_speed(p: BipedParams) -> float:
    """Normal velocity (m/s per rad/s of pre-impact speed) of the old stance foot's contact
    point just after the hip-locked impact; positive means it lifts off (assumption of (38))."""
    th = impact_posture(p)
    Me, Jnew, Jold = _extended(p, th)
    A = np.vstack([Jnew, [0.0, 0.0, 1.0, -1.0]])
    kkt = np.zeros((7, 7))
    kkt[:4, :4] = Me
    kkt[:4, 4:] = -A.T
    kkt[4:, :4] = A
    qd = _pre_impact_extended_velocity(p, th, ONES)
    sol = np.linalg.solve(kkt, np.concatenate([Me @ qd, np.zeros(3)]))
    return float((Jold @ sol[:4])[1])


def inertia_impact(p: BipedParams) -> float:
    """The paper's I' = 1^T M(alpha) 1 (kg m^2), M(alpha) at theta1 = -theta2 = alpha."""
    return float(ONES @ mass_matrix(p, np.array([p.alpha, -p.alpha])) @ ONES)


# --- linearization (37) and output following (40) ---------------------------------------------


def linearization(p: BipedParams) -> tuple[np.ndarray, np.ndarray]:
    """M0 = M(0), G0 = d^2 V / d theta^2 at 0 on level ground: (37)."""
    q = p.with_(slope=0.0)
    M0 = mass_matrix(q, np.zeros(2))
    G0 = np.diag([-q.g * q.K, q.m * q.b * q.g])
    return M0, G0


def inertia_linear(p: BipedParams) -> float:
    """1^T M0 1 (kg m^2): the rigid-body inertia of the linearized model."""
    M0, _ = linearization(p)
    return float(ONES @ M0 @ ONES)


def closed_loop(p: BipedParams) -> tuple[np.ndarray, np.ndarray]:
    """A (4x4), B (4,) of x' = A x + B yddot_d under u_H of (40), x = [theta, thetadot]."""
    M0, G0 = linearization(p)
    Mi = np.linalg.inv(M0)
    s = float(S @ Mi @ S)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Mi @ (np.eye(2) - np.outer(S, S) @ Mi / s) @ G0
    B = np.zeros(4)
    B[2:] = Mi @ S / s
    return A, B


def n_row(p: BipedParams) -> np.ndarray:
    """N = S^T M0^-1 G0 / (S^T M0^-1 S) of (44) (1x2, N m/rad)."""
    M0, G0 = linearization(p)
    Mi = np.linalg.inv(M0)
    return (S @ Mi @ G0) / float(S @ Mi @ S)


def u_linear(p: BipedParams, t: float, tset: float, th: np.ndarray) -> float:
    """u_H of (40) (N m)."""
    M0, G0 = linearization(p)
    Mi = np.linalg.inv(M0)
    return float((ydd_desired(p.alpha, tset, t) + S @ Mi @ G0 @ th) / (S @ Mi @ S))


# --- desired output (41) -------------------------------------------------------------------


def y_desired(alpha: float, tset: float, t: float) -> float:
    """y_d(t) of (41) (rad): -2 alpha -> 2 alpha, the quintic with zero end rates and
    accelerations (numerics.quintic_zero_accel(-2 alpha, 0, 2 alpha, 0) in tau = t / T_set)
    written out for the controller's inner loop; tests/test_biped_theory.py checks the two."""
    if t >= tset:
        return 2 * alpha
    tau = max(t, 0.0) / tset
    return -2 * alpha + 4 * alpha * tau**3 * (10 - 15 * tau + 6 * tau**2)


def yd_desired(alpha: float, tset: float, t: float) -> float:
    """dy_d/dt (rad/s)."""
    if t >= tset or t <= 0:
        return 0.0
    tau = t / tset
    return 4 * alpha * 30 * tau**2 * (1 - tau) ** 2 / tset


def ydd_desired(alpha: float, tset: float, t: float) -> float:
    """d^2 y_d/dt^2 (rad/s^2)."""
    if t >= tset or t <= 0:
        return 0.0
    tau = t / tset
    return 4 * alpha * 60 * tau * (1 - tau) * (1 - 2 * tau) / tset**2
