"""Finite-difference Poincare maps: fixed point and Floquet multipliers against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballwalk_sim.analysis.poincare import fixed_point, floquet, linear_map_multipliers
from ballwalk_sim.errors import NoGaitError

A = np.array([[0.6, 0.2, 0.0], [-0.1, 0.3, 0.05], [0.0, 0.4, -0.2]])
C = np.array([1.0, -0.5, 2.0])


def quadratic_map(x: np.ndarray) -> np.ndarray:
    """x' = c + A (x - c) + 0.3 (x - c)^2: fixed point c, Jacobian A there."""
    d = np.asarray(x) - C
    return C + A @ d + 0.3 * d**2


def test_multipliers_of_a_nonlinear_map_match_its_linearization():
    res = floquet(quadratic_map, C + 0.05, labels=["a", "b", "c"], delta=1e-4)
    assert np.allclose(res.fixed_point, C, atol=1e-10)
    assert res.residual < 1e-10
    assert np.allclose(res.jacobian, A, atol=1e-7)  # central differences: O(delta^2) exact
    expected = linear_map_multipliers(A)
    assert np.allclose(res.multipliers, expected, atol=1e-7)
    assert res.fd_error < 1e-7
    assert res.spectral_radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(A))))


def test_batched_map_gives_the_same_answer():
    def many(X):
        return np.array([quadratic_map(x) for x in X])

    a = floquet(quadratic_map, C + 0.02)
    b = floquet(many, C + 0.02, many=True)
    assert np.array_equal(a.multipliers, b.multipliers)


def test_scalar_walker_map_deadbeat_and_rate():
    # a scalar step-to-step map of the pre-impact speed v -> v* + lam (v - v*) + k (v - v*)^3
    v_star, lam = 1.3, -0.35

    def P(x):
        d = x[0] - v_star
        return np.array([v_star + lam * d + 2.0 * d**3])

    res = floquet(P, [1.0])
    assert res.fixed_point[0] == pytest.approx(v_star, abs=1e-12)
    assert res.multipliers[0].real == pytest.approx(lam, abs=1e-8)


def test_fixed_point_failure_is_no_gait():
    with pytest.raises(NoGaitError):
        fixed_point(lambda x: np.array([math.nan]), [1.0])
