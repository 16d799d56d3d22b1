"""MuJoCo runs of the semicircular-foot biped: impacts from contacts, per-step records, stability.

Physics loop per step: ``mj_step1`` (kinematics and collision of the current state), event logic
on those contacts, controller (two ``mj_forwardSkip`` probes), ``mj_step2``. An impact is the
swing foot's first contact with the floor once its collision is enabled (see the MJCF for the
swing-foot clearance rule). The pre-impact speed is corrected back to the geometric crossing
(penetration / approach speed); the post-impact rates are a quadratic fit over a short
window after the (soft, ~1 ms) impact, extrapolated back to the physics step that resolved it,
so the smooth stance dynamics during the contact transient does not bias the impact ratio.

Leg angles (paper convention, from the floor normal, positive when the hip is ahead of the foot):
theta_leg1 = qpos[2], theta_leg2 = qpos[2] - qpos[3].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ballwalk_sim.control.semicircular_biped import BipedOutputFollowing
from ballwalk_sim.sim.events import (
    active_contacts,
    contact_motion,
    contacts_of,
    crossing_time_back,
)
from ballwalk_sim.sim.result import DIVERGED, FALL, OK, SLIP, TraceRecorder
from ballwalk_sim.sim.scenario import Push
from ballwalk_sim.sim.semicircular_biped_record import ImpactRecord
from ballwalk_sim.theory.semicircular_biped import BipedParams

FEET = ("foot1", "foot2")
FOOT_CONTYPE = 2
FIT_WINDOW = (0.002, 0.006)  # s after the impact step: post-impact quadratic fit
MAX_STEP_TIME = 5.0  # s without an impact: the walker stalled or fell
SLIP_LIMIT = 0.05  # m/s stance-foot slip speed counted as slipping
SLIP_CHECK_EVERY = 10  # physics steps between slip/penetration samples
CONTACT_PREFILTER = 1e-3  # m: swing-foot height above the floor below which contacts are read
NOISE_BLOCK = 256  # torque-noise draws per generator call (the values do not depend on it)
_STEP1, _STEP2 = mujoco.mj_step1, mujoco.mj_step2


class _NormalStream:
    """Standard normal draws of one generator, fetched in blocks: the same values, in the same
    order, as one ``standard_normal()`` call per draw (a generator's stream does not depend
    on how it is chunked)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.block: list[float] = []
        self.pos = 0

    def next(self) -> float:
        if self.pos == len(self.block):
            self.block = self.rng.standard_normal(NOISE_BLOCK).tolist()
            self.pos = 0
        self.pos += 1
        return self.block[self.pos - 1]


@dataclass
class _Pending:
    t_c: float
    t_det: float
    theta_plus: list[float]
    vminus: float
    vminus_step: float
    theta_minus: list[float]
    thetadot_minus: list[float]
    step_time: float
    track: float
    slip: float
    pen: float
    energy: float
    samples: list[tuple[float, float, float]] = field(default_factory=list)


class BipedSim:
    """One biped in MuJoCo, stepped impact to impact. ``model`` is modified (foot contype)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        nominal: BipedParams,
        controller: BipedOutputFollowing,
        passive: bool = False,
        noise_sigma: float = 0.0,
        seed: int = 0,
        push: Push | None = None,
        recorder: TraceRecorder | None = None,
    ) -> None:
        self.m = model
        self.d = mujoco.MjData(model)
        self.p = nominal
        self.ctrl = controller
        self.passive = passive
        self.noise_sigma = float(noise_sigma)
        self.rng = np.random.default_rng(seed)
        self.push = push
        self.recorder = recorder
        self.foot = [model.geom(n).id for n in FEET]
        self.floor = np.array([model.geom("floor").id])
        self.hip_body = model.body("hip").id
        self.dt = float(model.opt.timestep)
        self.n_impacts = 0
        self.status = OK
        self.message = ""
        # the floor plane (static): the swing foot's contact is looked up only once its
        # sphere is within CONTACT_PREFILTER of the plane (MuJoCo's own test decides)
        self.bind_data(self.d)
        self._elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        floor = int(self.floor[0])
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[floor])
        self._floor_normal = rot.reshape(3, 3)[:, 2].copy()  # a plane's normal is its local z
        self._floor_offset = float(self._floor_normal @ model.geom_pos[floor])
        static = (
            model.geom_bodyid[floor] == 0 and model.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
        )
        self._foot_reach = [
            float(model.geom_size[g][0] + model.geom_margin[g] + model.geom_margin[floor])
            if static
            else -math.inf  # not a static plane: always ask MuJoCo's contact list
            for g in self.foot
        ]
        self._floor_normal_f = tuple(self._floor_normal.tolist())
        self._noise = _NormalStream(self.rng)
        self._noisy = self.noise_sigma > 0
        self._reset_counters()

    def bind_data(self, data: mujoco.MjData) -> None:
        """Step ``data`` (an MjData of this model) from now on, with the hot loop's cached
        views into it (each MjData attribute access builds a new view; a memoryview reads or
        writes one element of a fixed-size MjData array as a Python float, faster than numpy)."""
        self.d = data
        self._qvel, self._ctrl, self._geom_xpos = data.qvel, data.ctrl, data.geom_xpos
        self._xfrc = data.xfrc_applied
        self._ctrl_mv = memoryview(data.ctrl)
        self._geom_xpos_mv = memoryview(data.geom_xpos).cast("B").cast("d")

    # -- state ----------------------------------------------------------------------------
    def _reset_counters(self) -> None:
        self.pending: _Pending | None = None
        self.swing_enabled = False
        self.track = 0.0
        self.slip = 0.0
        self.pen = 0.0
        self.k = 0
        self.push_countdown = -1

    def stance_angles(self) -> tuple[float, float]:
        """[stance, swing] absolute leg angles (rad)."""
        t1 = float(self.d.qpos[2])
        t2 = t1 - float(self.d.qpos[3])
        return (t1, t2) if self.ctrl.stance == 0 else (t2, t1)

    def stance_rates(self) -> tuple[float, float]:
        w1 = float(self.d.qvel[2])
        w2 = w1 - float(self.d.qvel[3])
        return (w1, w2) if self.ctrl.stance == 0 else (w2, w1)

    def _set_contype(self, stance: int, swing_on: bool) -> None:
        self.m.geom_contype[self.foot[stance]] = FOOT_CONTYPE
        self.m.geom_contype[self.foot[1 - stance]] = FOOT_CONTYPE if swing_on else 0
        self.swing_enabled = swing_on

    def start(
        self,
        vplus: float,
        x0: float = 0.0,
        theta: tuple[float, float] | None = None,
        swing_rate: float | None = None,
        penetration: float = 1e-6,
    ) -> None:
        """Just after an impact: stance leg1 at theta (default [-alpha, alpha]) rotating at
        vplus (rad/s), the swing leg at swing_rate (default vplus: hip locked), stance foot
        rolling on the floor at x0."""
        p = self.p
        th1, th2 = theta if theta is not None else (-p.alpha, p.alpha)
        mujoco.mj_resetData(self.m, self.d)
        self.ctrl.reset(self.m, self.d, stance=0, t0=0.0)
        self._reset_counters()
        self._set_contype(0, False)
        self.t_last = 0.0
        self.t_det = 0.0
        w_sw = vplus if swing_rate is None else swing_rate
        self.set_leg_state(th1, th2, vplus, w_sw, x0 + p.r * th1, penetration)

    def set_leg_state(
        self,
        th_st: float,
        th_sw: float,
        w_st: float,
        w_sw: float,
        x_centre: float | None = None,
        penetration: float | None = None,
    ) -> None:
        """Set [stance, swing] angles and rates with the stance foot rolling on the floor.

        x_centre: stance arc centre x (default: rolled from the current state);
        penetration: floor depth of the stance foot (default: kept from the current state).
        """
        p, d = self.p, self.d
        r, arm = p.r, p.l - p.r
        foot = self.foot[self.ctrl.stance]
        if x_centre is None:
            th_now, _ = self.stance_angles()
            x_centre = float(d.geom_xpos[foot][0]) + r * (th_st - th_now)
        if penetration is None:
            cz = float(d.geom_xpos[foot][2])
        else:
            cz = max(r, 1e-6) - penetration
        hip = np.array([x_centre, cz]) + arm * np.array([math.sin(th_st), math.cos(th_st)])
        hipv = w_st * (np.array([r, 0.0]) + arm * np.array([math.cos(th_st), -math.sin(th_st)]))
        if self.ctrl.stance == 0:
            q2, q3, v2, v3 = th_st, th_st - th_sw, w_st, w_st - w_sw
        else:
            q2, q3, v2, v3 = th_sw, th_sw - th_st, w_sw, w_sw - w_st
        d.qpos[:] = [hip[0], hip[1], q2, q3]
        d.qvel[:] = [hipv[0], hipv[1], v2, v3]
        mujoco.mj_forward(self.m, d)

    def leg_state(self) -> np.ndarray:
        """[theta_stance, theta_swing, rate_stance, rate_swing] (rad, rad/s)."""
        return np.array([*self.stance_angles(), *self.stance_rates()])

    def snapshot(self) -> dict:
        """Everything needed to re-run from here (MuJoCo integration state + loop state)."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.zeros(mujoco.mj_stateSize(self.m, spec))
        mujoco.mj_getState(self.m, self.d, state, spec)
        return {
            "state": state,
            "stance": self.ctrl.stance,
            "t0": self.ctrl.t0,
            "t_last": self.t_last,
            "t_det": self.t_det,
            "swing": self.swing_enabled,
            "n": self.n_impacts,
        }

    def restore(self, snap: dict) -> None:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        mujoco.mj_setState(self.m, self.d, snap["state"], spec)
        self.ctrl.stance = snap["stance"]
        self.ctrl.t0 = snap["t0"]
        self.t_last = snap["t_last"]
        self.t_det = snap["t_det"]
        self.n_impacts = snap["n"]
        self._reset_counters()
        self._set_contype(self.ctrl.stance, snap["swing"])
        self.status, self.message = OK, ""
        mujoco.mj_forward(self.m, self.d)

    # -- loop -----------------------------------------------------------------------------
    def _enable_rule(self, t_phase: float) -> bool:
        """The swing foot's collision switch-on rule (see the MJCF): after T_set under output
        following; for passive walking once the swing foot is ahead of the hip and above the
        floor."""
        if not self.passive:
            return t_phase >= self.ctrl.spec.tset
        th_st, th_sw = self.stance_angles()
        if t_phase < 0.05 or th_sw >= 0.0 or th_st <= 0.0:
            return False
        foot = self.foot[1 - self.ctrl.stance]
        bottom = float(self.d.geom_xpos[foot][2]) - float(self.m.geom_size[foot][0])
        return bottom > 0.0

    def _fail(self, status: str, message: str) -> None:
        self.status, self.message = status, message

    def _swing_touches(self, swing: int) -> int | None:
        """Contact row of the swing foot on the floor (None if none): MuJoCo's contact list,
        read only when the foot sphere is within CONTACT_PREFILTER of the floor plane."""
        x, i = self._geom_xpos_mv, 3 * swing
        n0, n1, n2 = self._floor_normal_f
        height = (n0 * x[i] + n1 * x[i + 1] + n2 * x[i + 2]) - self._floor_offset
        if height - self._foot_reach[self.ctrl.stance ^ 1] > CONTACT_PREFILTER:
            return None
        rows = active_contacts(self.m, self.d, np.array([swing]), self.floor).get(swing)
        return rows[0] if rows else None

    def step_physics(self) -> ImpactRecord | None:
        """One physics step; returns a finished impact record when one completes."""
        m, d, ctrl = self.m, self.d, self.ctrl
        _STEP1(m, d)
        done = self.events()
        ctrl.act(m, d)
        err = abs(ctrl.last_error)
        if err > self.track:
            self.track = err
        if self._noisy:
            self._ctrl_mv[0] += self.noise_sigma * self._noise.next()
        countdown = self.push_countdown
        if countdown == 0:
            self._xfrc[self.hip_body, 0] = self.push.impulse / self.dt
        _STEP2(m, d)
        if countdown >= 0:
            if countdown == 0:
                self._xfrc[self.hip_body, :] = 0.0
            self.push_countdown = countdown - 1
        if self.recorder is not None:
            self.recorder.maybe_record(float(d.time), d.qpos, self.n_impacts)
        self.k += 1
        return done

    def events(self) -> ImpactRecord | None:
        """The event logic on the current (``mj_step1``) state, before the controller acts:
        post-impact samples and the finished record (returned), the swing foot's collision
        rule and touch-down, stance-foot slip and penetration samples."""
        ctrl = self.ctrl
        t = self.d.time
        done: ImpactRecord | None = None
        pend = self.pending
        if pend is not None:
            if t >= pend.t_det + FIT_WINDOW[0]:
                w_st, w_sw = self.stance_rates()
                pend.samples.append((t - pend.t_det, w_st, w_sw))
            if t >= pend.t_det + FIT_WINDOW[1]:
                done = self._finish(pend)
                self.pending = pend = None
        if not self.swing_enabled:
            if pend is None and self._enable_rule(t - ctrl.t0):
                self._set_contype(ctrl.stance, True)
        else:
            swing = self.foot[1 - ctrl.stance]
            row = self._swing_touches(swing)
            if row is not None:
                self._touchdown(row, swing)
        if self.k % SLIP_CHECK_EVERY == 0 and self.pending is None:
            self._sample_stance_contact()
        return done

    def _sample_stance_contact(self) -> None:
        """Stance-foot slip speed and penetration of its floor contacts (the maxima since the
        last impact). The slip speed is the tangential speed of the foot's contact point
        relative to the floor, read from MuJoCo's constraint velocities: after ``mj_step1``
        ``efc_vel = J qvel``, and an elliptic contact's rows 1 and 2 are the contact frame's
        tangent directions, so slip = |(efc_vel[a + 1], efc_vel[a + 2])| (a: the contact's
        first row), ``events.contact_motion``'s kinematic slip to rounding (test); a contact
        without two tangent rows is measured by ``contact_motion``."""
        m, d = self.m, self.d
        if d.ncon == 0:
            return
        foot, floor = self.foot[self.ctrl.stance], int(self.floor[0])
        con = d.contact
        efc_vel = None
        for row, (g1, g2) in enumerate(con.geom.tolist()):
            if (g1, g2) != (foot, floor) and (g1, g2) != (floor, foot):
                continue
            adr = int(con.efc_address[row])
            if adr >= 0 and self._elliptic and int(con.dim[row]) >= 3:
                if efc_vel is None:
                    efc_vel = d.efc_vel
                v1, v2 = efc_vel.item(adr + 1), efc_vel.item(adr + 2)
                slip, dist = math.sqrt(v1 * v1 + v2 * v2), float(con.dist[row])
            else:
                _, dist, _, _, _, slip = contact_motion(m, d, row, foot)
            self.slip = max(self.slip, slip)
            self.pen = max(self.pen, -dist)

    def _touchdown(self, row: int, swing: int) -> None:
        m, d = self.m, self.d
        info = contacts_of(m, d, swing, self.floor)
        back = 0.0
        if info:
            back = crossing_time_back(info[0].dist, info[0].normal_speed, self.dt)
        w_st, w_sw = self.stance_rates()
        stance_dof_acc = float(d.qacc[2]) - (0.0 if self.ctrl.stance == 0 else float(d.qacc[3]))
        vminus = w_st - stance_dof_acc * back
        t_c = float(d.time) - back
        sw_acc = float(d.qacc[2]) - (float(d.qacc[3]) if self.ctrl.stance == 0 else 0.0)
        th_st0, th_sw0 = th_st, th_sw = self.stance_angles()
        th_st -= w_st * back  # angles at the crossing instant
        th_sw -= w_sw * back
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        energy = float(d.energy[0] + d.energy[1])
        old = self.ctrl.stance
        self.pending = _Pending(
            t_c,
            float(d.time),
            [th_sw0, th_st0],
            vminus,
            w_st,
            [th_st, th_sw],
            [vminus, w_sw - sw_acc * back],
            t_c - self.t_last,
            self.track,
            self.slip,
            self.pen,
            energy,
        )
        self.ctrl.on_impact(m, d, t_impact=t_c)
        # the old stance foot leaves the floor without impulse (assumption of (38)): drop its
        # contact already in this step (collision re-run), or MuJoCo would let it take part of
        # the impulse (double support) whenever it would otherwise be pressed into the floor
        self._set_contype(1 - old, False)
        mujoco.mj_forward(m, d)
        self.t_last = t_c
        self.t_det = float(d.time)
        self.track = self.slip = self.pen = 0.0

    def _finish(self, pend: _Pending) -> ImpactRecord:
        s = np.array(pend.samples)
        # quadratic in time: the hip follows y_d, whose rate grows like t^2 after the impact
        A = np.column_stack([np.ones(len(s)), s[:, 0], s[:, 0] ** 2])
        c_st = np.linalg.lstsq(A, s[:, 1], rcond=None)[0]
        c_sw = np.linalg.lstsq(A, s[:, 2], rcond=None)[0]
        self.n_impacts += 1
        if self.push is not None and self.n_impacts == self.push.step:
            self.push_countdown = round(0.1 / self.dt)
        return ImpactRecord(
            t_impact=pend.t_c,
            theta_plus=pend.theta_plus,
            thetadot_plus=[float(c_st[0]), float(c_sw[0])],
            vminus=pend.vminus,
            vplus=float(c_st[0]),
            vminus_step=pend.vminus_step,
            theta_minus=pend.theta_minus,
            thetadot_minus=pend.thetadot_minus,
            step_time=pend.step_time,
            max_tracking_error=pend.track,
            max_slip=pend.slip,
            max_penetration=pend.pen,
            energy_minus=pend.energy,
        )

    def _check(self) -> bool:
        d, p = self.d, self.p
        if not np.all(np.isfinite(d.qpos)) or not np.all(np.isfinite(d.qvel)):
            self._fail(DIVERGED, f"non-finite state at t = {d.time:.3f} s")
            return False
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            self._fail(DIVERGED, f"MuJoCo reported a bad acceleration at t = {d.time:.3f} s")
            return False
        if float(d.qpos[1]) < p.r + 0.5 * (p.l - p.r) * math.cos(math.pi / 3):
            self._fail(FALL, f"hip too low at t = {d.time:.3f} s")
            return False
        if self.slip > SLIP_LIMIT:
            self._fail(SLIP, f"stance foot slips at {self.slip:.3g} m/s (t = {d.time:.3f} s)")
            return False
        if float(d.time) - self.t_last > MAX_STEP_TIME:
            self._fail(FALL, f"no impact for {MAX_STEP_TIME:g} s (stalled or fell back)")
            return False
        return True

    def run_to_impact(self) -> ImpactRecord | None:
        """Step until the next impact record is complete; None (and a status) on failure."""
        while True:
            rec = self.step_physics()
            if rec is not None:
                return rec
            if self.k % 50 == 0 and not self._check():
                return None

    def run(self, steps: int) -> list[ImpactRecord]:
        out = []
        for _ in range(steps):
            rec = self.run_to_impact()
            if rec is None:
                break
            out.append(rec)
        return out


def aitken_limit(values: list[float]) -> float:
    """Limit of a geometrically converging sequence from its last three terms (Aitken)."""
    if len(values) < 3:
        return values[-1]
    x0, x1, x2 = values[-3:]
    den = x2 - 2 * x1 + x0
    if abs(den) < 1e-14 * max(1.0, abs(x2)) or abs(x2 - x1) < 1e-12:
        return x2
    lim = x2 - (x2 - x1) ** 2 / den
    return lim if abs(lim - x2) < 10 * abs(x2 - x1) + 1e-9 else x2


def limit_value(values: list[float], settled: float = 1e-3) -> float:
    """Limit-cycle value of a per-step sequence: the mean of the last 4 once the steps differ
    by less than ``settled`` (relative; detection jitter ~2e-4 would spoil Aitken), else the
    Aitken extrapolation of the last three."""
    tail = values[-4:]
    if len(tail) >= 2 and max(tail) - min(tail) < settled * abs(tail[-1]):
        return float(np.mean(tail))
    return aitken_limit(values)


SNAPSHOT_AFTER = 1.5e-3  # s after the impact step: the soft impact is over (~0.7 ms)


def snapshot_after_next_impact(sim: BipedSim, after: float = SNAPSHOT_AFTER) -> dict | None:
    """Step to the next impact and ``after`` seconds beyond it, then save the state there.

    Perturbations of the post-impact state are applied this close to the impact so the
    first-order transport back to the impact instant (``perturb_*``) is accurate."""
    while sim.pending is None:
        sim.step_physics()
        if sim.k % 50 == 0 and not sim._check():
            return None
    while float(sim.d.time) < sim.t_det + after:
        sim.step_physics()
    return sim.snapshot()


def perturb_post_impact_speed(sim: BipedSim, dv: float) -> None:
    """Shift the current state as a post-impact speed change dv (rad/s) at the last impact
    would have: rates scaled so the stance rate changes by dv, and both leg angles advanced by
    dv (t - t_impact) along the rolling constraint (first order in the time since the impact;
    ignoring the angle shift would bias Q-bar by ~0.01 per 6 ms)."""
    p, d = sim.p, sim.d
    w, _ = sim.stance_rates()
    th, _ = sim.stance_angles()
    dth = dv * (float(d.time) - sim.t_det)
    d.qpos[0] += dth * (p.r + (p.l - p.r) * math.cos(th))
    d.qpos[1] += dth * (-(p.l - p.r) * math.sin(th))
    d.qpos[2] += dth
    d.qvel[:] *= 1.0 + dv / w
    mujoco.mj_forward(sim.m, sim.d)


def perturb_section(sim: BipedSim, dz: np.ndarray) -> None:
    """Shift the current state (a few ms after an impact) as a change dz = (dphi, dw_stance,
    dw_swing) of the post-impact section state would have (first order in the elapsed time)."""
    tau = float(sim.d.time) - sim.t_det
    th_st, th_sw, w_st, w_sw = sim.leg_state()
    dphi, dw1, dw2 = dz
    sim.set_leg_state(th_st - dphi + dw1 * tau, th_sw + dphi + dw2 * tau, w_st + dw1, w_sw + dw2)


@dataclass
class MujocoPassive:
    """MuJoCo passive limit cycle: section fixed point z, period (s), eigenvalues of the
    finite-difference step-to-step Jacobian dz_next/dz."""

    status: str
    message: str
    z: np.ndarray | None = None
    period: float | None = None
    eigenvalues: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    records: list[ImpactRecord] = field(default_factory=list)


def mujoco_passive(
    sim: BipedSim,
    z0: np.ndarray,
    settle: int = 12,
    eps: tuple[float, float, float] = (2e-3, 5e-3, 5e-3),
) -> MujocoPassive:
    """Passive walking from section state z0: settle, then the 3x3 Jacobian of the MuJoCo
    step-to-step map by central differences from a saved state."""
    phi, w1, w2 = (float(v) for v in z0)
    sim.start(w1, theta=(-phi, phi), swing_rate=w2)
    recs = sim.run(settle)
    if sim.status != OK or len(recs) < settle:
        return MujocoPassive(sim.status, sim.message, records=recs)
    tail = np.array([r.section for r in recs[-4:]])
    z = tail.mean(axis=0)
    period = float(np.mean([r.step_time for r in recs[-4:]]))
    snap = snapshot_after_next_impact(sim)
    if snap is None:
        return MujocoPassive(sim.status, sim.message, z, period, records=recs)
    J = np.zeros((3, 3))
    for i in range(3):
        outs = []
        for sgn in (1.0, -1.0):
            sim.restore(snap)
            dz = np.zeros(3)
            dz[i] = sgn * eps[i]
            perturb_section(sim, dz)
            rec = sim.run_to_impact()
            if rec is None:
                return MujocoPassive(sim.status, sim.message, z, period, records=recs)
            outs.append(rec.section)
        J[:, i] = (outs[0] - outs[1]) / (2 * eps[i])
    eig = np.linalg.eigvals(J)
    eig = eig[np.argsort(-np.abs(eig))]
    return MujocoPassive(OK, "", z, period, eig, J, recs)
