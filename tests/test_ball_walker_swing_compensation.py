"""The contact swing's real swing foot on the stance chain (control.ball_walker_swing_reaction,
analysis.ball_walker_swing_reaction): its reaction predicted on the nominal model along the
servo's path against MuJoCo's own (cfrc_int), the stance feed-forward ``actuated`` cancelling
it on the actuated coordinates, the option's default bit for bit the paper's law, and the
measured finding: the speed is lost through the unactuated coordinates."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_impact import IMPACT_SCENARIO
from ballwalk_sim.analysis.ball_walker_swing_reaction import (
    SwingReactionProbe,
    held_wrench_on_lump,
    hip_wrench_on_lump,
)
from ballwalk_sim.analysis.ball_walker_validation import CASES, OperatingPoint, point_scenario
from ballwalk_sim.control.ball_walker_swing_reaction import SAMPLES
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim import ball_walker_contact_loop as cloop
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_setup import mujoco_rollout, setup_for
from ballwalk_sim.theory.ball_walker.params import swing_leg_inertia

RESIDUAL_TOL = 0.1  # |Q + u_ff| rms over |Q| rms on theta2 and l after the lift-off (5.0, 1.6 %)


def _with(scenario, steps: int | None = None, **options):
    steps = scenario.steps if steps is None else steps
    return dataclasses.replace(scenario, steps=steps, options={**scenario.options, **options})


def test_bad_swing_compensation_is_a_one_line_error():
    for opts, words in (
        ({"swing": "contact", "swing_compensation": "full"}, "--swing-compensation must be"),
        ({"swing": "kinematic", "swing_compensation": "actuated"}, "needs --swing contact"),
        (
            {"swing": "contact", "swing_compensation": "actuated", "swing_mass": "lumped"},
            "choose one",
        ),
    ):
        with pytest.raises(BallwalkError, match=words):
            BallWalkerOptions.from_scenario(_with(IMPACT_SCENARIO, **opts))


def test_none_is_the_paper_law_bit_for_bit_and_labelled():
    a = mujoco_rollout(setup_for(IMPACT_SCENARIO))
    b = mujoco_rollout(setup_for(_with(IMPACT_SCENARIO, swing_compensation="none")))
    assert a.summary["swing_compensation"] == b.summary["swing_compensation"] == "none"
    assert a.status == b.status and len(a.steps) == len(b.steps) == 1
    assert np.array_equal(a.steps[0].x_minus, b.steps[0].x_minus)
    assert np.array_equal(a.steps[0].x_plus, b.steps[0].x_plus)


def test_feedforward_cancels_the_measured_reaction_on_the_actuated_coordinates():
    """One single support with ``actuated``: MuJoCo's measured swing reaction on theta2 and l
    plus the stance feed-forward (the nominal prediction along the servo's path) is within
    RESIDUAL_TOL of the reaction (rms), from a quarter of the step to its end. Before that the
    real old stance foot is still on the cylinder for ~50 ms (the measured reaction is its
    static weight, m1 g on l) and leaves it with a spike the prediction does not have."""
    s = setup_for(_with(IMPACT_SCENARIO, swing_compensation="actuated"))
    run = BallWalkerRun(s.plant, s.theory, s.options)
    with SwingReactionProbe(run) as probe:
        x = run.begin()
        run.start_step(0, x)
        run.contact.plan_swing(x)
        ff, t0 = run.contact.ff.copy(), run.servo.t0
        assert run.contact.phase(0) is None
    T = run.opts.step_time
    t, Q = np.array(probe.times), np.array(probe.Q)
    u = np.array([cloop.feedforward(ff, t0, T / (SAMPLES - 1), tk) for tk in t])
    late = (t - t0 > 0.25 * T) & (t - t0 < 0.95 * T)
    assert late.sum() > 1000
    q = Q[late][:, 2:4]
    rel = np.sqrt(np.mean((q + u[late]) ** 2, axis=0)) / np.sqrt(np.mean(q**2, axis=0))
    assert np.all(rel < RESIDUAL_TOL), rel
    mg = run.th.p_nom.m1 * run.th.p_nom.g  # the lift-off: the foot's weight only, on l
    early = t - t0 < 0.03
    assert abs(np.median(Q[early][:, 3]) + mg) < 0.05 * mg


@pytest.mark.slow
def test_the_speed_is_lost_through_the_unactuated_coordinates():
    """Long-sole, 0.05 rad/s, T 0.6 s, rigid-lump, reset on, 8 steps (measured at 20 steps:
    0.095 / 0.118 / 0.997 of the plan): cancelling the swing foot's whole reaction on the lump
    (a diagnostic xfrc_applied, not realizable) restores the plan's speed; the paper's law and
    the realizable feed-forward on the actuated coordinates do not."""
    sc = point_scenario(OperatingPoint("long-sole", 0.05, 0.6, 30), CASES[0], True, 8)
    sc = _with(sc, impact_model="rigid-lump")
    ratio = {}
    for mode, cancel in (("none", "none"), ("actuated", "none"), ("none", "reaction")):
        s = setup_for(_with(sc, swing_compensation=mode))
        run = BallWalkerRun(s.plant, s.theory, s.options)
        with SwingReactionProbe(run, cancel):
            r = run.run()
        assert r.status == "ok" and len(r.steps) == 8, r.message
        ratio[mode, cancel] = r.summary["mean_speed"] / 0.05
    assert ratio["none", "reaction"] > 0.97, ratio
    assert ratio["none", "none"] < 0.3 and ratio["actuated", "none"] < 0.3, ratio


def test_held_foot_wrench_is_mujocos_reaction_of_a_foot_frozen_at_the_lumped_pose():
    """``held_wrench_on_lump`` (the lumped model's swing leg: closed-form rigid-body kinematics
    of the torso's planar joints) equals MuJoCo's RNE demand of the swing foot (cfrc_int,
    ``hip_wrench_on_lump``) when the foot's joints sit at qpos0 with zero rate and acceleration,
    for random torso pitch, rates and accelerations; and the residual cancel needs the lumped
    swing leg."""
    s = setup_for(IMPACT_SCENARIO)
    m = s.plant.model
    d = mujoco.MjData(m)
    _, _, dist = swing_leg_inertia(m)
    torso, foot = m.body("torso").id, m.body("foot_b").id
    frozen = [m.joint(j).dofadr[0] for j in ("hip_b", "leg_b", "ankle_b")]
    rng = np.random.default_rng(7)
    for _ in range(5):
        d.qpos[:] = m.qpos0
        d.qpos[m.joint("torso_pitch").qposadr[0]] = rng.uniform(-0.5, 0.5)
        d.qvel[:], d.qacc[:] = rng.normal(size=m.nv), 5.0 * rng.normal(size=m.nv)
        d.qvel[frozen] = d.qacc[frozen] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        F, tau = hip_wrench_on_lump(m, d, torso, foot)
        Fh, tauh = held_wrench_on_lump(m, d, torso, foot, dist)
        assert np.allclose(F, Fh, rtol=1e-10, atol=1e-9) and abs(tau - tauh) < 1e-9
    with pytest.raises(ValueError, match="--swing-mass lumped"):
        SwingReactionProbe(BallWalkerRun(s.plant, s.theory, s.options), "residual")


@pytest.mark.slow
def test_cancelling_what_the_lumped_model_lacks_fixes_the_swing_not_the_walk():
    """Long-sole, 0.1 rad/s, T 0.4 s, paper map, ``--swing-mass lumped``, reset on, 8 steps
    (20 steps: speed / plan 0.809 -> 0.930, post-impact max 1.97 -> 1.46; 100 steps 0.805 ->
    1.42, drifting): cancelling only the part of the swing reaction the lumped model lacks (a
    diagnostic for a swing-path-aware model) brings the pre-impact rates theta1dot, theta2dot
    onto the model's step prediction (median miss 0.32, 0.23 -> 0.025, 0.005 rad/s), but the
    post-impact error stays far above the issue's 0.1 (1.97 -> 1.46: the paper collision map's
    miss of MuJoCo's impact and the bounded reset)."""
    sc = point_scenario(OperatingPoint("long-sole", 0.1, 0.4, 30), CASES[0], True, 8)
    sc = _with(sc, impact_model="paper", swing_mass="lumped")
    miss, post = {}, {}
    for cancel in ("none", "residual"):
        s = setup_for(sc)
        run = BallWalkerRun(s.plant, s.theory, s.options)
        with SwingReactionProbe(run, cancel):
            r = run.run()
        assert r.status == "ok" and len(r.steps) == 8, r.message
        err = [np.abs(st.x_minus - run.th.end_state(st.x0))[5:7] for st in r.steps]
        miss[cancel] = np.median(err, axis=0)
        post[cancel] = r.summary["post_impact_error_max"]
    assert np.all(miss["residual"] < 0.2 * miss["none"]), miss
    assert post["residual"] > 0.5, post
