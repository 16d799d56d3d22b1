"""Measuring the contact swing's real swing foot on the ball walker's stance chain in MuJoCo
(a diagnosis, not a controller): its reaction at the hip as a generalized force on the nominal
model's coordinates [theta0, theta1, theta2, l], and diagnostic-only cancellations of it by
``xfrc_applied`` (``CANCELS``), to see how much of the contact mode's speed each part costs.
``residual`` (with ``--swing-mass lumped``) cancels only what the lumped model lacks: the
measured reaction less that of the foot held rigid with the lump at its lumped pose
(``held_wrench_on_lump``), so the stance chain feels the controller's lumped swing leg: what
the swing PATH (the foot moving relative to the lump) costs, a path-aware model could recover;
what is still lost then is not the swing reaction's (impact, touchdown, plan, reset).

``SwingReactionProbe`` hooks MuJoCo's ``mjcb_control`` (called inside every ``mj_step1``, the
compiled loops' too): there it measures the last physics step's reaction (MuJoCo's
``mj_rnePostConstraint`` from that step's qacc at the new positions: one physics step old) and
sets this step's cancel. The reaction is the swing foot's free-body demand (cfrc_int + the
contact part of cfrc_ext of the leaf foot body), so a contact force on the foot (lift-off, and
the stale contact forces at mjcb_control time) is not counted as the swing leg's.

Frames: MuJoCo x forward, z up, torques about +y = the paper's (x, y, clockwise positive).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ballwalk_sim.theory.ball_walker.dynamics import jacobians

if TYPE_CHECKING:  # the probe works on a run; imported for the annotation only
    from ballwalk_sim.sim.ball_walker import BallWalkerRun

# none      measure only
# gravity   the swing foot's weight cancelled (+m1 g at its CoM; the servo's gravity
#           feed-forward stays, its PD absorbs it: < 1 mrad at the hip)
# reaction  the swing foot's whole wrench on the lump cancelled at the hip: the stance chain
#           feels no swing leg (not realizable: it acts on the unactuated coordinates too)
# inertial  the reaction less its static-gravity part (m1 g at the hip and its moment)
# residual  the reaction less that of the foot held at the lumped pose (--swing-mass lumped:
#           the part of the swing leg's reaction the controller's lumped model does not have)
CANCELS = ("none", "gravity", "reaction", "inertial", "residual")


def hip_wrench_on_lump(m: mujoco.MjModel, d: mujoco.MjData, torso: int, foot: int):
    """The swing foot's force (world x, z; N) and torque about the hip (the torso's CoM; +y,
    N m) on the lump, from its free-body demand (needs ``mj_rnePostConstraint``)."""
    c = d.subtree_com[m.body_rootid[foot]]  # the point of MuJoCo's com-based wrenches
    fx = d.xfrc_applied[foot]
    w = d.cfrc_int[foot] + d.cfrc_ext[foot]  # the foot's m (a - g) and inertia (leaf body)
    w[3:] -= fx[:3]  # ... less what xfrc_applied supplies
    w[:3] -= fx[3:] + np.cross(d.xipos[foot] - c, fx[:3])
    tau_c, f = w[:3], w[3:]
    r = d.xipos[torso] - c
    tau_hip = tau_c[1] - (r[2] * f[0] - r[0] * f[2])  # torso -> foot, about the hip
    return -np.array([f[0], f[2]]), -float(tau_hip)


def gravity_wrench_on_lump(m: mujoco.MjModel, d: mujoco.MjData, torso: int, foot: int):
    """The static-gravity part: m1 g down at the hip and its moment (S - h) x m1 g."""
    mg = float(m.body_mass[foot]) * -float(m.opt.gravity[2])
    r = d.xipos[foot] - d.xipos[torso]
    return np.array([0.0, -mg]), float(r[0] * mg)  # (r x F)_y = r_z F_x - r_x F_z, F_z = -mg


def held_wrench_on_lump(
    m: mujoco.MjModel, d: mujoco.MjData, torso: int, foot: int, d_swing: float
) -> tuple[np.ndarray, float]:
    """The swing foot's force (world x, z; N) and torque about the hip (+y, N m) on the lump
    were it held rigid with the lump at the lumped model's pose (``params.with_swing_mass``:
    its CoM d_swing below the hip along the torso's axis, turning with the torso): F = m1 (g -
    a_S), tau = (r x F)_y - I1 bddot with a_S the held point's acceleration from the torso's
    own planar joints (qacc, qvel: the same ingredients as ``hip_wrench_on_lump``)."""
    dof = [int(m.joint(n).dofadr[0]) for n in ("torso_x", "torso_z", "torso_pitch")]
    b = float(d.qpos[m.jnt_qposadr[m.joint("torso_pitch").id]])
    bd, bdd = float(d.qvel[dof[2]]), float(d.qacc[dof[2]])
    r = -d_swing * np.array([np.sin(b), np.cos(b)])  # held CoM from the hip (x, z)
    a_s = d.qacc[dof[:2]] + np.array([-bdd * np.cos(b) + bd**2 * np.sin(b), 0.0]) * d_swing
    a_s[1] += d_swing * (bdd * np.sin(b) + bd**2 * np.cos(b))
    mass = float(m.body_mass[foot])
    F = mass * (np.array([0.0, float(m.opt.gravity[2])]) - a_s)
    tau = r[1] * F[0] - r[0] * F[1] - float(m.body_inertia[foot][1]) * bdd
    return F, float(tau)


class SwingReactionProbe:
    """Measures (and with ``cancel`` cancels) the swing foot's reaction during a run's single
    supports: ``times`` (s) and ``Q`` (nominal generalized force on theta, N m / N) per physics
    step while the swing servo is active (``Q_held``: the held foot's, ``residual`` only).
    Use as a context manager around ``run.run()``."""

    def __init__(self, run: BallWalkerRun, cancel: str = "none") -> None:
        if cancel not in CANCELS:
            raise ValueError(f"cancel must be one of {CANCELS}, not {cancel!r}")
        if cancel == "residual" and not run.th.p_nom.m_swing:
            raise ValueError("cancel 'residual' needs the lumped swing leg (--swing-mass lumped)")
        self.run, self.cancel = run, cancel
        self.times: list[float] = []
        self.Q: list[np.ndarray] = []
        self.Q_held: list[np.ndarray] = []

    def __enter__(self) -> SwingReactionProbe:
        mujoco.set_mjcb_control(self.control)
        return self

    def __exit__(self, *exc: object) -> None:
        mujoco.set_mjcb_control(None)

    def control(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        run = self.run
        foot = run.lay.legs[1 - run.stance].foot
        torso = run.lay.torso
        d.xfrc_applied[foot] = 0.0
        d.xfrc_applied[torso] = 0.0
        if not run.servo.active:
            return
        mujoco.mj_rnePostConstraint(m, d)
        F, tau = hip_wrench_on_lump(m, d, torso, foot)
        x = run.obs.leg_state(d, run.stance)
        J = jacobians(run.th.p_nom, x[:4])
        self.times.append(float(d.time))
        self.Q.append(J["M"].T @ F + J["b"] * tau)
        if self.cancel == "gravity":
            d.xfrc_applied[foot, 2] = float(m.body_mass[foot]) * -float(m.opt.gravity[2])
        elif self.cancel in ("reaction", "inertial", "residual"):
            if self.cancel == "inertial":
                Fg, taug = gravity_wrench_on_lump(m, d, torso, foot)
                F, tau = F - Fg, tau - taug
            elif self.cancel == "residual":
                Fh, tauh = held_wrench_on_lump(m, d, torso, foot, run.th.p_nom.d_swing)
                self.Q_held.append(J["M"].T @ Fh + J["b"] * tauh)
                F, tau = F - Fh, tau - tauh
            d.xfrc_applied[torso, 0] = -F[0]
            d.xfrc_applied[torso, 2] = -F[1]
            d.xfrc_applied[torso, 4] = -tau
