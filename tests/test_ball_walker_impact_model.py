"""The collision model's impact model (controller spec ``collision.impact_model``, scenario option
and ``--impact-model``): "paper" is (17b) as written, "rigid-lump" gives the swing leg's lump
share the rate of the walker's rigid lump (the stance leg's) before the impact.

Physics: the floor impulse F0 acts at the cylinder's floor contact point and every other impulse
is internal, so the walker's angular momentum about that point is the same before and after the
impact. The rigid-lump map conserves the angular momentum of the walker as it is before the
impact (one rigid lump turning at b_s-); the paper's map conserves that of a walker whose lump
share beta I2 of the swing leg turns at the swing rate b_c-, off by beta I2 (b_c- - b_s-).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ballwalk_sim.jsonio import dumps
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import controller_spec, run_mujoco
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker import dynamics as dyn
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition, design_lqr
from ballwalk_sim.theory.ball_walker.params import nominal_params
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

P = nominal_params()
SPEC = load_controller_spec()
K = design_lqr(P, SPEC)
LM = dyn.linear_model(P)
PHI = closed_loop_transition(LM.A, LM.B, K, 0.5)


def _cross(r: np.ndarray, v: np.ndarray) -> float:
    return float(r[0] * v[1] - r[1] * v[0])


def angular_momentum(parts: list[tuple[float, np.ndarray, np.ndarray]], spins: float) -> float:
    """Angular momentum (N m s, counter-clockwise) about the floor contact point (0, -r0) of
    point masses (m, position relative to the cylinder centre, velocity) plus ``spins`` (the
    sum of I * clockwise rate of every body, subtracted)."""
    floor = np.array([0.0, -P.r0])
    return sum(m * _cross(r - floor, v) for m, r, v in parts) - spins


def hip(g: dict) -> np.ndarray:
    return np.array([g["x"] + g["L"] * g["sb"], g["y"] + g["L"] * g["cb"]])


def touchdown(case: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta_c, x-, qc-): a swing leg touching down with its hip on the support leg's hip
    (the configuration the collision model assumes) and a swing rate unlike the stance leg's."""
    rng = np.random.default_rng(case)
    x0 = np.array([-0.05, 0.0, 0.02, 0.0, 0.2, -0.1, 0.05, 0.0])
    x0 = x0 + rng.normal(size=8) * [0.02, 0.02, 0.02, 0.01, 0.05, 0.05, 0.05, 0.02]
    x_minus = PHI @ x0
    g_s = col.leg_geometry(P, x_minus[:4])
    g_c = col.leg_geometry(P, x0[:4])
    d = hip(g_s) - np.array([g_c["x"], g_c["y"]])  # ankle to the support leg's hip
    b = np.arctan2(d[0], d[1])
    theta_c = np.array([x0[0], x0[1], b - g_c["alpha"], np.hypot(*d) - P.L0])
    qc = np.array([0.3, -0.4, 1.5, -0.7, 0.1]) + rng.normal(size=5) * 0.1
    return theta_c, x_minus, qc


def momenta(impact_model: str, case: int) -> tuple[float, float, float]:
    """(L before the impact of the walker with a rigid lump, L after the map's impact, beta I2
    (b_c- - b_s-)) about the floor contact point."""
    theta_c, x_minus, qc = touchdown(case)
    coll = dataclasses.replace(SPEC.collision, impact_model=impact_model)
    imp = col.solve_impact(P, x_minus, qc, col.ImpactOptions(theta_c, None, coll, None))
    assert imp.residual < 1e-9
    sysm = col.system_for(P, theta_c, x_minus, coll)
    gs, gc = sysm.geo_s, sysm.geo_c
    a_s, a_c = np.array([gs["x"], gs["y"]]), np.array([gc["x"], gc["y"]])
    r_hip = hip(gs)
    np.testing.assert_allclose(hip(gc), r_hip, atol=1e-12)
    qo, qs, qcm = sysm.qo_minus, sysm.qs_minus, imp.qc_minus
    beta = SPEC.collision.beta
    # before: cylinder, stance foot, swing foot, one rigid lump turning with the stance leg
    b_s = qs[2] + qs[3]
    before = angular_momentum(
        [
            (P.m0, np.zeros(2), qo[:2]),
            (P.m1, a_s, qs[:2]),
            (P.m1, a_c, qcm[:2]),
            (P.m2, r_hip, sysm.J_s["M"] @ qs),
        ],
        P.I0 * qo[2] + P.I1 * (qs[2] + qcm[2]) + P.I2 * b_s,
    )
    # after: the lump split, beta on each leg at the common hip velocity (22b)
    qo2, qs2, qc2 = imp.qo_plus, imp.qs_plus, imp.qc_plus
    v_hip = sysm.J_s["M"] @ qs2
    np.testing.assert_allclose(sysm.J_c["M"] @ qc2, v_hip, atol=1e-9)
    after = angular_momentum(
        [
            (P.m0, np.zeros(2), qo2[:2]),
            (P.m1, a_s, qs2[:2]),
            (P.m1, a_c, qc2[:2]),
            (P.m2, r_hip, v_hip),
        ],
        P.I0 * qo2[2]
        + P.I1 * (qs2[2] + qc2[2])
        + beta * P.I2 * (qs2[2] + qs2[3] + qc2[2] + qc2[3]),
    )
    excess = beta * P.I2 * (qcm[2] + qcm[3] - b_s)
    return before, after, excess


@pytest.mark.parametrize("case", range(4))
def test_rigid_lump_map_conserves_the_rigid_walkers_angular_momentum(case) -> None:
    before, after, excess = momenta(col.RIGID_LUMP, case)
    assert abs(excess) > 0.5  # N m s: a swing rate unlike the stance leg's
    assert after == pytest.approx(before, abs=1e-9 * max(1.0, abs(before)))


@pytest.mark.parametrize("case", range(4))
def test_paper_map_starts_with_the_swing_leg_lump_share_at_the_swing_rate(case) -> None:
    """The paper's map conserves a momentum beta I2 (b_c- - b_s-) off the rigid walker's (the
    clockwise excess spin is counter-clockwise momentum -excess)."""
    before, after, excess = momenta(col.PAPER_IMPACT, case)
    assert after - before == pytest.approx(-excess, abs=1e-9 * max(1.0, abs(before)))


def test_the_maps_agree_when_the_swing_leg_turns_with_the_stance_leg() -> None:
    theta_c, x_minus, qc = touchdown(0)
    sysm = col.collision_system(P, theta_c, x_minus, SPEC.collision.beta)
    # the qc- nearest the given one with the hip velocity (22a) and alphadot + theta2dot = b_s-
    b_s = sysm.qs_minus[2] + sysm.qs_minus[3]
    A = np.vstack([sysm.J_c["M"], [0.0, 0.0, 1.0, 1.0, 0.0]])
    r = np.concatenate([sysm.J_s["M"] @ sysm.qs_minus, [b_s]]) - A @ qc
    qc = qc + A.T @ np.linalg.solve(A @ A.T, r)
    out = {}
    for model in col.IMPACT_MODELS:
        coll = dataclasses.replace(SPEC.collision, impact_model=model)
        out[model] = col.solve_impact(P, x_minus, qc, col.ImpactOptions(theta_c, None, coll, None))
    assert out["paper"].qc_minus[2] + out["paper"].qc_minus[3] == pytest.approx(b_s, abs=1e-12)
    np.testing.assert_allclose(out["rigid-lump"].z, out["paper"].z, atol=1e-9)


def test_paper_is_the_default_and_the_option_reaches_the_spec() -> None:
    assert SPEC.collision.impact_model == col.PAPER_IMPACT
    s = Scenario("ball-walker", options={"impact_model": "rigid-lump"})
    assert controller_spec(s).collision.impact_model == col.RIGID_LUMP
    assert controller_spec(Scenario("ball-walker")).collision.impact_model == col.PAPER_IMPACT
    with pytest.raises(Exception, match="--impact-model must be one of"):
        BallWalkerOptions.from_scenario(Scenario("ball-walker", options={"impact_model": "x"}))
    with pytest.raises(ValueError, match="impact model must be one of"):
        col.collision_system(P, np.zeros(4), np.zeros(8), 0.5, "soft")


@pytest.mark.parametrize("case", range(3))
def test_rigid_lump_fit_has_a_flat_direction_and_its_qp_keeps_the_cones(case) -> None:
    """In the rigid-lump map one swing velocity (at the hip velocity (22a)) changes no post-impact
    rate: the fit (29) is flat along it (the paper's is not). The QP must still return an impact
    inside the cones and bounds, measured in their own units (before the fix it returned 'ok'
    with the cone F1+ row 0.25 N s violated at the first rigid-lump plan, x0 below)."""
    if case == 0:  # that plan's x0 (paper walker, 0.02 rad/s, T 0.5 s, bounded realizable)
        x0 = np.array([-0.005, -0.1114, 0.114, -0.0029, 0.0174, -1.5228, 1.5036, -0.0853])
    else:
        x0 = np.array([-0.05, 0.0, 0.02, 0.0, 0.2, -0.1, 0.05, 0.0])
        x0 = x0 + np.random.default_rng(case).normal(size=8) * 0.03
    xf = PHI @ x0
    sv = {}
    for model in col.IMPACT_MODELS:
        coll = dataclasses.replace(SPEC.collision, impact_model=model)
        sysm = col.system_for(P, x0[:4], xf, coll)
        _, N = col.null_space(sysm.Q, sysm.b)
        s = np.linalg.svd(sysm.P @ N, compute_uv=False)
        sv[model] = s[-1] / s[0]
        status, z, pieces = col.fit_qp(P, sysm, x0[4:], coll, SPEC.bounds)
        if z is not None and status.startswith("ok"):
            C, d = pieces["C"], pieces["d"]
            assert np.min((C @ z - d) / np.linalg.norm(C, axis=1)) > -1e-7
            assert np.max(np.abs(sysm.Q @ z - sysm.b)) < 1e-9
        else:
            assert status == "qp_infeasible"
    assert sv[col.RIGID_LUMP] < 1e-12
    assert sv[col.PAPER_IMPACT] > 10 * col.FLAT_FIT


@pytest.mark.slow
def test_contact_swing_with_the_rigid_lump_map_meets_mujocos_impulse() -> None:
    """The contact swing walking a rigid-lump plan (paper walker, bounded realizable linear plan,
    0.02 rad/s): MuJoCo's F1 against the collision model applied to the measured pre-impact
    state, the run's own (rigid-lump) map. Measured over 100 steps: median 0.043, max 0.27
    relative (the paper's map on its own plan: 0.475 median over 20 steps at 0.05 rad/s)."""
    options = {
        "swing": "contact",
        "bounded": True,
        "starts": 30,
        "speed": 0.02,
        "impact_model": "rigid-lump",
    }
    res = json.loads(dumps(run_mujoco(Scenario("ball-walker", steps=5, options=options)).to_json()))
    assert res["impact_model"] == col.RIGID_LUMP
    assert res["status"] == "ok"
    errs = []
    for s in res["steps"]:
        f, fm = np.asarray(s["impulses"]["F1"]), np.asarray(s["impulses_model"]["F1"])
        errs.append(np.linalg.norm(f - fm) / np.linalg.norm(fm))
    print(f"F1 relative error per step: {np.round(errs, 3)}")
    assert np.median(errs) < 0.1
