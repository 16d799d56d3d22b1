"""Shared numeric tools of theory and analysis: step maps, fixed points, Jacobians, the quintic.

The lowest layer's numerics (no MuJoCo, no walker): theory/ and analysis/ both import them.

Step-map conventions (F. Asano, "Stability Analysis Method Independent of Numerical
Integration for Limit Cycle Walking with Constraint on Impact Posture", eqs. (31)-(35)): the
stance map ``S`` takes the post-impact stance speed ``v+`` of step i to the pre-impact speed
``v-`` of step i+1; the impact multiplies by R-bar. Q-bar is the derivative ``dS/dv+`` at the
map's own fixed point, and the full step-to-step multiplier of the pre-impact speed is
``lambda = Q-bar * R-bar`` (eqs. 31-32).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, root

ScalarMap = Callable[[float], float]
VectorMap = Callable[[np.ndarray], np.ndarray]


class StepMapError(Exception):
    """A step map could not be evaluated (no gait from that state)."""


# --- fixed points ---------------------------------------------------------------------------


@dataclass(frozen=True)
class FixedPoint:
    """Fixed point ``v = P(v)`` of a scalar return map and how it was found."""

    value: float
    residual: float
    iterations: int


def fixed_point_scalar(
    return_map: ScalarMap,
    x0: float,
    *,
    tol: float = 1e-12,
    max_iter: int = 60,
    bracket: float = 0.2,
) -> FixedPoint:
    """Fixed point of a scalar map near ``x0`` > 0 (secant on ``P(v) - v``, Brent's method
    of scipy.optimize as the bracketed fallback).

    ``bracket`` is the relative half-width searched with Brent's method when the secant
    iteration fails. Raises StepMapError if no fixed point is found. (scipy's own secant,
    ``root_scalar``, stops on the step size instead of the residual: it moves the last bit of
    a start speed, which moves MuJoCo's finite-difference Q-bar of the biped at T_set = 0.9 s
    by 3e-4, measured; this loop keeps the published numbers.)
    """

    def g(v: float) -> float:
        return return_map(v) - v

    a, ga = x0, g(x0)
    b = x0 * (1 + 1e-3) if x0 != 0 else 1e-3
    gb = g(b)
    for it in range(1, max_iter + 1):
        if abs(gb) <= tol * max(1.0, abs(b)):
            return FixedPoint(b, gb, it)
        if gb == ga:
            break
        c = b - gb * (b - a) / (gb - ga)
        if not math.isfinite(c) or c <= 0:
            break
        a, ga, b = b, gb, c
        try:
            gb = g(b)
        except StepMapError:
            break
    lo, hi = x0 * (1 - bracket), x0 * (1 + bracket)
    try:
        glo, ghi = g(lo), g(hi)
    except StepMapError as exc:
        raise StepMapError(f"no fixed point near {x0:g}: {exc}") from None
    if glo * ghi > 0:
        raise StepMapError(f"no fixed point in [{lo:g}, {hi:g}]")
    root_ = brentq(g, lo, hi, xtol=tol * abs(x0), rtol=4 * np.finfo(float).eps, maxiter=200)
    return FixedPoint(float(root_), float(g(root_)), max_iter)


def fixed_point_vector(
    step_many: VectorMap,
    x0: Sequence[float],
    delta: float | Sequence[float],
    *,
    tol: float = 1e-10,
    max_iter: int = 20,
    relax_iterations: int = 2,
) -> tuple[np.ndarray, float, int]:
    """Fixed point of a vector return map near ``x0`` by ``scipy.optimize.root`` (MINPACK
    hybrid Powell) on P(x) - x with the central-difference Jacobian of :func:`jacobian_central`,
    after ``relax_iterations`` plain iterations. ``step_many`` maps a (k, n) stack of states
    to a (k, n) stack (one row per state, NaN where the map failed). Returns (x*, max |P(x*) -
    x*|, map evaluations). Raises StepMapError where the map fails near the fixed point."""
    x = np.asarray(x0, dtype=float).copy()
    d = np.broadcast_to(np.asarray(delta, dtype=float), x.shape).copy()
    for _ in range(relax_iterations):
        x = step_many(x[None, :])[0]
    calls = relax_iterations

    def residual(z: np.ndarray) -> np.ndarray:
        nonlocal calls
        calls += 1
        fz = step_many(z[None, :])[0]
        if not np.all(np.isfinite(fz)):
            raise StepMapError("the return map failed: no limit cycle from this state")
        return fz - z

    def jacobian(z: np.ndarray) -> np.ndarray:
        return jacobian_central(step_many, z, d) - np.eye(z.size)

    g = residual(x)
    if float(np.max(np.abs(g))) > tol * max(1.0, float(np.max(np.abs(x)))):
        sol = root(
            residual,
            x,
            jac=jacobian,
            method="hybr",
            options={"xtol": tol, "maxfev": max_iter * (x.size + 1)},
        )
        x = np.asarray(sol.x, dtype=float)
        g = residual(x)
    return x, float(np.max(np.abs(g))), calls


# --- derivatives and Jacobians ----------------------------------------------------------------


def derivative_fd(f: ScalarMap, x: float, delta: float) -> float:
    """Central finite difference ``(f(x+delta) - f(x-delta)) / (2 delta)``."""
    return (f(x + delta) - f(x - delta)) / (2.0 * delta)


def derivative_richardson(f: ScalarMap, x: float, delta: float) -> float:
    """Richardson-extrapolated central difference (error O(delta^4))."""
    d1 = derivative_fd(f, x, delta)
    d2 = derivative_fd(f, x, delta / 2)
    return (4.0 * d2 - d1) / 3.0


def jacobian_central(
    f_many: VectorMap, x: np.ndarray, delta: float | np.ndarray = 1e-6
) -> np.ndarray:
    """Central-difference Jacobian df/dx at ``x``: all 2n perturbed states in one call of
    ``f_many`` ((2n, n) stack in, (2n, m) stack out). Raises StepMapError if any is not
    finite."""
    x = np.asarray(x, dtype=float)
    n = x.size
    d = np.broadcast_to(np.asarray(delta, dtype=float), x.shape)
    E = np.diag(d)
    Y = np.asarray(f_many(np.vstack([x + E, x - E])), dtype=float)
    if not np.all(np.isfinite(Y)):
        raise StepMapError("the map failed near the point (perturbation too large?)")
    return ((Y[:n] - Y[n:]) / (2 * d[:, None])).T


def jacobian_fd(f: VectorMap, x: np.ndarray, delta: float | np.ndarray = 1e-6) -> np.ndarray:
    """Central-difference Jacobian of a vector map evaluated one state at a time."""
    return jacobian_central(
        lambda X: np.array([np.asarray(f(z), dtype=float) for z in X]), x, delta
    )


# --- scalar step maps (Q-bar) -----------------------------------------------------------------


def qbar_finite_difference(
    stance_map: ScalarMap, v_plus_eq: float, delta: float = 1e-4, richardson: bool = False
) -> float:
    """Q-bar as the derivative of the stance map v+ -> v-_next at the fixed point v+_eq.

    Well defined near deadbeat, where the ratio estimator (34) is 0/0.
    """
    if richardson:
        return derivative_richardson(stance_map, v_plus_eq, delta)
    return derivative_fd(stance_map, v_plus_eq, delta)


def qbar_sequence(
    v_plus: Sequence[float], v_minus_next: Sequence[float], v_plus_eq: float, v_minus_eq: float
) -> list[float]:
    """Per-step Q-bar_(i) = dv-_(i+1) / dv+_(i), eq. (34).

    v_plus[i] is the post-impact speed of step i, v_minus_next[i] the pre-impact speed that
    ends that stance. Entries with a zero denominator are NaN.
    """
    out = []
    for vp, vm in zip(v_plus, v_minus_next):
        den = vp - v_plus_eq
        out.append((vm - v_minus_eq) / den if den != 0 else math.nan)
    return out


def qbar_mean_first(
    v_plus: Sequence[float],
    v_minus_next: Sequence[float],
    v_plus_eq: float,
    v_minus_eq: float,
    n: int = 3,
) -> float:
    """The paper's numerical Q-bar: the mean of the first ``n`` Q-bar_(i), eq. (35)."""
    q = qbar_sequence(v_plus[:n], v_minus_next[:n], v_plus_eq, v_minus_eq)
    if len(q) < n:
        return math.nan
    return float(np.mean(q))


def iterate_stance_map(
    stance_map: ScalarMap, impact_ratio: float, v_plus0: float, steps: int
) -> tuple[list[float], list[float]]:
    """Run ``steps`` stances from ``v_plus0``: returns (v+ list, v-_next list)."""
    vp, vm = [], []
    v = v_plus0
    for _ in range(steps):
        nxt = stance_map(v)
        vp.append(v)
        vm.append(nxt)
        v = impact_ratio * nxt
    return vp, vm


# --- the quintic with zero end accelerations ---------------------------------------------------


def quintic_zero_accel(a: float, va: float, b: float, vb: float) -> np.ndarray:
    """Coefficients c0..c5 of p(s) = sum c_k s^k on s in [0, 1] with p(0) = a, p'(0) = va,
    p(1) = b, p'(1) = vb and p''(0) = p''(1) = 0 (va, vb: rates times the duration).

    Closed form of the 3x3 system for c3..c5 with d = b - a - va, e = vb - va:
    c3 = 10 d - 4 e, c4 = -15 d + 7 e, c5 = 6 d - 3 e. The desired outputs of Asano's
    eq. (10) (rimless wheel) and eq. (41) (biped) and the ball walker's swing-leg
    references are this polynomial.
    """
    d, e = b - a - va, vb - va
    return np.array([a, va, 0.0, 10 * d - 4 * e, -15 * d + 7 * e, 6 * d - 3 * e])


def quintic_in_time(coeffs_s: np.ndarray, duration: float) -> np.ndarray:
    """The coefficients of the same polynomial in t = s * duration: c_k / duration^k."""
    return np.array([c / duration**k for k, c in enumerate(coeffs_s)])


def quintic_derivatives(c: np.ndarray, s: float | np.ndarray):
    """(p, p', p'') of p(s) = sum_k c_k s^k (k = 0..5) at ``s`` by Horner's rule (scalar or
    array; cheap enough for a controller's inner loop)."""
    c0, c1, c2, c3, c4, c5 = (float(v) for v in c)
    p = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    dp = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    ddp = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return p, dp, ddp
