"""Underactuated rimless wheel with torso: the paper's analytic prediction (no ODE solver).

F. Asano, "Stability Analysis Method Independent of Numerical Integration for Limit Cycle
Walking with Constraint on Impact Posture", sections II-IV.

Coordinates (the paper's): theta1 is the stance-leg angle from the floor normal, positive
when the hub is ahead of the contact point (walking towards +x); theta2 is the absolute torso
angle; the output is y = theta1 - theta2 = S^T theta with S = [1, -1]; u enters eq. (1) as S u.
Impact at theta1 = alpha/2, theta2 = 0; after relabelling theta1 = -alpha/2. Speeds are the
stance angular speed theta1_dot (rad/s), positive forward.

The paper's analytic prediction: R-bar (5), epsilon (15), quintic y_d (10), the closed-loop
linear stance dynamics (12)-(13), the restored energy (26) as an affine function of the
pre-impact speed, C2 C1 C0 (20)-(21) from one augmented matrix exponential (Van Loan; no ODE
solver), the equilibrium speed (22), Q-bar (33), an integration-free validity verdict and the
deadbeat T_set. The reference numeric step maps are in ``rimless_wheel_reference``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from ballwalk_sim.numerics import (
    quintic_in_time,
    quintic_zero_accel,
)


@dataclass(frozen=True)
class WheelParams:
    """Physical parameters (SI). The paper's model is foot_radius = wheel_inertia = slope = 0.

    M: mass at the hub (kg); l: leg length, hub to ground with a vertical spoke (m);
    I: torso inertia about the hub joint (kg m^2); g: gravity (m/s^2); n_spokes: legs
    (alpha = 2 pi / n_spokes); foot_radius: round foot radius (m); wheel_inertia: inertia of
    the wheel about the hub (kg m^2); slope: ground incline (rad, downhill towards +x).
    """

    M: float = 2.0
    l: float = 1.0
    I: float = 1.0
    g: float = 9.81
    n_spokes: int = 8
    foot_radius: float = 0.0
    wheel_inertia: float = 0.0
    slope: float = 0.0

    @property
    def alpha(self) -> float:
        """Angle between adjacent spokes (rad)."""
        return 2.0 * math.pi / self.n_spokes

    def point_foot(self) -> WheelParams:
        """The paper's model: point feet, massless wheel, level ground."""
        return replace(self, foot_radius=0.0, wheel_inertia=0.0, slope=0.0)


# --- the paper's closed forms ---------------------------------------------------------


def total_inertia(p: WheelParams) -> float:
    """I' = M l^2 + I, total inertia about the stance-leg end (kg m^2), eq. (15)."""
    return p.M * p.l**2 + p.I


def rbar(p: WheelParams) -> float:
    """Impact transition R-bar = (M l^2 cos(alpha) + I) / (M l^2 + I), eq. (5)."""
    return (p.M * p.l**2 * math.cos(p.alpha) + p.I) / total_inertia(p)


def epsilon(p: WheelParams) -> float:
    """Energy-loss coefficient epsilon = R-bar^2, eq. (15)."""
    return rbar(p) ** 2


def omega_hat(p: WheelParams) -> float:
    """omega-hat = sqrt(g/l) sqrt(M l^2 / (M l^2 + I)) (rad/s), eq. (12)."""
    return math.sqrt(p.g / p.l) * math.sqrt(p.M * p.l**2 / total_inertia(p))


def quintic_coefficients(alpha: float, tset: float) -> np.ndarray:
    """Coefficients a_k of y_d(t) = sum_k a_k t^k on [0, T_set), eq. (10) (k = 0..5)."""
    return quintic_in_time(quintic_zero_accel(-alpha / 2, 0.0, alpha / 2, 0.0), tset)


def desired_output(t: float | np.ndarray, alpha: float, tset: float):
    """(y_d, y_d_dot, y_d_ddot) of eq. (10) at time ``t`` since impact (rad, rad/s, rad/s^2):
    the quintic of ``quintic_coefficients`` written out in s = t / T_set (the same numbers
    as the nonlinear reference always used; tests/test_rimless_theory.py checks the two)."""
    t_arr = np.asarray(t, dtype=float)
    s = np.clip(t_arr / tset, 0.0, 1.0)
    y = alpha * (6 * s**5 - 15 * s**4 + 10 * s**3) - alpha / 2
    yd = alpha / tset * (30 * s**4 - 60 * s**3 + 30 * s**2)
    ydd = alpha / tset**2 * (120 * s**3 - 180 * s**2 + 60 * s)
    after = t_arr >= tset
    yd = np.where(after, 0.0, yd)
    ydd = np.where(after, 0.0, ydd)
    if np.ndim(t) == 0:
        return float(y), float(yd), float(ydd)
    return y, yd, ydd


def _monomial_generator(n: int) -> np.ndarray:
    """Generator of m_k = t^k / k! (k < n): d m_k / dt = m_{k-1}."""
    H = np.zeros((n, n))
    for k in range(1, n):
        H[k, k - 1] = 1.0
    return H


def expm_small(A: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small dense matrix: scaling and squaring with Taylor order 10.

    Used instead of ``scipy.linalg.expm``, whose LAPACK calls are slow under BLAS thread
    contention on small shared machines; after scaling to a 1-norm <= 1/8 the truncation
    error is below (1/8)^11 / 11! ~ 2e-18 relative.
    """
    norm = float(np.max(np.sum(np.abs(A), axis=0)))
    s = max(0, math.ceil(math.log2(norm * 8.0))) if norm > 0.125 else 0
    X = A / (2.0**s)
    eye = np.eye(A.shape[0])
    E = eye + X / 10.0
    for k in range(9, 0, -1):  # Horner: I + X/1 (I + X/2 (I + ...))
        E = eye + (X @ E) / k
    for _ in range(s):
        E = E @ E
    return E


def _stance_generator(p: WheelParams, tset: float, n_int: int = 0) -> np.ndarray:
    """Generator of Z = [theta1, theta1_dot, m0..m3, zeta_0..zeta_{n_int-1}] for eq. (13).

    m_k = t^k / k! carry y_d_ddot (a cubic) as states; zeta_0' = theta1, zeta_k' = zeta_{k-1},
    so zeta_k(T) = int_0^T (T - s)^k / k! theta1(s) ds (a linear functional of theta1).
    """
    a = quintic_coefficients(p.alpha, tset)
    # y_d_ddot = sum_k (k+2)(k+1) a_{k+2} t^k, k = 0..3, and t^k = k! m_k
    ydd = np.array([(k + 2) * (k + 1) * a[k + 2] * math.factorial(k) for k in range(4)])
    b = p.I / total_inertia(p)
    n = 6 + n_int
    G = np.zeros((n, n))
    G[0, 1] = 1.0
    G[1, 0] = omega_hat(p) ** 2
    G[1, 2:6] = b * ydd
    for k in range(3):
        G[3 + k, 2 + k] = 1.0
    if n_int:
        G[6, 0] = 1.0
        for k in range(1, n_int):
            G[6 + k, 5 + k] = 1.0
    return G


@dataclass(frozen=True)
class StanceCoefficients:
    """Affine maps from the post-impact speed v+ (rad/s) produced by one matrix exponential.

    theta_T = th0 + th1 v+, theta_dot_T = om0 + om1 v+ at t = T_set (rad, rad/s);
    J = j0 + j1 v+ is the integral of y_d_dot * theta1 over [0, T_set] (rad^2).
    C2, C1, C0 as in eqs. (20)-(21) (functions of the pre-impact speed v-).
    """

    th0: float
    th1: float
    om0: float
    om1: float
    j0: float
    j1: float
    C2: float
    C1: float
    C0: float
    phi_step: np.ndarray  # e^{G T/n}: propagates [theta1, theta1_dot, beta m0..m3] one sample
    beta: float  # scale of the monomial states
    samples: int  # n


def stance_coefficients(p: WheelParams, tset: float, samples: int = 32) -> StanceCoefficients:
    """C2, C1, C0 of eqs. (20)-(21) without an ODE solver (augmented matrix exponential).

    eq. (26) needs J = int_0^T y_d_dot(s) theta1(s) ds. Expanding the quartic y_d_dot about
    s = T, y_d_dot(s) = sum_k (-1)^k q^(k)(T) (T - s)^k / k!, so J = sum_k (-1)^k q^(k)(T)
    zeta_k(T), where the zeta_k are repeated integrals of theta1 appended to the linear state
    (Van Loan's construction): one exponential of an 11 x 11 matrix gives theta1(T),
    theta1_dot(T) and J, each affine in v+. The exponential is taken over T / samples
    (samples a power of two) and squared up, which also yields the one-sample propagator used
    by the existence check. The monomial states are scaled by ``beta`` to balance the matrix.
    """
    if not tset > 0:
        raise ValueError("T_set must be positive")
    a = quintic_coefficients(p.alpha, tset)
    qc = [(j + 1) * a[j + 1] for j in range(5)]  # y_d_dot = sum_j qc_j s^j
    coef = np.array(
        [
            (-1) ** k * sum(qc[j] * math.perm(j, k) * tset ** (j - k) for j in range(k, 5))
            for k in range(5)
        ]
    )
    G = _stance_generator(p, tset, n_int=5)
    beta = max(1.0, float(np.max(np.abs(G[1, 2:6]))) * tset)
    G[1, 2:6] /= beta  # states beta * m_k
    squarings = round(math.log2(samples))
    E_step = expm_small(G * (tset / 2**squarings))
    E = E_step
    for _ in range(squarings):
        E = E @ E
    row = coef @ E[6:11, :6]  # J as a linear functional of Z0 (zeta(0) = 0)
    # Z0 = [-alpha/2, v+, beta, 0, 0, 0]
    h = p.alpha / 2
    j1, j0 = row[1], -h * row[0] + beta * row[2]
    th1, th0 = E[0, 1], -h * E[0, 0] + beta * E[0, 2]
    om1, om0 = E[1, 1], -h * E[1, 0] + beta * E[1, 2]
    R = rbar(p)
    k = p.I * omega_hat(p) ** 2
    # Delta E = -I omega_hat^2 J = -C1 v- - C0 with v+ = R v-, eqs. (26)-(27)
    C1 = k * R * j1
    C0 = k * j0
    C2 = 0.5 * total_inertia(p) * (1.0 - epsilon(p))  # eq. (21)
    return StanceCoefficients(
        th0, th1, om0, om1, j0, j1, C2, C1, C0, E_step[:6, :6].copy(), beta, 2**squarings
    )


@dataclass(frozen=True)
class AnalyticPrediction:
    """The paper's analytic prediction at one T_set (speeds in rad/s)."""

    tset: float
    valid: bool
    reason: str
    rbar: float
    C2: float
    C1: float
    C0: float
    vminus_eq: float | None
    vplus_eq: float | None
    qbar: float | None
    step_period: float | None

    @property
    def multiplier(self) -> float | None:
        """lambda = Q-bar * R-bar, the multiplier of the pre-impact speed error (32)."""
        return None if self.qbar is None else self.qbar * self.rbar


def _free_reach_time(p: WheelParams, theta: float, omega: float) -> float | None:
    """Time for the free linear motion theta'' = w^2 theta from (theta, omega) to reach alpha/2.

    theta(t) = A e^{wt} + B e^{-wt}. Starting inside (-alpha/2, alpha/2) it reaches alpha/2
    iff A > 0 (if it first moves back, its minimum 2 sqrt(AB) is positive); None otherwise.
    """
    w = omega_hat(p)
    h = p.alpha / 2
    if theta >= h:
        return 0.0
    A = 0.5 * (theta + omega / w)
    B = 0.5 * (theta - omega / w)
    if A <= 0 or theta <= -h:
        return None
    x = (h + math.sqrt(max(h * h - 4 * A * B, 0.0))) / (2 * A)  # A x + B / x = h, x = e^{wt}
    return math.log(max(x, 1.0)) / w


def analytic(p: WheelParams, tset: float) -> AnalyticPrediction:
    """Steps (P1)-(P4) of section IV plus the integration-free existence check.

    Invalid (no gait) when (22) has no real positive root, when the stance speed reaches
    zero or the wheel falls back during [0, T_set], when the impact posture is reached before
    T_set, or when the free fall after T_set never reaches the impact posture.
    """
    pp = p.point_foot() if (p.foot_radius or p.wheel_inertia or p.slope) else p
    c = stance_coefficients(pp, tset)
    R = rbar(pp)
    disc = c.C1**2 - 4 * c.C2 * c.C0

    def out(valid: bool, reason: str, vm=None, qbar=None, period=None) -> AnalyticPrediction:
        return AnalyticPrediction(
            tset,
            valid,
            reason,
            R,
            c.C2,
            c.C1,
            c.C0,
            vm,
            None if vm is None else R * vm,
            qbar,
            period,
        )

    if disc < 0:
        return out(False, "no real root of (20): C1^2 - 4 C2 C0 < 0")
    vm = (-c.C1 + math.sqrt(disc)) / (2 * c.C2)  # eq. (22)
    if not vm > 0:
        return out(False, "no positive root of (20)")
    vp = R * vm
    qbar = R - c.C1 / (total_inertia(pp) * vp)  # eq. (33)
    # existence along [0, T_set]: sample the exact linear flow (matrix exponential, no ODE)
    h = pp.alpha / 2
    z = np.array([-h, vp, c.beta, 0.0, 0.0, 0.0])
    n = c.samples
    for i in range(1, n + 1):
        z = c.phi_step @ z
        if z[1] <= 0:
            return out(False, f"stance speed reaches zero at t = {i * tset / n:.3g} s", vm, qbar)
        if z[0] >= h and i < n:
            return out(
                False, f"impact posture reached before T_set (t = {i * tset / n:.3g} s)", vm, qbar
            )
        if z[0] <= -h:
            return out(False, "wheel falls back before T_set", vm, qbar)
    theta_T, omega_T = c.th0 + c.th1 * vp, c.om0 + c.om1 * vp
    t_free = _free_reach_time(pp, theta_T, omega_T)
    if t_free is None:
        return out(False, "the impact posture is not reached after T_set (falls back)", vm, qbar)
    return out(True, "", vm, qbar, tset + t_free)


def analytic_sweep(p: WheelParams, tsets, samples: int = 32) -> list[AnalyticPrediction]:
    """``analytic`` over a T_set grid at once: the same algebra, batched over the grid.

    All matrix exponentials of the grid are taken together (batched Taylor scaling and
    squaring with numpy), as are the existence checks; this is what an integration-free
    stability analysis buys over a numeric sweep. Agrees with ``analytic`` to rounding.
    """
    pp = p.point_foot() if (p.foot_radius or p.wheel_inertia or p.slope) else p
    T = np.asarray(tsets, dtype=float)
    if T.ndim != 1 or not np.all(T > 0):
        raise ValueError("T_set values must be positive")
    n_t = T.size
    al, h = pp.alpha, pp.alpha / 2
    a = np.zeros((n_t, 6))
    a[:, 0] = -h
    a[:, 3], a[:, 4], a[:, 5] = 10 * al / T**3, -15 * al / T**4, 6 * al / T**5
    ydd = np.stack([(k + 2) * (k + 1) * a[:, k + 2] * math.factorial(k) for k in range(4)], 1)
    w2 = omega_hat(pp) ** 2
    G = np.zeros((n_t, 11, 11))
    G[:, 0, 1] = 1.0
    G[:, 1, 0] = w2
    G[:, 1, 2:6] = pp.I / total_inertia(pp) * ydd
    for k in range(3):
        G[:, 3 + k, 2 + k] = 1.0
    G[:, 6, 0] = 1.0
    for k in range(1, 5):
        G[:, 6 + k, 5 + k] = 1.0
    beta = np.maximum(1.0, np.max(np.abs(G[:, 1, 2:6]), axis=1) * T)
    G[:, 1, 2:6] /= beta[:, None]
    squarings = round(math.log2(samples))
    X = G * (T / 2**squarings)[:, None, None]
    norm = float(np.max(np.sum(np.abs(X), axis=1)))
    sc = max(0, math.ceil(math.log2(norm * 8.0))) if norm > 0.125 else 0
    X = X / 2.0**sc
    eye = np.eye(11)
    E = eye + X / 10.0
    for k in range(9, 0, -1):
        E = eye + np.matmul(X, E) / k
    for _ in range(sc):
        E = np.matmul(E, E)
    powers = [E[:, :6, :6].copy()]  # Phi^(2^k): the [theta1, theta1_dot, m] block
    for _ in range(squarings):
        E = np.matmul(E, E)
        powers.append(E[:, :6, :6])
    qc = [(j + 1) * a[:, j + 1] for j in range(5)]
    coef = np.stack(
        [
            (-1) ** k * sum(qc[j] * math.perm(j, k) * T ** (j - k) for j in range(k, 5))
            for k in range(5)
        ],
        1,
    )
    row = np.einsum("nk,nkj->nj", coef, E[:, 6:11, :6])
    j1, j0 = row[:, 1], -h * row[:, 0] + beta * row[:, 2]
    th1, th0 = E[:, 0, 1], -h * E[:, 0, 0] + beta * E[:, 0, 2]
    om1, om0 = E[:, 1, 1], -h * E[:, 1, 0] + beta * E[:, 1, 2]
    R = rbar(pp)
    kk = pp.I * w2
    C1, C0 = kk * R * j1, kk * j0
    C2 = 0.5 * total_inertia(pp) * (1.0 - epsilon(pp))
    disc = C1**2 - 4 * C2 * C0
    vm = (-C1 + np.sqrt(np.maximum(disc, 0.0))) / (2 * C2)
    vp = R * vm
    with np.errstate(divide="ignore", invalid="ignore"):
        qbar = R - C1 / (total_inertia(pp) * vp)
    # existence along [0, T_set]: the exact sampled flow; first failing sample of each kind
    z = np.zeros((n_t, 6, 1))
    z[:, 0, 0], z[:, 1, 0], z[:, 2, 0] = -h, vp, beta
    S = np.matmul(powers[0], z)  # samples 1 .. 2^k by doubling with Phi^(2^k)
    for k in range(squarings):
        S = np.concatenate([S, np.matmul(powers[k], S)], axis=2)
    traj = np.transpose(S[:, :2, :], (2, 0, 1))  # (sample, T_set, [theta1, theta1_dot])
    samples = 2**squarings
    big = samples + 1

    def first(cond: np.ndarray) -> list[int]:
        hit = cond.any(axis=0)
        return np.where(hit, np.argmax(cond, axis=0) + 1, big).tolist()

    f_stop = first(traj[:, :, 1] <= 0)
    f_back = first(traj[:, :, 0] <= -h)
    f_early = first(traj[:-1, :, 0] >= h)
    thT, omT = th0 + th1 * vp, om0 + om1 * vp
    w = math.sqrt(w2)
    A, B = (0.5 * (thT + omT / w)).tolist(), (0.5 * (thT - omT / w)).tolist()
    thT_l, vm_l, q_l = thT.tolist(), vm.tolist(), qbar.tolist()
    C1_l, C0_l, disc_l, T_l = C1.tolist(), C0.tolist(), disc.tolist(), T.tolist()
    out = []
    for n in range(n_t):
        t, v = T_l[n], vm_l[n]
        ok_root = disc_l[n] >= 0 and v > 0
        reason, period = "", None
        if disc_l[n] < 0:
            reason = "no real root of (20): C1^2 - 4 C2 C0 < 0"
        elif not v > 0:
            reason = "no positive root of (20)"
        else:
            i, kind = min((f_stop[n], 0), (f_early[n], 1), (f_back[n], 2))
            if i < big:
                at = f"{i * t / samples:.3g}"
                reason = (
                    f"stance speed reaches zero at t = {at} s",
                    f"impact posture reached before T_set (t = {at} s)",
                    "wheel falls back before T_set",
                )[kind]
            elif thT_l[n] >= h:
                period = t
            elif A[n] <= 0 or thT_l[n] <= -h:
                reason = "the impact posture is not reached after T_set (falls back)"
            else:
                x = (h + math.sqrt(max(h * h - 4 * A[n] * B[n], 0.0))) / (2 * A[n])
                period = t + math.log(max(x, 1.0)) / w
        vv = v if ok_root else None
        out.append(
            AnalyticPrediction(
                t,
                period is not None,
                reason,
                R,
                C2,
                C1_l[n],
                C0_l[n],
                vv,
                None if vv is None else R * vv,
                q_l[n] if ok_root else None,
                period,
            )
        )
    return out


def deadbeat_tset(p: WheelParams, lo: float = 0.5, hi: float = 1.0) -> float:
    """T_set where the analytic Q-bar (33) of the point-foot model crosses zero (deadbeat),
    by Brent's method."""

    def q(t: float) -> float:
        a = analytic(p.point_foot(), t)
        return float(a.qbar) if a.qbar is not None else math.nan

    return float(brentq(q, lo, hi, xtol=1e-12))
