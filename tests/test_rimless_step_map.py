"""Shared step-map numerics (ballwalk_sim/numerics.py) on maps with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballwalk_sim import numerics as sm


def test_fixed_point_and_derivative_of_a_smooth_map():
    # P(v) = sqrt(a v^2 + b): fixed point v* = sqrt(b / (1 - a)), P'(v*) = a v* / P(v*) = a
    a, b = 0.4, 0.9

    def P(v: float) -> float:
        return math.sqrt(a * v * v + b)

    fp = sm.fixed_point_scalar(P, 2.0)
    assert fp.value == pytest.approx(math.sqrt(b / (1 - a)), rel=1e-12)
    assert sm.derivative_fd(P, fp.value, 1e-4) == pytest.approx(a, abs=1e-8)
    assert sm.derivative_richardson(P, fp.value, 1e-2) == pytest.approx(a, abs=1e-9)


def test_qbar_estimators_on_an_affine_stance_map():
    # stance map S(v+) = q v+ + c with impact ratio R: every estimator is exact
    q, c, R = -0.3, 1.2, 0.8

    def S(v: float) -> float:
        return q * v + c

    vm_eq = c / (1 - q * R)
    vp_eq = R * vm_eq
    assert sm.qbar_finite_difference(S, vp_eq, 1e-3) == pytest.approx(q, rel=1e-10)
    vps, vms = sm.iterate_stance_map(S, R, vp_eq + 0.01, 3)
    assert sm.qbar_sequence(vps, vms, vp_eq, vm_eq) == pytest.approx([q] * 3, rel=1e-9)
    assert sm.qbar_mean_first(vps, vms, vp_eq, vm_eq) == pytest.approx(q, rel=1e-9)
    # at the fixed point itself the ratio estimator (34) is 0/0
    assert math.isnan(sm.qbar_sequence([vp_eq], [vm_eq], vp_eq, vm_eq)[0])


def test_fixed_point_failure_is_a_step_map_error():
    with pytest.raises(sm.StepMapError):
        sm.fixed_point_scalar(lambda v: v + 1.0, 1.0, max_iter=5)


def test_jacobian_fd_of_a_linear_map():
    A = np.array([[0.2, -0.5], [0.1, 0.7]])
    J = sm.jacobian_fd(lambda x: A @ x + 3.0, np.array([0.3, -1.0]), 1e-3)
    assert np.allclose(J, A, atol=1e-12)


def test_quintic_zero_accel_meets_its_boundary_conditions():
    a, va, b, vb = -0.3, 0.7, 1.1, -0.4
    c = sm.quintic_zero_accel(a, va, b, vb)
    p0, d0, dd0 = sm.quintic_derivatives(c, 0.0)
    p1, d1, dd1 = sm.quintic_derivatives(c, 1.0)
    assert (p0, d0, dd0) == pytest.approx((a, va, 0.0), abs=1e-14)
    assert (p1, d1, dd1) == pytest.approx((b, vb, 0.0), abs=1e-14)
    # in time: the same polynomial with s = t / T
    T = 0.7
    ct = sm.quintic_in_time(c, T)
    t = 0.3
    assert np.polynomial.polynomial.polyval(t, ct) == pytest.approx(
        sm.quintic_derivatives(c, t / T)[0], rel=1e-14
    )


def test_the_walkers_desired_outputs_are_the_shared_quintic():
    """Asano's y_d of eq. (10) (rimless wheel) and (41) (biped), written out for speed, equal
    numerics.quintic_zero_accel's polynomial with zero end rates and accelerations."""
    from ballwalk_sim.theory import rimless_wheel as rw
    from ballwalk_sim.theory import semicircular_biped as sb

    alpha, T = 0.785398, 0.7
    ref = sm.quintic_zero_accel(-alpha / 2, 0.0, alpha / 2, 0.0)
    assert np.array_equal(rw.quintic_coefficients(alpha, T), sm.quintic_in_time(ref, T))
    unit_b = sm.quintic_zero_accel(-2.0, 0.0, 2.0, 0.0)
    for t in np.linspace(0.01, 0.69, 9):
        p, dp, ddp = sm.quintic_derivatives(ref, t / T)
        assert rw.desired_output(t, alpha, T) == pytest.approx(
            (p, dp / T, ddp / T**2), rel=1e-12, abs=1e-12
        )
        q, dq, ddq = sm.quintic_derivatives(unit_b, t / T)
        assert sb.y_desired(0.2, T, t) == pytest.approx(0.2 * q, rel=1e-12)
        assert sb.yd_desired(0.2, T, t) == pytest.approx(0.2 * dq / T, rel=1e-12)
        assert sb.ydd_desired(0.2, T, t) == pytest.approx(0.2 * ddq / T**2, rel=1e-12, abs=1e-12)
