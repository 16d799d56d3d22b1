"""Semicircular-foot biped theory (Asano, seed 002, section V): closed forms, impact map,
restored energy, analytic Q-bar against numeric step maps, passive compass gait."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.theory import compass_gait as cg
from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory import semicircular_biped_energy as sb_energy
from ballwalk_sim.theory import semicircular_biped_reference as ref

P = sb.BipedParams(J=1e-4)  # the MJCF defaults (shared/spec/asano.md + MuJoCo's leg inertia)
GEOMETRIES = [
    sb.BipedParams(),
    sb.BipedParams(r=0.0),
    sb.BipedParams(r=0.35, alpha=0.3, J=0.02),
    sb.BipedParams(m=3.0, mH=7.0, a=0.6, b=0.4, r=0.1, alpha=0.15, J=1e-3),
]


def test_dynamics_match_the_spec_closed_forms_and_the_slope_form() -> None:
    rng = np.random.default_rng(1)
    for p in GEOMETRIES:
        for _ in range(5):
            th, thd = rng.normal(size=2), rng.normal(size=2)
            assert np.allclose(sb.mass_matrix(p, th), sb.mass_matrix_closed_form(p, th), atol=1e-12)
            assert np.allclose(sb.bias(p, th, thd), sb.bias_closed_form(p, th, thd), atol=1e-12)
            q = p.with_(slope=0.08)
            M11, M12, M22, h1, h2 = sb.dynamics_scalar(q, *th, *thd)
            assert np.allclose([[M11, M12], [M12, M22]], sb.mass_matrix(q, th), atol=1e-12)
            assert np.allclose([h1, h2], sb.bias(q, th, thd), atol=1e-12)


def test_unactuated_dynamics_conserve_energy() -> None:
    """M thetadd + h = 0 conserves K + V (h is consistent with M and the potential)."""
    p = P.with_(slope=0.05)

    def rhs(t, x):
        M11, M12, M22, h1, h2 = sb.dynamics_scalar(p, *x)
        acc = np.linalg.solve([[M11, M12], [M12, M22]], [-h1, -h2])
        return [x[2], x[3], *acc]

    x0 = np.array([-0.2, 0.3, 0.8, -1.5])
    sol = solve_ivp(rhs, (0, 1.0), x0, rtol=1e-12, atol=1e-12, method="DOP853")
    e0 = sb.energy(p, x0[:2], x0[2:])
    e1 = sb.energy(p, sol.y[:2, -1], sol.y[2:, -1])
    assert abs(e1 - e0) < 1e-8 * abs(e0)


@pytest.mark.parametrize("p", GEOMETRIES)
def test_xi1_impulse_equations_equal_angular_momentum(p: sb.BipedParams) -> None:
    assert abs(sb.xi1_impulse(p) - sb.xi1_angular_momentum(p)) < 1e-10
    assert 0 < sb.xi1_impulse(p) < 1
    # hip locked: both legs leave the impact at the same rate (39)
    Xi = sb.impact_map(p)
    assert abs((Xi @ sb.ONES)[0] - (Xi @ sb.ONES)[1]) < 1e-12
    assert sb.old_foot_liftoff_speed(p) > 0  # the old stance foot leaves the ground


def test_free_hip_impact_conserves_both_angular_momenta() -> None:
    """Passive compass-gait impact: whole walker about the new contact, old stance leg about
    the hip (the two balances of the classic model) are conserved by the impulse solution."""
    p = sb.BipedParams(r=0.05, J=1e-3)
    phi = 0.27
    th = np.array([phi, -phi])
    thd = np.array([1.3, 1.9])
    post = sb.impact_map(p, hip_locked=False, theta_minus=th) @ thd

    def momenta(theta, rates, stance_contact: str, leg_about_hip: str):
        pts = sb.points(p, theta)
        vel = {
            k: J @ rates for k, (_, J, _) in zip(("m1", "hip", "m2"), sb._mass_jacobians(p, theta))
        }
        mass = {"m1": p.m, "hip": p.mH, "m2": p.m}
        c = pts[stance_contact]

        def cross(u, v):
            return u[0] * v[1] - u[1] * v[0]

        # leg rotation is -thetadot about +y in the x-z plane
        total = sum(mass[k] * cross(pts[k] - c, vel[k]) for k in mass) - p.J * rates.sum()
        k = leg_about_hip
        spin = -p.J * rates[0 if k == "m1" else 1]
        hip = mass[k] * cross(pts[k] - pts["hip"], vel[k]) + spin  # absolute velocities
        return total, hip

    L_pre, Lh_pre = momenta(th, thd, "contact2", "m1")
    L_post, Lh_post = momenta(-th, post, "contact1", "m2")
    assert L_post == pytest.approx(L_pre, abs=1e-10)
    assert Lh_post == pytest.approx(Lh_pre, abs=1e-10)


def test_output_following_state_space_tracks_the_quintic() -> None:
    """x' = A x + B yddot_d keeps y = S^T theta on y_d (41) and ydot on its derivative."""
    x0 = sb_energy.post_impact_state(P, sb.xi1_impulse(P), 0.9)
    for t in (0.1, 0.35, 0.6, 0.7):
        x = sb_energy.state_during_stance(P, 0.7, x0, t)
        assert x[0] - x[1] == pytest.approx(sb.y_desired(P.alpha, 0.7, t), abs=1e-12)
        assert x[2] - x[3] == pytest.approx(sb.yd_desired(P.alpha, 0.7, t), abs=1e-12)
    assert sb.y_desired(P.alpha, 0.7, 0.0) == -2 * P.alpha
    assert sb.y_desired(P.alpha, 0.7, 0.7) == 2 * P.alpha


@pytest.mark.parametrize("tset", [0.4, 0.7, 1.0])
def test_restored_energy_matches_independent_quadrature(tset: float) -> None:
    """Delta E = int ydot_d u_H dt (42) by adaptive quadrature of (40) along the closed-form
    stance trajectory equals -C1 v- - C0 from the augmented exponential, to 1e-9 relative."""
    c = sb_energy.energy_coefficients(P, tset)
    M0, G0 = sb.linearization(P)
    Mi = np.linalg.inv(M0)
    s = sb.S @ Mi @ sb.S
    for v in (0.7, 1.1):
        x0 = sb_energy.post_impact_state(P, c.xi1, v)

        def power(t: float, x0=x0) -> float:
            th = sb_energy.state_during_stance(P, tset, x0, t)[:2]
            u = (sb.ydd_desired(P.alpha, tset, t) + sb.S @ Mi @ G0 @ th) / s  # (40)
            return sb.yd_desired(P.alpha, tset, t) * u

        dE, _ = quad(power, 0.0, tset, epsabs=0, epsrel=1e-12, limit=200)
        assert -c.C1 * v - c.C0 == pytest.approx(dE, rel=1e-9)


@pytest.mark.parametrize("tset", [0.3, 0.5, 0.7, 0.9, 1.05])
def test_analytic_qbar_with_linear_inertia_is_the_lti_switching_map(tset: float) -> None:
    a = sb_energy.predict(P, tset, "linear")
    r = ref.reference(P, tset, "linear", v_guess=a.vminus_eq)
    assert a.valid and r.valid
    assert abs(a.qbar - r.qbar_fd) < 1e-6
    assert r.vminus_eq == pytest.approx(a.vminus_eq, rel=1e-8)


def test_paper_inertia_variant_and_nonlinear_model_are_close_not_equal() -> None:
    """I' = 1^T M(alpha) 1 differs from 1^T M0 1: the two analytic Q-bars differ by ~0.007 at
    0.7 s, both within 0.01 of the nonlinear model's own finite-difference Q-bar."""
    a, al = sb_energy.predict(P, 0.7, "paper"), sb_energy.predict(P, 0.7, "linear")
    nl = ref.reference(P, 0.7, "nonlinear", v_guess=a.vminus_eq)
    assert sb.inertia_impact(P) != pytest.approx(sb.inertia_linear(P), rel=1e-3)
    assert 1e-3 < abs(a.qbar - al.qbar) < 0.02
    assert abs(a.qbar - nl.qbar_fd) < 0.01 and abs(al.qbar - nl.qbar_fd) < 0.01


def test_gait_range_deadbeat_and_mode_change() -> None:
    """Speed mode (Q-bar > 0) -> deadbeat -> totter mode (Q-bar < 0) inside the gait range;
    beyond it the analytic formula still returns a number but the existence check says no."""
    for variant in ("paper", "linear"):
        lo, hi = sb_energy.gait_range(P, variant, lo=0.1, hi=2.0, n=40)
        tdb = sb_energy.deadbeat_tset(P, variant, lo=0.1, hi=2.0, n=40)
        assert lo < tdb < hi
        assert (
            sb_energy.predict(P, tdb - 0.05, variant).qbar
            > 0
            > sb_energy.predict(P, tdb + 0.05, variant).qbar
        )
        beyond = sb_energy.predict(P, hi + 0.05, variant)
        assert not beyond.valid and beyond.qbar is not None and "falls back" in beyond.reason
    nl = ref.reference(P, hi + 0.05, "nonlinear")
    assert not nl.valid and nl.reason


def test_bad_geometry_is_a_one_line_error() -> None:
    with pytest.raises(BallwalkError, match="alpha"):
        P.with_(alpha=1.6).check()
    with pytest.raises(BallwalkError, match="foot_radius"):
        P.with_(r=1.2).check()
    P.check()


def test_passive_compass_gait_fixed_point_and_energy_balance() -> None:
    """Point feet, slope 3 degrees: a stable period-one gait (Goswami et al.'s classic walker,
    phi ~ 0.27 rad); on the cycle the kinetic energy lost at impact equals the potential energy
    released by one step down the slope."""
    p = sb.BipedParams(r=0.0, slope=0.0524, J=1e-4)
    g = cg.fixed_point(p, np.array([0.27, 1.09, 0.38]))
    assert g.residual < 1e-10 and g.stable
    assert g.z[0] == pytest.approx(0.27, abs=0.01)
    st = cg.step(p, g.z)
    M_pre = sb.mass_matrix(p, st.theta_minus)
    ke_pre = 0.5 * st.thetadot_minus @ M_pre @ st.thetadot_minus
    th_plus = np.array([-g.z[0], g.z[0]])
    ke_post = 0.5 * g.z[1:] @ sb.mass_matrix(p, th_plus) @ g.z[1:]
    step_length = 2 * p.l * math.sin(g.z[0])
    drop = (2 * p.m + p.mH) * p.g * math.sin(p.slope) * step_length
    assert ke_pre - ke_post == pytest.approx(drop, rel=1e-8)


@pytest.mark.parametrize("tset", [1.10, 1.13, 1.142, 1.147, 1.16])
def test_integration_free_existence_check_agrees_with_the_lti_integration(tset: float) -> None:
    """Near the upper gait edge (the walker may roll backwards over the top of the locked
    potential) the energy argument and solve_ivp agree on whether the posture is reached."""
    a = sb_energy.predict(P, tset, "linear")
    assert a.vminus_eq is not None
    try:
        ref.stance(P, tset, a.rbar * a.vminus_eq, "linear")
        reached = True
    except Exception:
        reached = False
    assert a.valid == reached


def test_batched_sweep_equals_the_pointwise_prediction() -> None:
    ts = [0.3, 0.6, 0.9, 1.1]
    for variant in ("paper", "linear"):
        v, q = sb_energy.analytic_sweep(P, ts, variant)
        for t, vv, qq in zip(ts, v, q):
            a = sb_energy.predict(P, t, variant)
            assert vv == pytest.approx(a.vminus_eq, rel=1e-12)
            assert qq == pytest.approx(a.qbar, rel=1e-10, abs=1e-12)


def test_the_feet_are_essential() -> None:
    """shared/spec/asano.md: with r = 0 or 0.1 the output-following gait mostly does not exist
    for these masses; with r = 0.2 it spans T_set up to ~1.13 s."""
    for r, t_max in ((0.0, 0.35), (0.1, 0.7)):
        p = P.with_(r=r)
        assert sb_energy.gait_range(p, "paper", lo=0.1, hi=2.0, n=39)[1] < t_max
        assert not sb_energy.predict(p, 0.7).valid and not ref.reference(p, 0.7, "nonlinear").valid
    assert sb_energy.gait_range(P, "paper", lo=0.1, hi=2.0, n=39)[1] > 1.1
