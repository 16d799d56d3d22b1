"""The biped's analytic prediction: the restored energy (42)-(46) by one augmented matrix
exponential (Van Loan; no ODE solver), Q-bar (33) with either inertia, the integration-free
existence check, sweeps, the deadbeat T_set and the gait range.

F. Asano, "Stability Analysis Method Independent of Numerical Integration for Limit Cycle
Walking with Constraint on Impact Posture", section V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.theory.semicircular_biped import (
    ONES,
    BipedParams,
    closed_loop,
    inertia_impact,
    inertia_linear,
    linearization,
    n_row,
    xi1_impulse,
)

# --- restored energy (42)-(46) by one augmented matrix exponential ----------------------------

_NZ = 5  # z_k = tau^k x for k = 0..4 (dy_d/dtau has degree 4)
_NP = 8  # p_n = sigma tau^n, n = 0..7 (tau^k yddot_d has degree k + 3)
_DY_COEF = {2: 1.0, 3: -2.0, 4: 1.0}  # dy_d/dtau = 120 alpha (tau^2 - 2 tau^3 + tau^4)
_DDY_COEF = {1: 1.0, 2: -3.0, 3: 2.0}  # yddot_d = 240 alpha / T^2 (tau - 3 tau^2 + 2 tau^3)


def _sigma(p: BipedParams, tset: float) -> float:
    """Scale of the polynomial basis: T * 240 alpha / T^2, so the generator stays O(1-10)
    (a small norm keeps scipy's scaling-and-squaring cheap and accurate)."""
    return 240.0 * p.alpha / float(tset)


@dataclass(frozen=True)
class StancePropagator:
    """The linear stance phase over [0, T_set] as affine maps of x+ = [theta+, thetadot+].

    x(T_set) = Phi x+ + phi,  int_0^Tset ydot_d theta1 ds = w . x+ + w0  (rad^2).
    """

    tset: float
    Phi: np.ndarray
    phi: np.ndarray
    w: np.ndarray
    w0: float


_NXA = 4
_PIDX = _NZ * _NXA  # index of p_0 in the augmented state
_IIDX = _PIDX + _NP  # index of the accumulator


def _augmented_parts(p: BipedParams) -> tuple[np.ndarray, np.ndarray]:
    """(G0, GA) with the augmented generator G(T_set) = G0 + T_set GA (see stance_propagator)."""
    A, B = closed_loop(p)
    nx = _NXA
    n = _IIDX + 1
    G0 = np.zeros((n, n))
    GA = np.zeros((n, n))
    for k in range(_NZ):
        sl = slice(k * nx, (k + 1) * nx)
        GA[sl, sl] = A
        if k > 0:
            G0[sl, (k - 1) * nx : k * nx] += k * np.eye(nx)
        # T B tau^k yddot_d(tau) = B sum_j d_j p_(j+k)
        for j, d in _DDY_COEF.items():
            G0[sl, _PIDX + j + k] += B * d
        # accumulator: d I / d tau = (dy_d/dtau) theta1 = 120 alpha sum_k c_k e1 . z_k
        if k in _DY_COEF:
            G0[_IIDX, k * nx] += 120.0 * p.alpha * _DY_COEF[k]
    for nn in range(1, _NP):
        G0[_PIDX + nn, _PIDX + nn - 1] = float(nn)
    return G0, GA


def stance_propagator(p: BipedParams, tset: float, frac: float = 1.0) -> StancePropagator:
    """Exact (matrix-exponential) propagation of the linear closed loop to frac * T_set.

    In normalized time tau = t / T_set the product ydot_d theta1 is integrated through the
    states z_k = tau^k x(tau), whose derivatives z_k' = k z_{k-1} + T A z_k + T B tau^k yddot_d
    are linear in (z, p) with the monomial basis p_n = sigma tau^n (p_n' = n p_{n-1});
    a Van Loan-type augmentation, no ODE solver.
    """
    G0, GA = _augmented_parts(p)
    T = float(tset)
    E = expm((G0 + T * GA) * frac)
    sig = _sigma(p, T)
    nx = _NXA
    return StancePropagator(
        T, E[:nx, :nx], E[:nx, _PIDX] * sig, E[_IIDX, :nx], float(E[_IIDX, _PIDX]) * sig
    )


def analytic_sweep(
    p: BipedParams, tsets: np.ndarray | list[float], variant: str = "paper"
) -> tuple[np.ndarray, np.ndarray]:
    """(v-_eq (22), Q-bar (33)) over a T_set grid in one batched matrix exponential, without
    the existence check (NaN where F (20) has no positive root). For fast dense sweeps."""
    ts = np.asarray(tsets, dtype=float)
    G0, GA = _augmented_parts(p)
    E = expm(G0[None] + ts[:, None, None] * GA[None])
    sig = 240.0 * p.alpha / ts
    w = E[:, _IIDX, :_NXA]
    w0 = E[:, _IIDX, _PIDX] * sig
    xi1 = xi1_impulse(p)
    n1 = float(n_row(p) @ ONES)
    C1 = -n1 * (w @ np.array([0.0, 0.0, xi1, xi1]))
    C0 = -n1 * (w @ np.array([-p.alpha, p.alpha, 0.0, 0.0]) + w0)
    inertia = inertia_impact(p) if variant == "paper" else inertia_linear(p)
    C2 = 0.5 * (1 - xi1**2) * inertia
    disc = C1**2 - 4 * C2 * C0
    with np.errstate(invalid="ignore"):
        v = (-C1 + np.sqrt(disc)) / (2 * C2)
    v = np.where((disc >= 0) & (v > 0), v, np.nan)
    q = xi1 - C1 / (inertia * xi1 * v)
    return v, q


def _small_generator(p: BipedParams, tset: float) -> np.ndarray:
    """Generator of (x, p_0..p_7) in tau = t / T_set: x' = T A x + B sum_j d_j p_j."""
    A, B = closed_loop(p)
    G = np.zeros((4 + _NP, 4 + _NP))
    G[:4, :4] = float(tset) * A
    for j, d in _DDY_COEF.items():
        G[:4, 4 + j] += B * d
    for nn in range(1, _NP):
        G[4 + nn, 4 + nn - 1] = float(nn)
    return G


def _sample_step_matrix(p: BipedParams, tset: float, samples: int) -> np.ndarray:
    """exp(G / samples): one exact sampling step of the linear stance phase."""
    return expm(_small_generator(p, tset) / samples)


def state_during_stance(p: BipedParams, tset: float, x0: np.ndarray, t: float) -> np.ndarray:
    """x(t) of the linear closed loop for 0 <= t <= T_set (closed form via expm)."""
    frac = min(max(t / tset, 0.0), 1.0)
    E = expm(_small_generator(p, tset) * frac)
    return E[:4, :4] @ x0 + E[:4, 4] * _sigma(p, tset)


@dataclass(frozen=True)
class EnergyCoefficients:
    """Delta E = -C1 v- - C0 (27), and C2 = (1 - eps) I / 2 for the two inertias (J, s^2)."""

    C1: float
    C0: float
    C2_paper: float  # I' = 1^T M(alpha) 1
    C2_linear: float  # 1^T M0 1
    xi1: float
    inertia_paper: float
    inertia_linear: float


def post_impact_state(p: BipedParams, xi1: float, vminus: float) -> np.ndarray:
    """x+ = [-alpha, alpha, xi1 v-, xi1 v-] (39)."""
    return np.array([-p.alpha, p.alpha, xi1 * vminus, xi1 * vminus])


def energy_coefficients(
    p: BipedParams, tset: float, prop: StancePropagator | None = None
) -> EnergyCoefficients:
    """C2, C1, C0 of (20)-(21) for the biped: Delta E (46) = N 1 int ydot_d theta1 ds."""
    prop = prop or stance_propagator(p, tset)
    xi1 = xi1_impulse(p)
    n1 = float(n_row(p) @ ONES)
    x_v = np.array([0.0, 0.0, xi1, xi1])  # d x+ / d v-
    x_c = np.array([-p.alpha, p.alpha, 0.0, 0.0])
    C1 = -n1 * float(prop.w @ x_v)
    C0 = -n1 * float(prop.w @ x_c + prop.w0)
    eps = xi1**2  # (15)
    Ip, Il = inertia_impact(p), inertia_linear(p)
    return EnergyCoefficients(C1, C0, 0.5 * (1 - eps) * Ip, 0.5 * (1 - eps) * Il, xi1, Ip, Il)


def restored_energy(p: BipedParams, tset: float, vminus: float) -> float:
    """Delta E (46) of the linear model for pre-impact speed v- (J), without integration."""
    c = energy_coefficients(p, tset)
    return -c.C1 * vminus - c.C0


# --- analytic prediction ---------------------------------------------------------------------


@dataclass(frozen=True)
class BipedPrediction:
    """Analytic equilibrium speed and Q-bar for one T_set and one inertia variant."""

    tset: float
    variant: str  # 'paper' (I' = 1^T M(alpha) 1) or 'linear' (1^T M0 1)
    valid: bool
    reason: str
    vminus_eq: float | None  # rad/s
    qbar: float | None
    rbar: float
    C2: float
    C1: float
    C0: float

    @property
    def multiplier(self) -> float | None:
        """lambda = Q-bar R-bar: the step-to-step multiplier of v- (31)-(32)."""
        return None if self.qbar is None else self.qbar * self.rbar


def predict(p: BipedParams, tset: float, variant: str = "paper") -> BipedPrediction:
    """(22) and (33) with the chosen inertia, plus the integration-free existence check."""
    if variant not in ("paper", "linear"):
        raise ValueError(variant)
    if not tset > 0:
        raise BallwalkError(f"T_set must be positive, got {tset}")
    prop = stance_propagator(p, tset)
    c = energy_coefficients(p, tset, prop)
    C2 = c.C2_paper if variant == "paper" else c.C2_linear
    inertia = c.inertia_paper if variant == "paper" else c.inertia_linear
    disc = c.C1**2 - 4 * C2 * c.C0

    def result(valid, reason, v=None, q=None) -> BipedPrediction:
        return BipedPrediction(tset, variant, valid, reason, v, q, c.xi1, C2, c.C1, c.C0)

    if disc < 0:
        return result(False, "no real root of F (20): the controller cannot sustain a gait")
    v = (-c.C1 + math.sqrt(disc)) / (2 * C2)  # (22)
    if not v > 0:
        return result(False, "no positive root of F (20)")
    q = c.xi1 - c.C1 / (inertia * c.xi1 * v)  # (33)
    ok, reason = linear_existence(p, tset, c.xi1, v, prop)
    return result(ok, reason, v, q)


def linear_existence(
    p: BipedParams,
    tset: float,
    xi1: float,
    vminus: float,
    prop: StancePropagator | None = None,
    samples: int = 48,
) -> tuple[bool, str]:
    """Does the linear closed loop started at x+(v-) reach theta1 = alpha only after T_set?

    Closed-form states at sample instants during stance (the stance leg may roll back for a
    while: the hip torque's reaction, harmless as long as the posture is reached later) and an
    energy argument after T_set (the locked linear body's potential is a quadratic), no ODE
    solver. Before T_set, theta1 >= alpha would put the swing foot below the ground line."""
    x0 = post_impact_state(p, xi1, vminus)
    if not x0[2] > 0:
        return False, "post-impact speed is not forward"
    step = _sample_step_matrix(p, tset, samples)
    zk = np.concatenate([x0, [_sigma(p, tset)], np.zeros(_NP - 1)])
    for k in range(1, samples + 1):
        zk = step @ zk
        xk = zk[:4]
        if xk[0] >= p.alpha and k < samples:
            # the swing foot is still below the ground line there (|theta2| < |theta1|)
            return False, "stance leg passes the impact angle before T_set"
        if xk[0] <= -math.pi / 2 + p.alpha:
            return False, "the walker falls backwards during stance"
    prop = prop or stance_propagator(p, tset)
    xT = prop.Phi @ x0 + prop.phi
    if xT[0] >= p.alpha:
        return False, "stance leg passes the impact angle before T_set"
    ok, why = _locked_reaches_alpha(p, xT[0], xT[2])
    return ok, why


def locked_potential_linear(p: BipedParams, th1: np.ndarray | float) -> np.ndarray | float:
    """Linear-model potential (6) of the body locked at y = 2 alpha, minus P_max (J)."""
    _, G0 = linearization(p)
    th2 = np.asarray(th1) - 2 * p.alpha
    return 0.5 * (G0[0, 0] * np.asarray(th1) ** 2 + G0[1, 1] * th2**2)


def _locked_reaches_alpha(p: BipedParams, th1: float, th1d: float) -> tuple[bool, str]:
    """After T_set the linear walker is one locked body: I_lin th1dd = -P'(th1) with the
    quadratic P of ``locked_potential_linear``. Energy decides whether it reaches alpha."""
    Il = inertia_linear(p)
    e = 0.5 * Il * th1d**2 + float(locked_potential_linear(p, th1))
    _, G0 = linearization(p)
    curv = G0[0, 0] + G0[1, 1]
    star = 2 * p.alpha * G0[1, 1] / curv if curv != 0 else -math.inf

    def pot(t: float) -> float:
        return float(locked_potential_linear(p, t))

    if th1d < 0 and curv < 0:
        # rolling backwards towards the top of the concave potential at star
        if th1 <= star or e >= pot(star):
            return False, "the locked walker falls back before the impact posture"
        # it turns round between star and th1 and comes back through th1 forwards
    # moving forwards from th1 (E >= P(th1)): it must clear the potential ahead of it
    ahead = [p.alpha] + ([star] if curv < 0 and th1 < star < p.alpha else [])
    if e <= max(pot(t) for t in ahead):
        return False, "the locked walker falls back before the impact posture"
    return True, ""


# --- sweeps, deadbeat and gait range -----------------------------------------------------------


def sweep(
    p: BipedParams, tsets: np.ndarray | list[float], variant: str = "paper"
) -> list[BipedPrediction]:
    """Analytic predictions over a T_set grid (no ODE solver)."""
    return [predict(p, float(t), variant) for t in tsets]


@lru_cache(maxsize=32)
def _scan(p: BipedParams, variant: str, lo: float, hi: float, n: int) -> tuple:
    """(T_set grid, predictions) shared by gait_range and deadbeat_tset."""
    ts = np.linspace(lo, hi, n)
    return ts, tuple(predict(p, float(t), variant) for t in ts)


def gait_range(
    p: BipedParams,
    variant: str = "paper",
    lo: float = 0.05,
    hi: float = 3.0,
    n: int = 300,
    xtol: float = 1e-6,
) -> tuple[float, float] | None:
    """[T_min, T_max] of T_set with an analytic gait (grid of n, edges refined by bisection
    to xtol s)."""
    ts, preds = _scan(p, variant, lo, hi, n)
    ok = np.array([q.valid for q in preds])
    if not ok.any():
        return None
    idx = np.flatnonzero(ok)
    i0, i1 = idx[0], idx[-1]

    def refine(a: float, b: float, a_ok: bool) -> float:
        while b - a > xtol:
            mid = 0.5 * (a + b)
            if predict(p, mid, variant).valid == a_ok:
                a = mid
            else:
                b = mid
        return 0.5 * (a + b)

    tmin = ts[i0] if i0 == 0 else refine(ts[i0 - 1], ts[i0], False)
    tmax = ts[i1] if i1 == n - 1 else refine(ts[i1], ts[i1 + 1], True)
    return float(tmin), float(tmax)


def deadbeat_tset(
    p: BipedParams, variant: str = "paper", lo: float = 0.05, hi: float = 3.0, n: int = 300
) -> float | None:
    """T_set where the analytic Q-bar crosses zero inside the gait range (brentq)."""

    ts, preds = _scan(p, variant, lo, hi, n)
    for k in range(n - 1):
        a, b = preds[k], preds[k + 1]
        if a.valid and b.valid and a.qbar is not None and b.qbar is not None:
            if a.qbar == 0:
                return float(ts[k])
            if a.qbar * b.qbar < 0:

                def f(t: float) -> float:
                    q = predict(p, t, variant).qbar
                    return float("nan") if q is None else q

                return float(brentq(f, ts[k], ts[k + 1], xtol=1e-10))
    return None
