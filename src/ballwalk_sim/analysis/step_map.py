"""Step-to-step (Poincare) maps: fixed points, Q-bar by eqs. (34)-(35) and by differences.

Generic for any walker with a scalar return map of the stance speed (Asano's constraint on
impact posture) and, through :func:`jacobian_fd`, for vector maps too.

Conventions (Asano, seed 002): the stance map ``S`` takes the post-impact stance speed
``v+`` of step i to the pre-impact speed ``v-`` of step i+1; the impact multiplies by R-bar.
Q-bar is the derivative ``dS/dv+`` at the map's own fixed point, and the full step-to-step
multiplier of the pre-impact speed is ``lambda = Q-bar * R-bar`` (eqs. 31-32).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

ScalarMap = Callable[[float], float]


class StepMapError(Exception):
    """A step map could not be evaluated (no gait from that state)."""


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
    """Fixed point of a scalar map near ``x0`` (secant on ``P(v) - v``, bracketed fallback).

    ``bracket`` is the relative half-width searched with Brent's method when the secant
    iteration fails. Raises StepMapError if no fixed point is found.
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
    root = brentq(g, lo, hi, xtol=tol * abs(x0), rtol=4 * np.finfo(float).eps, maxiter=200)
    return FixedPoint(float(root), float(g(root)), max_iter)


def derivative_fd(f: ScalarMap, x: float, delta: float) -> float:
    """Central finite difference ``(f(x+delta) - f(x-delta)) / (2 delta)``."""
    return (f(x + delta) - f(x - delta)) / (2.0 * delta)


def derivative_richardson(f: ScalarMap, x: float, delta: float) -> float:
    """Richardson-extrapolated central difference (error O(delta^4))."""
    d1 = derivative_fd(f, x, delta)
    d2 = derivative_fd(f, x, delta / 2)
    return (4.0 * d2 - d1) / 3.0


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


def jacobian_fd(
    f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, delta: float | np.ndarray = 1e-6
) -> np.ndarray:
    """Central-difference Jacobian of a vector map at ``x`` (for multi-state return maps)."""
    x = np.asarray(x, dtype=float)
    deltas = np.broadcast_to(np.asarray(delta, dtype=float), x.shape)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = deltas[i]
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * deltas[i]))
    return np.column_stack(cols)


def tset_grid(
    load: Callable,
    stability_row: Callable,
    tsets: Sequence[float],
    with_mujoco: bool,
    overrides: dict[str, float] | None,
    model: str | None,
    controller: str | None,
    show_progress: bool,
) -> tuple[list[dict], list[dict]]:
    """A walker's ``stability_row`` over a T_set grid (s): (rows, extras). ``load(overrides,
    model)`` compiles a plant; the overrides reach only the MuJoCo plant, the predictions use
    the nominal model."""
    from ballwalk_sim.cli_common import progress

    nominal = load(None, model)
    plant = load(overrides, model) if overrides else None
    rows, extras = [], []
    for t in progress(tsets, desc="T_set", disable=not show_progress or None):
        r, e = stability_row(nominal, float(t), with_mujoco, plant, controller)
        rows.append(r)
        extras.append(e)
    return rows, extras
