"""Ball walker: the MJCF, the parameter table and the linear/nonlinear single-support models."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ballwalk_sim import plant
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.theory.ball_walker import dynamics as dyn
from ballwalk_sim.theory.ball_walker.params import (
    MODEL,
    PARAMETERS,
    BallWalkerParams,
    load_params,
    nominal_params,
    with_swing_mass,
)

P = nominal_params()


def test_params_read_back_from_model() -> None:
    assert P == BallWalkerParams(0.5, 157.0, 20.0, 4.0, 0.05, 0.10, 0.15, 61.0, 12.0, 0.8, 9.81)
    for name in (
        "r0",
        "m0",
        "I0",
        "m1",
        "I1",
        "m2",
        "I2",
        "L0",
        "l_heel",
        "l_toe",
        "timestep",
        "friction",
    ):
        assert name in PARAMETERS


def test_overrides_go_through_the_spec() -> None:
    q = load_params({"m2": 70.0, "I2": 15.0, "L0": 0.9, "l_toe": 0.2})
    assert (q.m2, q.I2, q.L0, q.l_toe, q.l_heel) == pytest.approx((70, 15, 0.9, 0.2, 0.1))
    with pytest.raises(BallwalkError):
        load_params({"m2": -1.0})
    with pytest.raises(BallwalkError):
        load_params({"nope": 1.0})


def test_paper_matrices_spec_values() -> None:
    lm = dyn.linear_model(P)
    M_spec = [
        [272.94, 99.89, 99.84, 0],
        [99.89, 51.09, 51.04, 0],
        [99.84, 51.04, 51.04, 0],
        [0, 0, 0, 61],
    ]
    np.testing.assert_allclose(lm.M, M_spec, atol=1e-9)
    assert lm.G[1, 1] == pytest.approx(-159.903, abs=1e-3)
    assert lm.G[0, 0] == pytest.approx(-797.553, abs=1e-3)
    assert np.linalg.matrix_rank(lm.A) == 7  # l is a free double integrator
    ev = np.sort_complex(np.linalg.eigvals(lm.A))
    assert np.max(ev.real) == pytest.approx(4.103, abs=1e-3)
    assert np.max(np.abs(ev.imag)) == pytest.approx(79.88, abs=1e-2)


def test_nonlinear_model_linearizes_to_M_and_G() -> None:
    lm = dyn.linear_model(P)
    M0 = dyn.mass_matrix(P, np.zeros(4))
    assert np.max(np.abs(M0 - lm.M)) <= 1e-6 * np.max(np.abs(lm.M))
    G_fd = dyn.stiffness_fd(P)
    assert np.max(np.abs(G_fd - lm.G)) <= 1e-6 * np.max(np.abs(lm.G))
    A_fd, B_fd = dyn.linearize_nonlinear(P)
    assert np.max(np.abs(A_fd - lm.A)) <= 1e-6 * np.max(np.abs(lm.A))
    assert np.max(np.abs(B_fd - lm.B)) <= 1e-6 * np.max(np.abs(lm.B))


@pytest.mark.parametrize("swing_mass", ["none", "lumped"])
def test_nonlinear_model_conserves_energy(swing_mass: str) -> None:
    """Unforced (u = 0, static leg force = m2 g; with the swing leg in the model,
    ``--swing-mass lumped``, (m2 + m_swing) g) motion conserves T + V - m_carried g l."""
    from scipy.integrate import solve_ivp

    model = plant.load_plant(MODEL, PARAMETERS, None).model
    p = with_swing_mass(P, model, swing_mass)
    x0 = np.array([0.02, -0.01, 0.01, 0.0, 0.1, -0.05, 0.0, 0.02])

    def energy(x):
        th, thd = x[:4], x[4:]
        kinetic = 0.5 * thd @ dyn.mass_matrix(p, th) @ thd
        return kinetic + dyn.potential(p, th) - p.m_carried * p.g * th[3]

    sol = solve_ivp(
        lambda t, x: dyn.nonlinear_rhs(p, x, np.zeros(2)),
        (0, 0.3),
        x0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
    )
    e = [energy(x) for x in sol.y.T]
    assert max(e) - min(e) < 1e-7 * abs(e[0])


# --- the MJCF reproduces the model ------------------------------------------------------------


def _model_without_swing_foot() -> mujoco.MjModel:
    spec, _ = plant.load_spec(MODEL)
    b = spec.body("foot_b")
    b.mass = 1e-9
    b.inertia = [1e-9, 1e-9, 1e-9]
    return spec.compile()


def _qpos_of_theta(m: mujoco.MjModel, theta: np.ndarray) -> np.ndarray:
    """MuJoCo qpos for the single-support configuration theta (stance leg a, hip locked)."""
    pos = dyn.positions(P, theta)
    q = np.zeros(m.nq)
    adr = {
        j: m.jnt_qposadr[m.joint(j).id]
        for j in (
            "cyl_x",
            "cyl_z",
            "cyl_rot",
            "torso_x",
            "torso_z",
            "torso_pitch",
            "hip_a",
            "leg_a",
            "ankle_a",
        )
    }
    q[adr["cyl_x"]] = pos["c"][0]
    q[adr["cyl_rot"]] = theta[0]
    q[adr["torso_x"]] = pos["pM"][0]
    q[adr["torso_z"]] = pos["pM"][1] - (2 * P.r0 + P.L0)
    q[adr["torso_pitch"]] = pos["b"]
    q[adr["leg_a"]] = theta[3]
    q[adr["ankle_a"]] = theta[2]
    return q


@pytest.mark.parametrize("swing_mass", ["none", "lumped"])
def test_mujoco_mass_matrix_and_potential_reproduce_M_and_G(swing_mass: str) -> None:
    """qpos of theta directly (stance leg a, hip locked, swing joints at 0): MuJoCo's mass
    matrix pulled back and its potential's Hessian are M, G of (1) - for the paper's model
    with the swing foot made massless, and (``--swing-mass lumped``) for the MJCF's real swing
    foot held at its hip pose (rel. 1e-5 / 1e-4)."""
    if swing_mass == "none":
        m, p = _model_without_swing_foot(), P
    else:
        m = plant.load_plant(MODEL, PARAMETERS, None).model
        p = with_swing_mass(P, m, swing_mass)
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)
    h = 1e-6
    J = np.zeros((m.nq, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        J[:, i] = (_qpos_of_theta(m, e) - _qpos_of_theta(m, -e)) / (2 * h)
    d.qpos[:] = _qpos_of_theta(m, np.zeros(4))
    mujoco.mj_forward(m, d)
    Mfull = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, Mfull)
    M_pull = J.T @ Mfull @ J
    lm = dyn.linear_model(p)
    np.testing.assert_allclose(M_pull, lm.M, atol=1e-5 * np.abs(lm.M).max())

    def V(theta):
        d.qpos[:] = _qpos_of_theta(m, theta)
        mujoco.mj_forward(m, d)
        return d.energy[0]

    hh = 1e-4
    G = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            ei, ej = np.eye(4)[i] * hh, np.eye(4)[j] * hh
            G[i, j] = (V(ei + ej) - V(ei - ej) - V(-ei + ej) + V(-ei - ej)) / (4 * hh * hh)
    np.testing.assert_allclose(G, lm.G, atol=1e-4 * np.abs(lm.G).max())


def test_mujoco_model_stands_still_with_fixed_stance() -> None:
    """All leg joints locked (fixed stance) at the upright equilibrium: nothing moves."""
    spec, _ = plant.load_spec(MODEL)
    for j in ("hip_a", "leg_a", "ankle_a", "hip_b", "leg_b", "ankle_b"):
        eq = spec.add_equality()
        eq.type = mujoco.mjtEq.mjEQ_JOINT
        eq.name1 = j
        eq.data[:5] = [0, 1, 0, 0, 0]
        eq.solref = [4e-4, 1.0]
    for e in spec.equalities:
        if e.name in ("lock_hip_a", "lock_hip_b"):
            e.active = False
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    start = d.xpos.copy()
    for _ in range(int(0.5 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    assert np.max(np.abs(d.xpos - start)) < 1e-4  # contact settling only (m)
    assert np.max(np.abs(d.qvel)) < 1e-3
