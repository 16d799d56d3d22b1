"""Finite-difference Poincare maps: fixed point and Floquet multipliers against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballwalk_sim.analysis.floquet import fixed_point, floquet, linear_map_multipliers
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


@pytest.mark.slow
def test_rimless_wheel_floquet_from_mujoco():
    """Full-state Poincare map of MuJoCo's rimless wheel: one multiplier is the stance-speed
    multiplier lambda = Q-bar R-bar of the nonlinear reference of the same geometry, the other
    two (output y and its rate) are near zero, as exact output following predicts."""
    from ballwalk_sim import walkers
    from ballwalk_sim.analysis.floquet_rimless_wheel import rimless_wheel_floquet
    from ballwalk_sim.sim.scenario import Scenario

    if "rimless-wheel" not in walkers.available():
        pytest.skip("rimless wheel not installed")
    res = rimless_wheel_floquet(Scenario("rimless-wheel", options={"tset": 0.7}))
    pred = res.extra["prediction"]
    assert res.residual < 1e-7  # MuJoCo's own fixed point
    lead, rest = res.multipliers[0], res.multipliers[1:]
    assert abs(lead.imag) < 1e-12
    # measured 0.0793 (delta) / 0.0680 (delta/2) against 0.0778 (nonlinear reference)
    assert lead.real == pytest.approx(pred["lambda_nonlinear"], abs=0.015)
    assert np.all(np.abs(rest) < 1e-3)  # measured ~1e-5 and ~1e-8
    assert res.extra["multipliers_fd_change"] < 0.02


def _biped_available() -> bool:
    from ballwalk_sim import walkers

    return "biped" in walkers.available()


@pytest.mark.slow
def test_biped_floquet_output_following_and_passive():
    """Biped: output following leaves one multiplier (the stance-speed lambda of the
    nonlinear reference) and two near zero; passive walking matches the walker's own
    hybrid-ODE compass-gait eigenvalues (a complex pair and a real one)."""
    if not _biped_available():
        pytest.skip("biped not installed")
    from ballwalk_sim.analysis.floquet_biped import biped_floquet
    from ballwalk_sim.sim.scenario import Scenario

    res = biped_floquet(Scenario("biped", options={"tset": 0.7}))
    pred = res.extra["prediction"]
    # measured 0.463 (delta) / 0.484 (delta/2) against 0.4415 (nonlinear reference)
    assert res.multipliers[0].real == pytest.approx(pred["lambda_nonlinear"], abs=0.05)
    assert np.all(np.abs(res.multipliers[1:]) < 1e-3)
    passive = biped_floquet(
        Scenario(
            "biped", params={"slope": 0.0524, "foot_radius": 0.005}, options={"passive": True}
        ),
        delta=(0.01, 0.02, 0.02),
    )
    model = np.asarray(passive.extra["prediction"]["multipliers"])
    # measured -0.178 +- 0.572j, 0.141 against the model's -0.194 +- 0.545j, 0.132
    assert np.allclose(np.sort_complex(passive.multipliers), np.sort_complex(model), atol=0.05)


@pytest.mark.slow
def test_ball_walker_floquet_mujoco_matches_linear_model():
    """Ball walker (kinematic swing, paper-literal plan, Section V reset on): MuJoCo's
    finite-difference return map at the impact section against the same map of the linear
    model (walk_linear, one step). The reset's blending (39)-(40) puts the two leading
    multipliers at 1 - k_p = 1 - k_s = 0.8 in both; the MuJoCo spectrum follows the linear one
    to within the single-support model error (measured: MuJoCo 0.799993, 0.7818, 0.2605,
    0.0166, 0.0066, < 1e-6 against 0.800000, 0.7985, 0.2527, 0.0081 (pair), < 1e-6; the largest
    gap 0.017 is the second multiplier). The FD error is small against the Jacobian's entries
    (up to ~7): max |J(d) - J(d/2)| 2.3e-4, multipliers change by 1e-4."""
    from ballwalk_sim.analysis.floquet_ball_walker import ball_walker_floquet, ball_walker_scenario

    res = ball_walker_floquet(ball_walker_scenario(0.2, reset=True))
    pred = res.extra["prediction"]
    assert res.residual < 1e-6  # MuJoCo's own fixed point (measured 5e-8)
    # spectral radius: set by the reset gain in both (measured |0.799993 - 0.800000| = 7e-6);
    # 5e-3 is 50x the FD change of the MuJoCo multipliers
    assert res.spectral_radius == pytest.approx(pred["spectral_radius"], abs=5e-3)
    assert res.spectral_radius == pytest.approx(max(pred["reset_gain_multipliers"]), abs=5e-3)
    # every multiplier (by modulus): within 0.03 of the linear model's (measured max 0.017,
    # the single-support MuJoCo-vs-linear difference of ~1e-3 rad per step)
    assert np.allclose(np.abs(res.multipliers), np.abs(pred["multipliers"]), atol=0.03)
    # the finite-difference estimates are converged
    assert res.fd_error < 2e-3
    assert res.extra["multipliers_fd_change"] < 1e-3
    # the linear model's FD multipliers against its chain-rule (exact Phi_d) ones
    assert np.allclose(
        np.abs(pred["multipliers"]), np.abs(pred["multipliers_chain_rule"]), atol=1e-3
    )


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="reset off, the paper-literal plan's qc- (ydot -95 m/s, alphadot 489 rad/s) makes "
    "theta1dot+ depend on the pre-impact pose at ~1000 (rad/s)/rad, so MuJoCo's ~1e-3 rad "
    "single-support difference from the linear model changes the map: measured MuJoCo "
    "spectral radius 1.604 (unstable; the rollout falls after 7 steps) against 0.768 (linear)",
)
def test_ball_walker_floquet_reset_off_matches_linear_model():
    from ballwalk_sim.analysis.floquet_ball_walker import ball_walker_floquet, ball_walker_scenario

    res = ball_walker_floquet(ball_walker_scenario(0.2, reset=False))
    assert res.spectral_radius == pytest.approx(
        res.extra["prediction"]["spectral_radius"], abs=0.05
    )


@pytest.mark.parametrize(
    "argv",
    [
        ["floquet", "rimless-wheel", "--no-reset"],
        ["floquet", "biped", "--speed", "0.4"],
        ["floquet", "ball-walker", "--speed", "-1"],
    ],
)
def test_floquet_cli_bad_ball_walker_options_are_one_line_errors(argv, capsys):
    from ballwalk_sim import cli

    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ballwalk: error:") and "\n" not in err


def test_complex_multipliers_are_json_ready():
    """A map with a complex pair: to_dict() (with the extra spectra) is strict JSON."""
    import json

    from ballwalk_sim.jsonio import dumps

    R = np.array([[0.5, -0.4], [0.4, 0.5]])  # multipliers 0.5 +- 0.4j
    res = floquet(lambda x: R @ x, [0.1, 0.0], delta=1e-4)
    assert np.allclose(np.sort_complex(res.multipliers), [0.5 - 0.4j, 0.5 + 0.4j])
    d = json.loads(dumps(res.to_dict()))
    assert sorted(d["multipliers_half_delta"]["imag"]) == pytest.approx([-0.4, 0.4])
