"""The compiled contact-swing single support (sim/ball_walker_contact_loop.py) against the
per-period / per-step Python loop it replaced (here, ``_python_phase``, on the same compiled
observer, checks and servo): the same physics bit for bit, monitor, noise stream and trace
included; a fall in the same physics step with the same words; and the compiled swing servo
against its Python formula."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from ballwalk_sim.analysis.ball_walker_impact import IMPACT_SCENARIO
from ballwalk_sim.control.ball_walker import SwingServo
from ballwalk_sim.numerics import quintic_derivatives
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_contact import FINE_WINDOW
from ballwalk_sim.sim.ball_walker_monitor import MONITOR_EVERY, check_state
from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.sim.result import FALL
from ballwalk_sim.sim.scenario import Push


def _python_phase(run: BallWalkerRun, step: int):
    """``ContactSwing.phase`` as the Python loop it was (main e0ad061)."""
    sw = run.contact
    m, d = run.m, run.d
    T = run.opts.step_time
    run.monitor.start(float(d.time))
    k = 0
    fine_from = run.t_step_start + T - FINE_WINDOW
    earliest = run.t_step_start + 0.5 * T
    while d.time < fine_from:
        fail = run.control_period(step, k, 0.0)
        k += 1
        if fail is not None:
            return fail
    n = 0
    nsub = run.nsub
    while True:
        if d.time > run.t_step_start + 1.5 * T:
            return FALL, f"swing foot did not touch down by t = {d.time:.3f} s"
        if n % (nsub * MONITOR_EVERY) == nsub * MONITOR_EVERY - 1:
            msg = run.monitor.sample_contacts(m, d, run.stance)
            if msg is not None:
                return FALL, msg
        mujoco.mj_step1(m, d)
        if d.time >= earliest and sw.touchdown():
            sw.locate_touchdown()
            return None
        if n % nsub == 0:
            x = run.obs.leg_state(d, run.stance)
            u = run.lqr.command(x, run.noise())
            msg = run.monitor.sample(m, d, run.stance, x, float(u[0]), run.period)
            if msg is not None:
                return FALL, msg
            p = run.th.p_plant
            fail = check_state(d, run.lay, x, p.r0, p.L0, (n // nsub) % MONITOR_EVERY == 0)
            if fail is not None:
                if run.monitor.off_sole_since is not None:
                    return FALL, f"contact point off the sole, then {fail[1]}"
                return fail
            run.lqr.apply(d, run.stance, u)
        run.servo.apply(d, float(d.time))
        mujoco.mj_step2(m, d)
        if run.recorder is not None:
            run.recorder.maybe_record(float(d.time), d.qpos[: run.nq_trace], step)
        n += 1


def _runs(**changes) -> tuple[BallWalkerRun, BallWalkerRun]:
    su = setup_for(dataclasses.replace(IMPACT_SCENARIO, **changes))
    return tuple(
        BallWalkerRun(su.plant, su.theory, su.options, record_trace=True) for _ in range(2)
    )


def _same_state(a: BallWalkerRun, b: BallWalkerRun) -> None:
    assert a.d.time == b.d.time
    assert np.array_equal(a.d.qpos, b.d.qpos) and np.array_equal(a.d.qvel, b.d.qvel)
    assert np.array_equal(a.d.ctrl, b.d.ctrl)
    assert np.array_equal(a.monitor.state, b.monitor.state, equal_nan=True)
    assert a.rng.bit_generator.state == b.rng.bit_generator.state
    ta, tb = a.recorder.trace(), b.recorder.trace()
    assert np.array_equal(ta.time, tb.time) and np.array_equal(ta.qpos, tb.qpos)
    assert np.array_equal(ta.step_index, tb.step_index)


@pytest.mark.parametrize("block", [None, 7])
def test_compiled_contact_phase_equals_the_python_loop(block):
    """Two steps with ankle noise and a push: touchdown, exchange and reset between them; the
    loop's buffers a whole step long, or 7 long (it returns and resumes ~200 times a step,
    its noise block drawn ahead and the generator settled each time)."""
    a, b = _runs(steps=2, seed=1, noise_sigma=0.3, push=Push(0, 0.5))
    a.contact.block = block
    xa, xb = a.begin(), b.begin()
    assert np.array_equal(xa, xb)
    for i in range(2):
        sa, sb = a.start_step(i, xa), b.start_step(i, xb)
        pa, pb = a.contact.plan_swing(xa), b.contact.plan_swing(xb)
        assert pa.error is None and pb.error is None
        assert a.contact.phase(i) is None and _python_phase(b, i) is None
        _same_state(a, b)
        # the touchdown in the fine window, after half the step
        assert a.t_step_start + 0.5 * a.opts.step_time <= a.d.time
        assert a.monitor.samples > 0.9 * a.n_ctrl and a.monitor.use_floor > 0.0
        ra, ea = a.finish_step(sa, pa)
        rb, eb = b.finish_step(sb, pb)
        assert ea is None and eb is None
        xa, xb = ra.x_plus, rb.x_plus
        assert np.array_equal(xa, xb)
        assert np.array_equal(ra.impact.impulses["F1"], rb.impact.impulses["F1"])
    assert len(a.recorder.trace().time) > 50  # 60 fps over two steps of T = 0.5 s


@pytest.mark.parametrize(
    ("push", "when"),
    [(Push(0, 7.3), "fine"), (Push(0, 9.0), "coarse")],
)
def test_a_fall_is_caught_in_the_same_physics_step_with_the_same_words(push, when):
    """A push that rolls the contact point off the heel: in the fine window (7.3 N s:
    measured at t = 0.494 s) and in the coarse phase (9 N s: t = 0.381 s)."""
    a, b = _runs(steps=1, seed=3, push=push)
    xa, xb = a.begin(), b.begin()
    a.start_step(0, xa)
    b.start_step(0, xb)
    a.contact.plan_swing(xa)
    b.contact.plan_swing(xb)
    fa, fb = a.contact.phase(0), _python_phase(b, 0)
    assert fa is not None and fa == fb and fa[0] == FALL
    assert "off the sole" in fa[1]
    _same_state(a, b)
    fine_from = a.t_step_start + a.opts.step_time - FINE_WINDOW
    assert (a.d.time >= fine_from) == (when == "fine")


def _python_reference(servo: SwingServo, t: float):
    """``SwingServo.reference`` as the Python code it was (main e0ad061)."""
    D = servo.t1 - servo.t0
    s = min(max((t - servo.t0) / D, 0.0), 1.0)
    q, qd, qdd = (np.array(v) for v in zip(*(quintic_derivatives(c, s) for c in servo.coef)))
    qd /= D
    qdd /= D * D
    sign = servo.lay.legs[servo.leg].leg_sign
    bump = 16.0 * s * s * (1 - s) ** 2
    dbump = 32.0 * s * (1 - s) * (1 - 2 * s) / D
    ddbump = 32.0 * (1 - 6 * s + 6 * s * s) / (D * D)
    q[1] -= sign * servo.lift * bump
    qd[1] -= sign * servo.lift * dbump
    qdd[1] -= sign * servo.lift * ddbump
    return q, qd, qdd


def test_the_compiled_servo_reference_is_the_python_formula():
    """Bit for bit over random plans and times (the lift's (1 - s)^2 is libm's pow, as
    Python's float power, not s * s)."""
    run = _runs(steps=1)[0]
    servo, rng = run.servo, np.random.default_rng(4)
    for _ in range(200):
        t0 = rng.uniform(0.0, 50.0)
        q0, qd0, q1, qd1 = rng.standard_normal((4, 3))
        servo.plan(int(rng.integers(2)), t0, q0, qd0, t0 + rng.uniform(0.2, 0.8), q1, qd1)
        for t in rng.uniform(t0 - 0.1, servo.t1 + 0.1, 50):
            got, want = servo.reference(t), _python_reference(servo, t)
            for g, w in zip(got, want):
                assert np.array_equal(g, w)
