"""Per-step monitoring of a MuJoCo ball-walker run: theta1 range, contact point on the sole,
friction-cone use, loss of the stance contact, divergence and a fallen lump mass.

Frames: MuJoCo x forward, z up; theta1 is the stance leg's rolling-contact angle (rad).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ballwalk_sim.control.ball_walker import Layout
from ballwalk_sim.sim.result import DIVERGED, FALL

FALL_LUMP_HEIGHT = 0.5  # fall: lump mass less than r0 + this * L0 above the cylinder centre
OFF_SOLE_TIME = 0.02  # s the rolling contact may sit beyond the sole before it is a fall
NO_CONTACT_TIME = 0.01  # s without a stance sole-cylinder contact before it is a fall
DIVERGE_STATE = 1.5  # |theta_i| (rad) beyond which the run diverged
DIVERGE_LEG = 0.3  # |l| (m) beyond which the run diverged
# friction use |f_t| / (mu f_n) of a contact pair is recorded only above this normal force (N):
# a contact that is just forming or about to open has a meaningless ratio (the stance sole
# carries ~640 N, the floor ~2200 N)
MIN_NORMAL_FORCE = 20.0
MONITOR_EVERY = 5  # control periods between contact / finiteness checks


class StepMonitor:
    """Accumulates one step's records at the control rate (contacts, sole use, energy)."""

    def __init__(
        self, model: mujoco.MjModel, layout: Layout, r0: float, l_heel: float, l_toe: float
    ) -> None:
        self.model = model
        self.lay = layout
        self.r0 = r0
        self.l_heel = l_heel
        self.l_toe = l_toe
        self._f = np.zeros(6)
        self.start(0.0)

    def start(self, t: float) -> None:
        self.t_start = t
        self.theta1_min = math.inf
        self.theta1_max = -math.inf
        self.contact_min = math.inf
        self.contact_max = -math.inf
        self.use_floor = 0.0
        self.use_sole = 0.0
        self.energy = 0.0
        self.off_sole_since: float | None = None
        self.no_contact_since: float | None = None
        self.on_sole = True
        self.samples = 0

    def sample(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        stance: int,
        x: np.ndarray,
        tau2: float,
        period: float,
    ) -> str | None:
        """Record one control period; returns a failure message (fall) or None.

        theta1, the energy and the contact point's position on the sole (r0 theta1) every
        period; the MuJoCo contacts are sampled by ``sample_contacts``."""
        self.samples += 1
        th1 = float(x[1])
        if th1 < self.theta1_min:
            self.theta1_min = th1
        if th1 > self.theta1_max:
            self.theta1_max = th1
        self.energy += tau2 * tau2 * period
        # rolling contact point on the sole: r0 theta1 ahead of the ankle, on the sole per eq. (31)
        t = float(data.time)
        s = self.r0 * th1
        off = s < -self.l_heel or s > self.l_toe
        self.on_sole = self.on_sole and not off
        self.off_sole_since = _since(self.off_sole_since, off, t)
        if off and t - self.off_sole_since > OFF_SOLE_TIME:
            return f"contact point off the sole (r0 theta1 = {s:.3f} m) at t = {t:.3f} s"
        return None

    def sample_contacts(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int
    ) -> str | None:
        """Contacts of the last physics step (call before ``mj_step1``: after it the contact
        list is new but ``efc_force`` still belongs to the previous one): friction-cone use,
        contact point on the sole, loss of the stance contact."""
        lay = self.lay
        t = float(data.time)
        sole = lay.legs[stance].foot
        sole_geom = lay.legs[stance].sole
        cyl = lay.cylinder_geom
        floor = lay.floor
        n_sole = 0
        xm = data.xmat[sole]
        ax = (xm[0], xm[6])  # foot x axis (world x, z components)
        pf = data.xpos[sole]
        f = self._f
        # per pair (floor-cylinder, sole-cylinder): sums of normal and tangential force in the
        # contact frame (the points of one pair share the normal, so their frames coincide)
        fl = [0.0, 0.0, 0.0]
        so = [0.0, 0.0, 0.0]
        mu_fl = mu_so = 1.0
        con = data.contact  # the contact list's fields as arrays (one read each)
        geoms, mus, points = con.geom.tolist(), con.friction[:, 0].tolist(), con.pos.tolist()
        for i, (g1, g2) in enumerate(geoms):
            if cyl != g1 and cyl != g2:
                continue
            mujoco.mj_contactForce(model, data, i, f)
            if floor == g1 or floor == g2:
                acc, mu_fl = fl, mus[i]
            elif sole_geom == g1 or sole_geom == g2:
                acc, mu_so = so, mus[i]
                n_sole += 1
                pos = points[i]
                local = (pos[0] - pf[0]) * ax[0] + (pos[2] - pf[2]) * ax[1]
                self.contact_min = min(self.contact_min, local)
                self.contact_max = max(self.contact_max, local)
            else:
                continue
            acc[0] += f[0]
            acc[1] += f[1]
            acc[2] += f[2]
        # friction-cone use |f_t| / (mu f_n) of each contact pair
        if fl[0] > MIN_NORMAL_FORCE:
            self.use_floor = max(self.use_floor, math.hypot(fl[1], fl[2]) / (mu_fl * fl[0]))
        if so[0] > MIN_NORMAL_FORCE:
            self.use_sole = max(self.use_sole, math.hypot(so[1], so[2]) / (mu_so * so[0]))
        lost = n_sole == 0
        self.no_contact_since = _since(self.no_contact_since, lost, t)
        if lost and t - self.no_contact_since > NO_CONTACT_TIME:
            return f"stance foot left the cylinder at t = {t:.3f} s"
        return None


def _since(since: float | None, active: bool, t: float) -> float | None:
    """When a condition that is ``active`` at time t (s) began: ``since`` if it already was,
    t if it starts now, None when it does not hold."""
    if not active:
        return None
    return t if since is None else since


def check_state(
    data: mujoco.MjData, lay: Layout, x: np.ndarray, r0: float, L0: float, full: bool = True
) -> tuple[str, str] | None:
    """(status, message) for a divergence or a fallen lump mass, else None.

    The cheap part (the observed state, NaN-safe) runs every control period, the rest
    (every qpos/qvel finite, MuJoCo's instability warning, lump height) when ``full``."""
    t0, t1, t2, l = float(x[0]), float(x[1]), float(x[2]), float(x[3])
    if not (
        abs(t0) <= DIVERGE_STATE
        and abs(t1) <= DIVERGE_STATE
        and abs(t2) <= DIVERGE_STATE
        and abs(l) <= DIVERGE_LEG
    ):
        if not all(math.isfinite(v) for v in x):
            return DIVERGED, f"non-finite state at t = {data.time:.3f} s"
        return DIVERGED, f"state left the linear model's range at t = {data.time:.3f} s"
    if not full:
        return None
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        return DIVERGED, f"non-finite state at t = {data.time:.3f} s"
    if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
        return DIVERGED, f"MuJoCo reported an unstable acceleration at t = {data.time:.3f} s"
    h = data.xipos[lay.torso][2] - data.xpos[lay.cylinder][2]
    if h < r0 + FALL_LUMP_HEIGHT * L0:
        return (
            FALL,
            f"lump mass fell ({h:.3f} m above the cylinder centre) at t = {data.time:.3f} s",
        )
    return None
