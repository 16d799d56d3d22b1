"""The ball walker's contact-swing single support as one compiled (numba) loop.

``ContactSwing.phase``'s steps in its order, on the compiled pieces the Python API shares
(observer ``control.ball_walker.leg_state``, the monitor's checks ``sim.ball_walker_monitor``,
the swing servo ``control.ball_walker.servo_command``):

coarse, one control period per pass until ``FINE_WINDOW`` before T
    ``BallWalkerRun.control_period``: the contact sample every ``MONITOR_EVERY`` periods
    (before ``mj_step1``), ``mj_step1``, the observer, u = -K x plus the period's ankle noise
    (eq. (3); ``np.dot``: NumPy's ``K @ x``), the monitor's sample and the divergence / fall
    checks, the stance ctrl, the servo, the push, ``mj_step2`` and the period's other steps;
fine, one physics step per pass (control still held over the period)
    the contact sample every ``MONITOR_EVERY`` periods' worth of steps, ``mj_step1``, the
    touchdown test (the swing sole on the cylinder from half the step on), each period's
    first step the observer / law / checks / stance ctrl, the servo, ``mj_step2``.

It returns to Python at the touchdown (``TOUCHDOWN``: ``locate_touchdown``, the exchange),
at a failure (the monitor's codes, ``SWING_LATE``), or when a buffer (noise, contact samples,
trace rows) is full (``BUFFERS``: Python empties them and calls again; ``pos`` carries where
the loop is). Python draws the noise in blocks and settles the generator to the values used,
so the stream is the per-period Python loop's.
"""

from __future__ import annotations

import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.control.ball_walker import leg_state, servo_command
from ballwalk_sim.sim.ball_walker_monitor import (
    MONITOR_EVERY,
    OFF_SOLE,
    OK_CODE,
    sample_contacts,
    sample_period,
    state_code,
)

# return codes besides the monitor's failure codes (0 .. 6)
TOUCHDOWN, SWING_LATE, BUFFERS = 20, 21, 22

# ``single_support``'s integer and float parameters (indices into ``ints`` / ``floats``)
CYL, TORSO, FOOT, SOLE, CYL_GEOM, FLOOR, IA, IL, NSUB, KICK, RECORD, SWING_SOLE, FF_ON = range(13)
R0, L0_, L_HEEL, L_TOE, M2G, SA, SL, PERIOD, PUSH, FINE_FROM, EARLIEST, LATEST = range(12)
FF_T0, FF_DT = 12, 13  # the feed-forward table's first sample time and spacing (s)
# ``pos``: where the loop is (phase 0 coarse / 1 fine, period k, fine step n) and how much of
# each buffer it has filled (noise values used, contact samples, trace rows)
PHASE, K_AT, N_AT, NOISE_AT, USE_AT, REC_AT = range(6)


@numba.njit(cache=True)
def swing_touches(d, sole, cyl):
    """True when the contact list holds a pair of the swing sole and the cylinder geom."""
    ncon = native.load_i32(d, native.DATA_NCON)
    base = native.load_u64(d, native.DATA_CONTACT)
    for i in range(ncon):
        c = base + i * native.CONTACT_SIZE
        g1 = native.load_i32(c, native.CONTACT_GEOM)
        g2 = native.load_i32(c, native.CONTACT_GEOM + 4)
        if (g1 == sole and g2 == cyl) or (g2 == sole and g1 == cyl):
            return True
    return False


@numba.njit(cache=True)
def _full(pos, noise, uses, rec_t, record):
    """No room for one more pass's noise value, contact sample or trace row."""
    return (
        pos[NOISE_AT] >= noise.shape[0]
        or pos[USE_AT] >= uses.shape[0]
        or (record and pos[REC_AT] >= rec_t.shape[0])
    )


@numba.njit(cache=True)
def _contacts(m, d, views, ints, f, mon, uses, pos):
    """The monitor's contact sample into the next row of ``uses``; returns its code."""
    xpos, xmat = views[0], views[2]
    code = sample_contacts(
        m,
        d,
        xpos,
        xmat,
        ints[FOOT],
        ints[SOLE],
        ints[CYL_GEOM],
        ints[FLOOR],
        f,
        mon,
        uses[pos[USE_AT]],
    )
    pos[USE_AT] += 1
    return code


@numba.njit(cache=True)
def feedforward(ff, t0, dt, t):
    """The stance feed-forward table ff (n, 2) (samples t0 + k dt) at time t: linear between
    samples, held outside them."""
    z = (t - t0) / dt
    n = ff.shape[0]
    if z <= 0.0:
        return ff[0, 0], ff[0, 1]
    if z >= n - 1:
        return ff[n - 1, 0], ff[n - 1, 1]
    k = int(z)
    a = z - k
    return ff[k, 0] + a * (ff[k + 1, 0] - ff[k, 0]), ff[k, 1] + a * (ff[k + 1, 1] - ff[k, 1])


@numba.njit(cache=True)
def _stance_law(m, d, views, ints, floats, K, noise, ff, mon, pos, full, v, x, out):
    """Observer, u = -K x + noise (+ the swing compensation's feed-forward when ints[FF_ON]),
    the monitor's sample and checks, the stance ctrl; returns the failure code (its value in
    out[0]) or OK_CODE."""
    xpos, xipos, xmat, qpos, qvel, ctrl, _, warning, _ = views
    cyl, torso = ints[CYL], ints[TORSO]
    r0, L0 = floats[R0], floats[L0_]
    leg_state(m, d, xpos, xipos, xmat, cyl, torso, ints[FOOT], r0, L0, v, x)
    u = np.dot(K, x)
    u0 = -u[0] + noise[pos[NOISE_AT]]
    pos[NOISE_AT] += 1
    u1 = -u[1]
    t = native.load_f64(d, native.DATA_TIME)
    if ints[FF_ON] != 0:
        f0, f1 = feedforward(ff, floats[FF_T0], floats[FF_DT], t)
        u0 += f0
        u1 += f1
    code, s = sample_period(mon, x[1], u0, floats[PERIOD], t, r0, floats[L_HEEL], floats[L_TOE])
    if code != OK_CODE:
        out[0] = s
        return OFF_SOLE
    code, h = state_code(x, qpos, qvel, warning, xipos, xpos, torso, cyl, r0, L0, full)
    if code != OK_CODE:
        out[0] = h
        return code
    ctrl[ints[IA]] = u0 * floats[SA]
    ctrl[ints[IL]] = (floats[M2G] + u1) * floats[SL]
    return OK_CODE


@numba.njit(cache=True)
def _record(d, qpos, rec_t, rec_q, pos):
    rec_t[pos[REC_AT]] = native.load_f64(d, native.DATA_TIME)
    rec_q[pos[REC_AT], :] = qpos
    pos[REC_AT] += 1


@numba.njit(cache=True)
def single_support(
    m,
    d,
    ints,
    floats,
    views,
    K,
    noise,
    ff,
    servo,
    mon,
    uses,
    rec_t,
    rec_q,
    pos,
    out,
):
    """The contact swing's single support on the model / data at addresses m, d, from where
    ``pos`` says, until the touchdown, a failure or a full buffer (the return code).

    views: the data's (xpos, xipos, xmat, qpos, qvel, ctrl, xfrc_applied, warning.number,
    qfrc_bias); servo: the swing servo's (coef, spec, gains, ids) (``SwingServo``); noise:
    the block of per-period ankle-torque noise (N m); ff: the swing compensation's stance
    feed-forward table [tau2, f] (N m, N; used when ints[FF_ON]); mon, uses: the monitor's
    state and the contact samples' pair sums; rec_t, rec_q: trace rows (time, qpos) when
    ints[RECORD];
    out: [the failing check's value]."""
    qpos, qvel, ctrl, xfrc, qfrc_bias = views[3], views[4], views[5], views[6], views[8]
    coef, spec, gains, ids = servo
    nsub = ints[NSUB]
    every = nsub * MONITOR_EVERY
    record = ints[RECORD] != 0
    v, f, x, ref = np.zeros(6), np.zeros(6), np.zeros(8), np.zeros((3, 3))
    while True:
        t = native.load_f64(d, native.DATA_TIME)
        if pos[PHASE] == 0 and t >= floats[FINE_FROM]:
            pos[PHASE] = 1
        if pos[PHASE] == 1 and t > floats[LATEST]:
            return SWING_LATE
        if _full(pos, noise, uses, rec_t, record):
            return BUFFERS
        coarse = pos[PHASE] == 0
        if coarse:  # one control period
            k = pos[K_AT]
            sample, law, full = k % MONITOR_EVERY == MONITOR_EVERY - 1, True, k % MONITOR_EVERY == 0
        else:  # one physics step
            n = pos[N_AT]
            sample, law = n % every == every - 1, n % nsub == 0
            full = (n // nsub) % MONITOR_EVERY == 0
        if sample:
            code = _contacts(m, d, views, ints, f, mon, uses, pos)
            if code != OK_CODE:
                return code
        native.mj_step1(m, d)  # (the time stays t)
        if not coarse and t >= floats[EARLIEST]:
            if swing_touches(d, ints[SWING_SOLE], ints[CYL_GEOM]):
                return TOUCHDOWN
        if law:
            code = _stance_law(m, d, views, ints, floats, K, noise, ff, mon, pos, full, v, x, out)
            if code != OK_CODE:
                return code
        servo_command(coef, spec, gains, ids, qpos, qvel, qfrc_bias, ctrl, t, ref)
        kick = coarse and ints[KICK] != 0 and pos[K_AT] == 0
        if kick:
            xfrc[ints[TORSO], 0] = floats[PUSH]
        native.mj_step2(m, d)
        if kick:
            xfrc[ints[TORSO], 0] = 0.0
        if coarse:
            for _ in range(nsub - 1):
                native.mj_step(m, d)
        if record:
            _record(d, qpos, rec_t, rec_q, pos)
        pos[K_AT if coarse else N_AT] += 1
