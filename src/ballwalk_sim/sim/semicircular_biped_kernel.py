"""The semicircular-foot biped's physics loop, compiled (numba, no fastmath): ``advance``.

Per physics step (``BipedSim.step_physics``): ``mj_step1``; the events on that state (the
post-impact samples, the swing foot's collision switch-on rule or its touch-down, the stance
foot's slip and penetration samples); the controller (``control.semicircular_biped_law``); torque
noise; the push; ``mj_step2``; the failure checks every ``CHECK_EVERY`` steps. It returns to
Python only where Python does the work (``BipedSim._drive``): a finished impact record (the
quadratic fit), a touch-down (the crossing-instant record, the support exchange), a trace
sample, a new block of noise draws, a failure, and the end. It resumes where it left (the
``STAGE`` it stored), so a step is the same sequence of operations however often it returns.

The loop state lives in two arrays shared with ``BipedSim`` (``F_*`` floats, ``I_*`` ints);
the constants in ``par`` (``P_*``) and ``ipar`` (``Q_*``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.control.semicircular_biped_law import hip_torque

# stages of a physics step (I_STAGE): where advance resumes
S_START, S_PENDING, S_SWING, S_SLIP, S_ACT, S_ACTED, S_TRACE = range(7)
# what advance returns for
R_DONE, R_FINISH, R_TOUCH, R_SLIP_ROWS, R_NOISE, R_TRACE, R_RECORD, R_FAILED, R_EVENTS = range(9)
R_ACT = 9  # a Python controller (Q_PY_ACT) acts, then the step goes on from S_ACTED
# failure reasons (I_REASON)
NONFINITE, BADQACC, HIP_LOW, SLIPPING, STALLED = range(1, 6)
# float state
F_T0, F_TRACK, F_SLIP, F_PEN, F_T_LAST, F_T_DET, F_ERROR, F_NEXT_TRACE = range(8)
# int state
(
    I_STAGE,
    I_STANCE,
    I_SWING_ON,
    I_PENDING,
    I_K,
    I_COUNTDOWN,
    I_NSAMPLES,
    I_NOISE_POS,
    I_ROW,
    I_NSLIP,
    I_REASON,
    I_DONE_STEPS,
    I_GOT,
) = range(13)
N_FLOAT, N_INT = 8, 13
# constants
(
    P_FIT0,
    P_FIT1,
    P_PREFILTER,
    P_REACH0,
    P_REACH1,
    P_N0,
    P_N1,
    P_N2,
    P_OFFSET,
    P_SIZE0,
    P_SIZE1,
    P_SIGMA,
    P_PUSH_FORCE,
    P_HIP_MIN,
    P_SLIP_LIMIT,
    P_MAX_STEP_TIME,
) = range(16)
N_PAR = 16
(
    Q_FOOT0,
    Q_FOOT1,
    Q_FLOOR,
    Q_HIP_BODY,
    Q_ELLIPTIC,
    Q_PASSIVE,
    Q_SPEC_PASSIVE,
    Q_NOISY,
    Q_TRACE,
    Q_SLIP_EVERY,
    Q_CHECK_EVERY,
    Q_CONTYPE,
    Q_BADQACC,
    Q_PY_ACT,
) = range(14)
N_IPAR = 14

_STEP1, _STEP2 = native.mj_step1, native.mj_step2
_CON, _CSIZE = native.DATA_CONTACT, native.CONTACT_SIZE
_CDIST, _CGEOM, _CDIM = native.CONTACT_DIST, native.CONTACT_GEOM, native.CONTACT_DIM
_CEFC, _EFC_VEL, _NCON = native.CONTACT_EFC_ADDRESS, native.DATA_EFC_VEL, native.DATA_NCON


@numba.njit(cache=True)
def set_contype(contype, ipar, ist, stance, swing_on):
    """The stance foot collides with the floor; the swing foot only when ``swing_on``."""
    contype[ipar[Q_FOOT0 + stance]] = ipar[Q_CONTYPE]
    contype[ipar[Q_FOOT0 + 1 - stance]] = ipar[Q_CONTYPE] if swing_on else 0
    ist[I_SWING_ON] = 1 if swing_on else 0


@numba.njit(cache=True)
def _enable_rule(qpos, geom_xpos, par, ipar, tset, stance, t_phase):
    """The swing foot's collision switch-on rule (see the MJCF): after T_set under output
    following; for passive walking once the swing foot is ahead of the hip and above the
    floor."""
    if ipar[Q_PASSIVE] == 0:
        return t_phase >= tset
    t1 = qpos[2]
    t2 = t1 - qpos[3]
    th_st, th_sw = (t1, t2) if stance == 0 else (t2, t1)
    if t_phase < 0.05 or th_sw >= 0.0 or th_st <= 0.0:
        return False
    swing = 1 - stance
    foot = ipar[Q_FOOT0 + swing]
    return geom_xpos[foot, 2] - par[P_SIZE0 + swing] > 0.0


@numba.njit(cache=True)
def _swing_touches(d, geom_xpos, par, ipar, stance):
    """Contact row of the swing foot on the floor (-1 if none): MuJoCo's contact list, read
    only when the foot sphere is within the contact prefilter of the floor plane."""
    swing = 1 - stance
    foot = ipar[Q_FOOT0 + swing]
    height = (
        par[P_N0] * geom_xpos[foot, 0]
        + par[P_N1] * geom_xpos[foot, 1]
        + par[P_N2] * geom_xpos[foot, 2]
    ) - par[P_OFFSET]
    if height - par[P_REACH0 + swing] > par[P_PREFILTER]:
        return -1
    floor = ipar[Q_FLOOR]
    con = native.load_u64(d, _CON)
    for i in range(native.load_i32(d, _NCON)):
        c = con + np.uint64(i * _CSIZE)
        g1, g2 = native.load_i32(c, _CGEOM), native.load_i32(c, _CGEOM + 4)
        if (g1 == foot and g2 == floor) or (g2 == foot and g1 == floor):
            return i
    return -1


@numba.njit(cache=True)
def sample_stance_contact(d, fs, ist, ipar, slip_rows):
    """Stance-foot slip speed and penetration of its floor contacts (the maxima since the last
    impact). The slip speed is the tangential speed of the foot's contact point relative to
    the floor, read from MuJoCo's constraint velocities: after ``mj_step1`` ``efc_vel = J
    qvel``, and an elliptic contact's rows 1 and 2 are the contact frame's tangent directions,
    so slip = |(efc_vel[a + 1], efc_vel[a + 2])| (a: the contact's first row),
    ``events.contact_motion``'s kinematic slip to rounding (test). A contact without two
    tangent rows is left to ``events.contact_motion`` (its rows in ``slip_rows``, their count
    returned; one geom pair has at most mjMAXCONPAIR = 50 contacts, ``slip_rows`` holds 64)."""
    foot, floor = ipar[Q_FOOT0 + ist[I_STANCE]], ipar[Q_FLOOR]
    con = native.load_u64(d, _CON)
    efc_vel = native.load_u64(d, _EFC_VEL)
    n_rest = 0
    for i in range(native.load_i32(d, _NCON)):
        c = con + np.uint64(i * _CSIZE)
        g1, g2 = native.load_i32(c, _CGEOM), native.load_i32(c, _CGEOM + 4)
        if not ((g1 == foot and g2 == floor) or (g1 == floor and g2 == foot)):
            continue
        adr = native.load_i32(c, _CEFC)
        if adr >= 0 and ipar[Q_ELLIPTIC] != 0 and native.load_i32(c, _CDIM) >= 3:
            v1 = native.load_f64(efc_vel, 8 * (adr + 1))
            v2 = native.load_f64(efc_vel, 8 * (adr + 2))
            slip, pen = math.sqrt(v1 * v1 + v2 * v2), -native.load_f64(c, _CDIST)
            if slip > fs[F_SLIP]:  # max(a, b) as Python's: b only when greater
                fs[F_SLIP] = slip
            if pen > fs[F_PEN]:
                fs[F_PEN] = pen
        else:
            slip_rows[n_rest] = i
            n_rest += 1
    return n_rest


@numba.njit(cache=True)
def failure(qpos, qvel, time, warning_number, fs, par, ipar):
    """The walk's failure checks on the current state: 0 (none) or the reason."""
    for j in range(qpos.shape[0]):
        if not np.isfinite(qpos[j]):
            return NONFINITE
    for j in range(qvel.shape[0]):
        if not np.isfinite(qvel[j]):
            return NONFINITE
    if warning_number[ipar[Q_BADQACC]] > 0:
        return BADQACC
    if qpos[1] < par[P_HIP_MIN]:
        return HIP_LOW
    if fs[F_SLIP] > par[P_SLIP_LIMIT]:
        return SLIPPING
    if time[0] - fs[F_T_LAST] > par[P_MAX_STEP_TIME]:
        return STALLED
    return 0


@numba.njit(cache=True)
def advance(
    m, d, nm, nd, time, ntime, own, nom, contype, ncontype, xfrc, geom_xpos, warning_number,
    fs, ist, par, ipar, law, noise, samples, slip_rows, n_max, check, events_only,
):  # fmt: skip
    """Step from stage ``ist[I_STAGE]`` on until Python has work (see the module doc); returns
    what for (``R_*``). ``n_max``: steps to finish in this drive (``I_DONE_STEPS`` counts
    them); ``check``: the failure checks every ``Q_CHECK_EVERY`` steps; ``events_only``: stop
    after the events (a caller that steps the physics itself)."""
    qpos, qvel, _, ctrl = own
    while True:
        stage = ist[I_STAGE]
        if stage == S_START:
            if ipar[Q_NOISY] != 0 and ist[I_NOISE_POS] == noise.shape[0]:
                return R_NOISE
            _STEP1(m, d)
            ist[I_GOT] = 0
            stage = S_PENDING
        stance = ist[I_STANCE]
        if stage == S_PENDING:
            stage = S_SWING
            if ist[I_PENDING] != 0:
                t = time[0]
                if t >= fs[F_T_DET] + par[P_FIT0]:
                    w1 = qvel[2]
                    w2 = w1 - qvel[3]
                    j = ist[I_NSAMPLES]
                    samples[j, 0] = t - fs[F_T_DET]
                    samples[j, 1] = w1 if stance == 0 else w2
                    samples[j, 2] = w2 if stance == 0 else w1
                    ist[I_NSAMPLES] = j + 1
                if t >= fs[F_T_DET] + par[P_FIT1]:
                    ist[I_STAGE] = stage
                    return R_FINISH
        if stage == S_SWING:
            stage = S_SLIP
            if ist[I_SWING_ON] == 0:
                if ist[I_PENDING] == 0 and _enable_rule(
                    qpos, geom_xpos, par, ipar, law[1], stance, time[0] - fs[F_T0]
                ):
                    set_contype(contype, ipar, ist, stance, True)
            else:
                row = _swing_touches(d, geom_xpos, par, ipar, stance)
                if row >= 0:
                    ist[I_ROW] = row
                    ist[I_STAGE] = stage
                    return R_TOUCH
        if stage == S_SLIP:
            stage = S_ACT
            if ist[I_K] % ipar[Q_SLIP_EVERY] == 0 and ist[I_PENDING] == 0:
                n_rest = sample_stance_contact(d, fs, ist, ipar, slip_rows)
                if n_rest > 0:
                    ist[I_NSLIP] = n_rest
                    ist[I_STAGE] = stage
                    return R_SLIP_ROWS
            if events_only:
                ist[I_STAGE] = S_START
                return R_EVENTS
        countdown = ist[I_COUNTDOWN]
        if stage == S_ACT:
            stage = S_ACTED
            if ipar[Q_PY_ACT] != 0:
                ist[I_STAGE] = stage
                return R_ACT
            if ipar[Q_SPEC_PASSIVE] != 0:
                ctrl[0] = 0.0
            else:
                _, e = hip_torque(
                    m, d, nm, nd, time, fs[F_T0], stance, law, own, nom, contype, ncontype,
                    ntime,
                )  # fmt: skip
                fs[F_ERROR] = e
        if stage == S_ACTED:
            stage = S_TRACE
            err = abs(fs[F_ERROR])
            if err > fs[F_TRACK]:
                fs[F_TRACK] = err
            if ipar[Q_NOISY] != 0:
                ctrl[0] += par[P_SIGMA] * noise[ist[I_NOISE_POS]]
                ist[I_NOISE_POS] += 1
            if countdown == 0:
                xfrc[ipar[Q_HIP_BODY], 0] = par[P_PUSH_FORCE]
            _STEP2(m, d)
            if countdown >= 0:
                if countdown == 0:
                    xfrc[ipar[Q_HIP_BODY], :] = 0.0
                ist[I_COUNTDOWN] = countdown - 1
            if ipar[Q_TRACE] != 0 and time[0] + 1e-12 >= fs[F_NEXT_TRACE]:
                ist[I_STAGE] = stage
                return R_TRACE
        # S_TRACE: the end of the step
        ist[I_K] += 1
        ist[I_DONE_STEPS] += 1
        ist[I_STAGE] = S_START
        if ist[I_GOT] != 0:
            return R_RECORD
        if check and ist[I_K] % ipar[Q_CHECK_EVERY] == 0:
            reason = failure(qpos, qvel, time, warning_number, fs, par, ipar)
            if reason != 0:
                ist[I_REASON] = reason
                return R_FAILED
        if ist[I_DONE_STEPS] >= n_max:
            return R_DONE
