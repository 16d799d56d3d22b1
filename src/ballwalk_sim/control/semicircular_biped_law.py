"""The output-following law (41) of the semicircular-foot biped, compiled (numba, no fastmath).

One implementation for every caller: the simulation loop's compiled kernel
(``sim.semicircular_biped_kernel``) and ``BipedOutputFollowing.act`` (policies, tests) call
``hip_torque`` on the bindings' own MjData arrays; MuJoCo is called through ``native``.
Only + - * / on float64 in the order the formulas are written (no power: libm's may differ
from numpy's), so the numbers do not depend on the caller.
"""

from __future__ import annotations

import numba

from ballwalk_sim import native
from ballwalk_sim.control.base import at_measured_state

HIP_DOF = 3  # qvel index of the hip joint
_FORWARD_SKIP, _VEL = native.mj_forwardSkip, native.STAGE_VEL


@numba.njit(cache=True)
def desired_output(alpha, tset, tau):
    """(y_d, ydot_d, yddot_d) of (41) (rad, rad/s, rad/s^2) at tau = t / T_set clamped to
    [0, 1] by the caller (t: s since the impact): the quintic -2 alpha -> 2 alpha with zero end
    rates and accelerations, exact at both ends (theory.semicircular_biped.y_desired and its
    derivatives; tests/test_biped_mujoco.py checks the two)."""
    tau2 = tau * tau
    rest = 1 - tau
    y = -2 * alpha + 4 * alpha * (tau2 * tau) * (10 - 15 * tau + 6 * tau2)
    yd = 4 * alpha * 30 * tau2 * (rest * rest) / tset
    ydd = 4 * alpha * 60 * tau * rest * (1 - 2 * tau) / (tset * tset)
    return y, yd, ydd


@numba.njit(cache=True)
def commanded(t, t0, stance, law, qpos, qvel):
    """(sigma, e, target): the stance sign, the tracking error e = y_d - y (rad) and the hip
    angle's commanded acceleration yddot_d + kp e + kd (ydot_d - ydot) (rad/s^2) at time t
    (s; t0: the last impact's), law = (alpha, tset, kp, kd, probe)."""
    alpha, tset, kp, kd = law[0], law[1], law[2], law[3]
    s = 1.0 if stance == 0 else -1.0
    tau = min(max(t - t0, 0.0) / tset, 1.0)
    y_d, yd_d, ydd_d = desired_output(alpha, tset, tau)
    e = y_d - s * qpos[HIP_DOF]
    return s, e, ydd_d + kp * e + kd * (yd_d - s * qvel[HIP_DOF])


@numba.njit(cache=True)
def hip_torque(m, d, nm, nd, time, t0, stance, law, own, nom, contype, ncontype, ntime):
    """(torque, e): the hip torque (N m on the MJCF hip joint) for which the hip angle's
    acceleration is yddot_d + kp e + kd (ydot_d - ydot), e = y_d - y (rad), written to ctrl.

    Call after mj_step1 (positions, velocities and contacts of the current state computed).
    MuJoCo's forward dynamics makes the acceleration affine in the torque: two probes of
    mj_forwardSkip from the acceleration stage, sensors skipped (torque 0 and ``probe``), on
    the plant (``nm == m``) or, for a perturbed plant, on the controller's nominal model at the
    measured state (qpos, qvel, time; position and velocity stages) with the plant's foot
    contact types. m, d, nm, nd: addresses; time, ntime: the data's time views; law: (alpha,
    tset, kp, kd, probe); own, nom: (qpos, qvel, qacc, ctrl) of the plant's and the probed
    data; contype, ncontype: the models' geom_contype.
    """
    qpos, qvel, _, ctrl = own
    probe = law[4]
    s, e, target = commanded(time[0], t0, stance, law, qpos, qvel)
    pqpos, pqvel, pqacc, pctrl = nom
    if nm != m:  # the nominal model at the measured state and contacts
        ncontype[:] = contype
        at_measured_state(nm, nd, qpos, qvel, time, pqpos, pqvel, ntime)
    pctrl[0] = 0.0
    _FORWARD_SKIP(nm, nd, _VEL, 1)  # sensors skipped: mj_step2 computes them at the torque
    a0 = s * pqacc[HIP_DOF]
    pctrl[0] = probe
    _FORWARD_SKIP(nm, nd, _VEL, 1)
    gain = (s * pqacc[HIP_DOF] - a0) / probe
    ctrl[0] = (target - a0) / gain if gain != 0 else 0.0
    return ctrl[0], e
