"""Rimless wheel with torso: the paper's closed forms against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from ballwalk_sim.theory import rimless_wheel as rw
from ballwalk_sim.theory import rimless_wheel_reference as rw_ref

P = rw.WheelParams()  # the paper's M = 2 kg, l = 1 m, I = 1 kg m^2, 8 spokes
VALID_GRID = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]


def test_rbar_and_epsilon_closed_form():
    # eq. (5): (M l^2 cos(alpha) + I) / (M l^2 + I); eq. (15): epsilon = R^2
    expected = (2 * math.cos(math.pi / 4) + 1) / 3
    assert rw.rbar(P) == pytest.approx(expected, rel=1e-15)
    assert rw.epsilon(P) == pytest.approx(expected**2, rel=1e-15)
    # the round-foot / wheel-inertia generalisation reduces to (5) for point feet
    assert rw_ref.nonlinear_rbar(P) == pytest.approx(expected, rel=1e-14)


def test_nonlinear_rbar_conserves_angular_momentum_about_new_contact():
    p = rw.WheelParams(foot_radius=0.05, wheel_inertia=0.1)
    r, d, a = p.foot_radius, p.l - p.foot_radius, p.alpha / 2
    # pre-impact: rolling about the old foot at theta1 = +a; hub velocity per unit speed
    v_pre = np.array([r + d * math.cos(a), -d * math.sin(a)])
    v_post = np.array([r + d * math.cos(a), d * math.sin(a)])
    rel = np.array([-d * math.sin(a), d * math.cos(a) + r])  # hub - new contact point

    def momentum(v: np.ndarray, w: float) -> float:
        return p.M * (rel[1] * v[0] - rel[0] * v[1]) + (p.wheel_inertia + p.I) * w

    R = rw_ref.nonlinear_rbar(p)
    assert momentum(R * v_post, R) == pytest.approx(momentum(v_pre, 1.0), rel=1e-13)


def test_quintic_boundary_conditions():
    a, T = P.alpha, 0.7
    y0, yd0, ydd0 = rw.desired_output(0.0, a, T)
    y1, yd1, ydd1 = rw.desired_output(T, a, T)
    assert (y0, yd0, ydd0) == pytest.approx((-a / 2, 0.0, 0.0), abs=1e-15)
    assert (y1, yd1, ydd1) == pytest.approx((a / 2, 0.0, 0.0), abs=1e-12)
    # derivatives consistent with the position by central differences
    t, h = 0.31, 1e-5
    yp, ym = rw.desired_output(t + h, a, T)[0], rw.desired_output(t - h, a, T)[0]
    assert (yp - ym) / (2 * h) == pytest.approx(rw.desired_output(t, a, T)[1], rel=1e-8)


def test_expm_small_matches_scipy():
    rng = np.random.default_rng(1)
    for scale in (0.01, 1.0, 30.0):
        A = rng.standard_normal((7, 7)) * scale / 7
        assert np.allclose(
            rw.expm_small(A), expm(A), rtol=1e-12, atol=1e-12 * np.abs(expm(A)).max()
        )


@pytest.mark.parametrize("tset", [0.3, 0.5, 0.7, 1.0, 1.2])
def test_C1_C0_match_independent_quadrature(tset):
    c = rw.stance_coefficients(P, tset)
    q1, q0 = rw_ref.coefficients_by_quadrature(P, tset)
    assert c.C1 == pytest.approx(q1, rel=1e-9)
    assert c.C0 == pytest.approx(q0, rel=1e-9)
    assert c.C2 == pytest.approx(0.5 * 3.0 * (1 - rw.rbar(P) ** 2), rel=1e-15)


def test_equilibrium_solves_the_quadratic_and_energy_balance():
    a = rw.analytic(P, 0.7)
    assert a.valid
    v = a.vminus_eq
    assert a.C2 * v * v + a.C1 * v + a.C0 == pytest.approx(0.0, abs=1e-12)  # eq. (20)
    dE = -a.C1 * v - a.C0  # eq. (27)
    assert 0.5 * 3.0 * v * v == pytest.approx(rw.epsilon(P) * 0.5 * 3.0 * v * v + dE, rel=1e-12)


@pytest.fixture(scope="module")
def linear_grid():
    return {t: rw_ref.numeric(P, t, linear=True, rtol=1e-12) for t in VALID_GRID}


def test_analytic_qbar_matches_linear_finite_difference(linear_grid):
    for t, num in linear_grid.items():
        a = rw.analytic(P, t)
        assert a.valid and num.valid, t
        assert a.qbar == pytest.approx(num.qbar_fd, abs=1e-6), t
        assert a.vminus_eq == pytest.approx(num.vminus_eq, rel=1e-9), t


def test_deadbeat_tset_found():
    from ballwalk_sim.theory.rimless_wheel import deadbeat_tset

    t0 = deadbeat_tset(P)
    assert 0.7 < t0 < 0.8
    assert rw.analytic(P, t0).qbar == pytest.approx(0.0, abs=1e-10)
    # speed mode before, totter mode after (Q-bar changes sign)
    assert rw.analytic(P, t0 - 0.05).qbar > 0 > rw.analytic(P, t0 + 0.05).qbar


def test_validity_verdicts():
    assert rw.analytic(P, 0.7).valid
    bad = rw.analytic(P, 2.0)
    assert not bad.valid and bad.reason
    assert bad.qbar is not None  # the formula still returns a number: the check matters
    assert not rw_ref.numeric(P, 2.0, linear=True).valid


def test_nonlinear_reference_close_to_linear_for_small_angles():
    nl = rw_ref.numeric(P, 0.7, linear=False)
    lin = rw_ref.numeric(P, 0.7, linear=True)
    assert nl.valid
    assert nl.vminus_eq == pytest.approx(lin.vminus_eq, rel=0.02)
    assert nl.qbar_fd == pytest.approx(lin.qbar_fd, abs=0.02)
    # (34)-(35) with the paper's 0.01 rad/s perturbation is a biased estimate of the same
    assert nl.qbar_34 == pytest.approx(nl.qbar_fd, abs=0.01)


def test_passive_closed_form_matches_numeric_reference():
    p = rw.WheelParams(foot_radius=0.005, wheel_inertia=1e-3, slope=0.05)
    num = rw_ref.numeric(p, 1.0, linear=False, passive=True)
    assert num.valid
    assert num.vminus_eq == pytest.approx(rw_ref.passive_fixed_point(p), rel=1e-8)
    # point feet: the textbook formula
    q = rw.WheelParams(slope=0.05, wheel_inertia=1e-3)
    Ip = q.M + q.I + q.wheel_inertia
    R = rw_ref.nonlinear_rbar(q)
    v = math.sqrt(4 * q.M * q.g * math.sin(q.alpha / 2) * math.sin(0.05) / (Ip * (1 - R * R)))
    assert rw_ref.passive_fixed_point(q) == pytest.approx(v, rel=1e-14)


@settings(max_examples=25, deadline=None)
@given(M=st.floats(0.5, 10), l=st.floats(0.3, 2.0), I=st.floats(0.05, 5.0), t=st.floats(0.3, 1.0))
def test_restored_energy_is_affine_in_speed(M, l, I, t):
    p = rw.WheelParams(M=M, l=l, I=I)
    assert 0 < rw.rbar(p) < 1
    c = rw.stance_coefficients(p, t)
    # theta1(T) from the exponential is affine in v+: check against a direct exponential
    G = rw._stance_generator(p, t)
    for v in (0.3, 1.7):
        z = expm(G * t) @ np.array([-p.alpha / 2, v, 1, 0, 0, 0])
        assert z[0] == pytest.approx(c.th0 + c.th1 * v, rel=1e-9, abs=1e-12)
        assert z[1] == pytest.approx(c.om0 + c.om1 * v, rel=1e-9, abs=1e-12)


def test_batched_sweep_equals_pointwise_analytic():
    grid = np.linspace(0.2, 2.0, 19)
    for t, a in zip(grid, rw.analytic_sweep(P, grid)):
        b = rw.analytic(P, float(t))
        assert (a.valid, a.reason) == (b.valid, b.reason)
        assert a.C1 == pytest.approx(b.C1, rel=1e-12)
        assert a.C0 == pytest.approx(b.C0, rel=1e-12)
        if b.qbar is not None:
            assert a.qbar == pytest.approx(b.qbar, rel=1e-10, abs=1e-12)
            assert a.vminus_eq == pytest.approx(b.vminus_eq, rel=1e-12)
