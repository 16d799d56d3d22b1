"""Checks of the MuJoCo ball walker against its models: M and G read back from MuJoCo, one
LQR single-support step against the rigid nonlinear and linear models, one real impact against
the collision model.

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball": linear model (1)-(2), LQR law (3), collision model (17)-(29), IK (34)-(35).
Units: rad, m, s; frames as in ``control.ball_walker`` (MuJoCo x forward, z up).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from ballwalk_sim.control.ball_walker import Layout, Placer, world_pose
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Plant, compile_spec
from ballwalk_sim.sim.ball_walker import WALKER, BallWalkerRun
from ballwalk_sim.sim.ball_walker_mjcf import build_models, prepare_spec
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import Setup, setup_for
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.dynamics import nonlinear_rhs
from ballwalk_sim.theory.ball_walker.nominal import Theory, build_theory
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams, with_swing_mass
from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

SINGLE_STEP_X0 = np.array([-0.03, 0.01, 0.0, 0.0, 0.08, -0.02, 0.0, 0.0])
# the impact check's run: nominal model, paper-literal plan, contact swing, reset off
IMPACT_CHECK_SCENARIO = Scenario(
    WALKER,
    steps=1,
    options={"speed": 0.2, "step_time": 0.5, "reset": False, "bounded": False, "swing": "contact"},
)


def linear_model_from_mujoco(
    plant: Plant, h: float = 1e-5, swing: str = "kinematic"
) -> tuple[np.ndarray, np.ndarray]:
    """M and G of eq. (1) pulled back from MuJoCo at the upright state, in the run-ready model
    of swing mode ``swing`` (kinematic: massless swing leg; contact: the real swing leg, held
    at qpos0, i.e. rigid with the lump along the stance leg: ``--swing-mass lumped``).

    theta -> qpos is the paper's rolling kinematics (``Placer``), J = dqvel/dthetadot (swing
    joints at rest); M = J^T M_mj J with MuJoCo's mass matrix; G = d/dtheta (J^T g_mj) - the
    static leg force's term, g_mj = qfrc_bias at zero velocity (gravity), by central
    differences (step h).
    """
    m = build_models(plant, swing)[0]
    d = mujoco.MjData(m)
    lay = Layout.from_model(m)
    p = BallWalkerParams.from_model(plant.model)
    if swing == "contact":
        p = with_swing_mass(p, plant.model, "lumped")
    placer = Placer(m, lay)
    c = np.array([0.0, p.r0])

    def put(theta: np.ndarray, rates: np.ndarray) -> None:
        x = np.concatenate([theta, rates])
        placer.place(d, 0, world_pose(x, c, 0.0, p.r0, p.L0), 0.0, np.zeros(3), np.zeros(3))

    def jac(theta: np.ndarray) -> np.ndarray:
        cols = []
        for i in range(4):
            e = np.zeros(4)
            e[i] = 1.0
            put(theta, e)
            cols.append(d.qvel.copy())
        return np.array(cols).T

    def grad_v(theta: np.ndarray) -> np.ndarray:
        J = jac(theta)
        put(theta, np.zeros(4))
        mujoco.mj_forward(m, d)
        # dV/dtheta minus the work of the static leg force m2 g on l
        return J.T @ d.qfrc_bias - np.array([0.0, 0.0, 0.0, p.m_carried * p.g])

    zero = np.zeros(4)
    J = jac(zero)
    put(zero, np.zeros(4))
    mujoco.mj_forward(m, d)
    Mmj = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, Mmj)
    M = J.T @ Mmj @ J
    G = np.zeros((4, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        G[:, i] = (grad_v(e) - grad_v(-e)) / (2.0 * h)
    return M, 0.5 * (G + G.T)


def single_step_comparison(
    plant: Plant, x0: np.ndarray, T: float = 0.5, swing: str = "kinematic"
) -> dict[str, Any]:
    """One LQR single-support step in MuJoCo (real rolling contacts) from ``x0`` against the
    rigid nonlinear model (theory ``nonlinear_rhs``, DOP853, same zero-order-hold law) and the
    linear prediction Phi(T) x0. Errors: max over (theta0, theta1, theta2, l) at T (rad, m);
    floor slip of the cylinder (m).

    swing "kinematic": the massless swing leg of the paper's model (the compiled stance loop).
    swing "contact": the real swing leg (MJCF mass), its servo holding it at its hip pose
    qpos0 (along the stance leg, sole not colliding), against the model with
    ``--swing-mass lumped`` (K designed on it); 'err_nonlinear_massless' is the paper's
    model (massless swing leg) under the same K on the same step, for scale;
    'swing_hold_error' the servo's largest joint error at T (rad, m)."""
    p = BallWalkerParams.from_model(plant.model)
    if swing == "contact":
        p = with_swing_mass(p, plant.model, "lumped")
    cs = load_controller_spec()
    x0 = np.asarray(x0, float)
    th = build_theory(p, p, cs, None, step_time=T, control_period=cs.walk.control_period, x0=x0)
    run = _held_swing_run(plant, th, T) if swing == "contact" else None
    if run is None:
        run = BallWalkerRun(plant, th, BallWalkerOptions(step_time=T))
        run.start_at(x0)
        fail = run.stance_phase(0)
    else:
        fail = next(filter(None, (run.control_period(0, k, 0.0) for k in range(run.n_ctrl))), None)
        mujoco.mj_step1(run.m, run.d)
    if fail is not None:
        raise BallwalkError(f"single-support check failed: {fail[1]}")
    c, phi = run.cylinder_state()
    xf = run.obs.leg_state(run.d, 0)
    x = _nonlinear_step(p, th.K, x0, run.n_ctrl, run.period)
    x_lin = th.phi_T @ x0
    out = {
        "x_mujoco": xf,
        "x_nonlinear": x,
        "x_linear": x_lin,
        "err_nonlinear": float(np.max(np.abs(xf[:4] - x[:4]))),
        "err_linear": float(np.max(np.abs(xf[:4] - x_lin[:4]))),
        "slip_floor": float(c[0] - p.r0 * phi),
    }
    if swing == "contact":
        p0 = BallWalkerParams.from_model(plant.model)
        x_massless = _nonlinear_step(p0, th.K, x0, run.n_ctrl, run.period)
        out["err_nonlinear_massless"] = float(np.max(np.abs(xf[:4] - x_massless[:4])))
        out["swing_hold_error"] = float(np.max(np.abs(run.leg_q(1))))
    return out


def _nonlinear_step(
    p: BallWalkerParams, K: np.ndarray, x0: np.ndarray, n: int, period: float
) -> np.ndarray:
    """The rigid nonlinear model's state after n control periods of u = -K x (ZOH), DOP853."""
    x = np.asarray(x0, float).copy()
    for _ in range(n):
        u = -K @ x
        sol = solve_ivp(
            lambda t, y, u=u: nonlinear_rhs(p, y, u),
            (0.0, period),
            x,
            rtol=1e-10,
            atol=1e-12,
            method="DOP853",
        )
        x = sol.y[:, -1]
    return x


def _held_swing_run(plant: Plant, th: Theory, T: float) -> BallWalkerRun:
    """A contact-swing run placed at the theory's x0 on stance leg a, the real swing leg b
    servoed (no lift) at its hip pose qpos0 from rest; its sole does not collide (at qpos0 it
    lies at the stance ankle)."""
    s = prepare_spec(plant.spec, "contact", None, th.cspec.collision.beta)
    sole = s.geom("sole_b")
    sole.contype = sole.conaffinity = 0
    model = compile_spec(s, plant.source)
    opts = BallWalkerOptions(swing="contact", step_time=T)
    run = BallWalkerRun(plant, th, opts, models=[model, model])
    run.set_stance(0)
    run.place(0, th.x0, np.array([0.0, th.p_plant.r0]), 0.0, swing_q=np.zeros(3))
    run.servo.lift = 0.0
    run.servo.plan(1, 0.0, np.zeros(3), np.zeros(3), T, np.zeros(3), np.zeros(3))
    return run


def impact_check(
    setup: Setup | None = None, approach: float = 0.3, window: int = 10
) -> dict[str, Any]:
    """One real MuJoCo impact (contact swing mode) against the collision model.

    Single support from the setup's plan x0 (the paper-literal plan, which MuJoCo carries
    through the step); the servoed 4 kg swing leg is sent to the touchdown pose that IK
    (34)-(35) gives for the predicted stance end state, with a bounded pre-impact velocity:
    ``approach`` m/s into the cylinder at the ankle, made consistent with the hip constraint
    (22a). Returns the touchdown time, the planned and measured qc-, and MuJoCo's post-impact
    state of the new stance leg beside ``solve_impact`` applied to the measured pre-impact
    state and qc-. Default setup: ``IMPACT_CHECK_SCENARIO``'s.
    """
    setup = setup or setup_for(IMPACT_CHECK_SCENARIO)
    th, opts = setup.theory, setup.options
    run = BallWalkerRun(setup.plant, th, opts)
    run.start_at(th.x0)
    mujoco.mj_step1(run.m, run.d)
    x_start = run.obs.leg_state(run.d, 0)
    sp = run.swing_plan(x_start, 0.0, x_start)  # reset off: IK touchdown pose
    x_sf = th.phi_T @ x_start
    sysm = col.system_for(th.p_nom, sp.theta_c, x_sf, th.cspec.collision)
    g = col.leg_geometry(th.p_nom, sp.theta_c)
    normal = np.array([g["sa"], g["ca"]])  # outward normal of the cylinder at the foot
    qc = col.project_qc_minus(sysm, np.concatenate([-approach * normal, np.zeros(3)]))
    q1, qd1 = run.contact.swing_joint_target(x_sf, sp.theta_c, qc)
    run.servo.plan(1, 0.0, run.leg_q(1), np.zeros(3), opts.step_time, q1, qd1)
    run.t_step_start = 0.0
    fail = run.contact.phase(0)
    if fail is not None:
        raise BallwalkError(f"impact check: {fail[1]}")
    t_touch = float(run.d.time)
    x_minus = run.obs.leg_state(run.d, 0)
    rec = run.contact.exchange(x_minus, sp, window)
    x_plus = run.obs.leg_state(run.d, 1)
    return {
        "t_touchdown": t_touch,
        "qc_minus_planned": qc,
        "qc_minus_measured": rec.qc_minus_measured,
        "x_minus": x_minus,
        "x_plus_mujoco": x_plus,
        "x_plus_collision": rec.x_plus_collision,
        "impulses_mujoco": rec.impulses,
        "impulses_model": rec.impulses_model,
        "rejoin_impulse": rec.rejoin_impulse,
    }
