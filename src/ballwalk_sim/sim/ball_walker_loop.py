"""The ball walker's kinematic-swing single support as one compiled (numba) loop.

Per control period, in ``BallWalkerRun.control_period``'s order: the contact sample every
``MONITOR_EVERY`` periods (before ``mj_step1``), ``mj_step1``, the observer
(``control.ball_walker.leg_state``), the LQR law u = -K x plus the period's ankle noise
(eq. (3); ``np.dot``: the BLAS call NumPy's ``K @ x`` makes), the monitor's sample and the
divergence / fall checks (``sim.ball_walker_monitor``), the ctrl writes (``StanceLQR.apply``),
the swing leg's equality targets every ``MONITOR_EVERY`` periods (``swing_q``), the push,
``mj_step2`` and the period's other physics steps. It returns to Python at the step's end or
at a failure (its code; ``BallWalkerRun.stance_phase`` words it).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.control.ball_walker import leg_state
from ballwalk_sim.sim.ball_walker_monitor import (
    MONITOR_EVERY,
    OFF_SOLE,
    OK_CODE,
    sample_contacts,
    sample_period,
    state_code,
)

SWING_LIFT = 0.05  # m the kinematic swing leg's slide shortens mid-swing

# ``stance``'s integer and float parameters (indices into ``ints`` / ``floats``)
CYL, TORSO, FOOT, SOLE, CYL_GEOM, FLOOR, IA, IL, NSUB, N_CTRL, KICK, RECORD = range(12)
R0, L0_, L_HEEL, L_TOE, M2G, SA, SL, PERIOD, PUSH, LEG_SIGN = range(10)


@numba.njit(cache=True)
def swing_q(tau, q_from, q_to, leg_sign, q):
    """The kinematic swing leg's joint targets q (hip, slide, ankle; rad, m, rad) at step
    fraction tau: blended from lift-off ``q_from`` to touchdown ``q_to`` along
    s = (1 - cos(pi tau)) / 2, the slide shortened by SWING_LIFT sin(pi tau)."""
    c = math.pi * min(max(tau, 0.0), 1.0)
    s = 0.5 - 0.5 * math.cos(c)
    lift = math.sin(c)
    for j in range(3):
        q[j] = (1.0 - s) * q_from[j] + s * q_to[j]
    q[1] -= SWING_LIFT * lift * leg_sign


@numba.njit(cache=True)
def stance(
    m,
    d,
    ints,
    floats,
    views,
    eq_data,
    eqs,
    K,
    noise,
    q_from,
    q_to,
    mon,
    uses,
    rec_t,
    rec_q,
    ctrl_max,
    out,
):
    """One single support of ``ints[N_CTRL]`` control periods of ``ints[NSUB]`` physics
    steps on the model / data at addresses m, d.

    views: the data's (xpos, xipos, xmat, qpos, qvel, ctrl, xfrc_applied, warning.number);
    eq_data, eqs: the model's equality data and the swing leg's three target equalities;
    noise: each period's ankle-torque noise (N m); mon, uses: the monitor's state and the
    contact samples' pair sums; rec_t, rec_q: each period's end time and qpos when
    ints[RECORD]; ctrl_max: the largest |ctrl| per actuator so far (raised in place).
    out: [failing period, check value, contact samples, periods done].
    Returns the failure code (OK_CODE: the step's periods completed; then mj_step1)."""
    xpos, xipos, xmat, qpos, qvel, ctrl, xfrc, warning = views
    cyl, torso, foot = ints[CYL], ints[TORSO], ints[FOOT]
    nsub, n_ctrl = ints[NSUB], ints[N_CTRL]
    r0, L0 = floats[R0], floats[L0_]
    period = floats[PERIOD]
    v, f, x, q = np.zeros(6), np.zeros(6), np.zeros(8), np.zeros(3)
    n_use = 0
    for k in range(n_ctrl):
        out[0] = k
        if k % MONITOR_EVERY == MONITOR_EVERY - 1:
            code = sample_contacts(
                m,
                d,
                xpos,
                xmat,
                foot,
                ints[SOLE],
                ints[CYL_GEOM],
                ints[FLOOR],
                f,
                mon,
                uses[n_use],
            )
            n_use += 1
            out[2] = n_use
            if code != OK_CODE:
                return code
        native.mj_step1(m, d)
        leg_state(m, d, xpos, xipos, xmat, cyl, torso, foot, r0, L0, v, x)
        u = np.dot(K, x)
        u0 = -u[0] + noise[k]
        u1 = -u[1]
        t = native.load_f64(d, native.DATA_TIME)
        code, s = sample_period(mon, x[1], u0, period, t, r0, floats[L_HEEL], floats[L_TOE])
        if code != OK_CODE:
            out[1] = s
            return OFF_SOLE
        code, h = state_code(
            x, qpos, qvel, warning, xipos, xpos, torso, cyl, r0, L0, k % MONITOR_EVERY == 0
        )
        if code != OK_CODE:
            out[1] = h
            return code
        ctrl[ints[IA]] = u0 * floats[SA]
        ctrl[ints[IL]] = (floats[M2G] + u1) * floats[SL]
        for j in range(ctrl.shape[0]):
            if abs(ctrl[j]) > ctrl_max[j]:
                ctrl_max[j] = abs(ctrl[j])
        if k % MONITOR_EVERY == 0:  # the massless leg's path is cosmetic: 200 Hz is plenty
            swing_q((k + 1) / n_ctrl, q_from, q_to, floats[LEG_SIGN], q)
            for j in range(3):
                eq_data[eqs[j], 0] = q[j]
        kick = ints[KICK] != 0 and k == 0
        if kick:
            xfrc[torso, 0] = floats[PUSH]
        native.mj_step2(m, d)
        if kick:
            xfrc[torso, 0] = 0.0
        for _ in range(nsub - 1):
            native.mj_step(m, d)
        if ints[RECORD] != 0:
            rec_t[k] = native.load_f64(d, native.DATA_TIME)
            rec_q[k, :] = qpos
        out[3] = k + 1
    native.mj_step1(m, d)  # fresh kinematics of the end-of-step state
    return OK_CODE
