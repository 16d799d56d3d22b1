"""MuJoCo runs of the semicircular-foot biped: impacts from contacts, per-step records, stability.

Physics loop per step (compiled: ``sim.semicircular_biped_kernel``): ``mj_step1`` (kinematics
and collision of the current state), event logic on those contacts, controller (two
``mj_forwardSkip`` probes), ``mj_step2``. An impact is the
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

from ballwalk_sim import native
from ballwalk_sim.control.semicircular_biped import BipedOutputFollowing
from ballwalk_sim.sim import semicircular_biped_kernel as K
from ballwalk_sim.sim.events import contact_motion, contacts_of, crossing_time_back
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
NOISE_BLOCK = 4096  # torque-noise draws per generator call (the values do not depend on it)
CHECK_EVERY = 50  # physics steps between failure checks
_LAW_ACT = BipedOutputFollowing.act  # the compiled law's act, which the compiled loop inlines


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


def _state(index: int, floats: bool = True) -> property:
    """A BipedSim attribute kept in the compiled loop's float (``_f``) or int (``_i``) state."""

    def get(self):
        return float(self._f[index]) if floats else int(self._i[index])

    def set_(self, value) -> None:
        (self._f if floats else self._i)[index] = value

    return property(get, set_)


class BipedSim:
    """One biped in MuJoCo, stepped impact to impact. ``model`` is modified (foot contype).

    The per-step loop is compiled (``sim.semicircular_biped_kernel.advance``); this class
    holds its state arrays and does what the loop returns for (``_drive``)."""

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
        self._f = np.zeros(K.N_FLOAT)
        self._i = np.zeros(K.N_INT, dtype=np.int64)
        self._noise_block = np.zeros(NOISE_BLOCK)
        self._i[K.I_NOISE_POS] = NOISE_BLOCK  # drawn when first needed
        self._samples = np.zeros((int(FIT_WINDOW[1] / self.dt) + 4, 3))
        self._slip_rows = np.zeros(64, dtype=np.int64)
        # the floor plane (static): the swing foot's contact is looked up only once its
        # sphere is within CONTACT_PREFILTER of the plane (MuJoCo's own test decides)
        floor = int(self.floor[0])
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[floor])
        normal = rot.reshape(3, 3)[:, 2].copy()  # a plane's normal is its local z
        static = (
            model.geom_bodyid[floor] == 0 and model.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
        )
        reach = [
            float(model.geom_size[g][0] + model.geom_margin[g] + model.geom_margin[floor])
            if static
            else -math.inf  # not a static plane: always ask MuJoCo's contact list
            for g in self.foot
        ]
        par = np.zeros(K.N_PAR)
        par[[K.P_FIT0, K.P_FIT1]] = FIT_WINDOW
        par[K.P_PREFILTER] = CONTACT_PREFILTER
        par[[K.P_REACH0, K.P_REACH1]] = reach
        par[[K.P_N0, K.P_N1, K.P_N2]] = normal
        par[K.P_OFFSET] = float(normal @ model.geom_pos[floor])
        par[[K.P_SIZE0, K.P_SIZE1]] = [float(model.geom_size[g][0]) for g in self.foot]
        par[K.P_SIGMA] = self.noise_sigma
        par[K.P_PUSH_FORCE] = push.impulse / self.dt if push is not None else 0.0
        par[K.P_HIP_MIN] = nominal.r + 0.5 * (nominal.l - nominal.r) * math.cos(math.pi / 3)
        par[K.P_SLIP_LIMIT], par[K.P_MAX_STEP_TIME] = SLIP_LIMIT, MAX_STEP_TIME
        ipar = np.zeros(K.N_IPAR, dtype=np.int64)
        ipar[[K.Q_FOOT0, K.Q_FOOT1]] = self.foot
        ipar[K.Q_FLOOR], ipar[K.Q_HIP_BODY] = floor, self.hip_body
        ipar[K.Q_ELLIPTIC] = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        ipar[K.Q_PASSIVE], ipar[K.Q_SPEC_PASSIVE] = passive, controller.spec.passive
        ipar[K.Q_NOISY], ipar[K.Q_TRACE] = self.noise_sigma > 0, recorder is not None
        ipar[K.Q_SLIP_EVERY], ipar[K.Q_CHECK_EVERY] = SLIP_CHECK_EVERY, CHECK_EVERY
        ipar[K.Q_CONTYPE], ipar[K.Q_BADQACC] = FOOT_CONTYPE, mujoco.mjtWarning.mjWARN_BADQACC
        self._par, self._ipar = par, ipar
        self.bind_data(mujoco.MjData(model))
        self._reset_counters()

    def bind_data(self, data: mujoco.MjData) -> None:
        """Step ``data`` (an MjData of this model) from now on: the compiled loop's views
        into it and into the controller's data."""
        self.d = data
        self._xfrc = data.xfrc_applied
        self._args = (
            *native.addresses(self.m, data),
            *self.ctrl.probed(self.m, data),
            self._xfrc,
            data.geom_xpos,
            data.warning.number,
            self._f,
            self._i,
            self._par,
            self._ipar,
            self.ctrl.law,
            self._noise_block,
            self._samples,
            self._slip_rows,
        )

    # -- loop state (the compiled loop's arrays) -------------------------------------------
    track = _state(K.F_TRACK)  # largest |y_d - y| since the last impact (rad)
    slip = _state(K.F_SLIP)  # largest stance-foot slip speed since the last impact (m/s)
    pen = _state(K.F_PEN)  # largest stance-foot penetration since the last impact (m)
    t_last = _state(K.F_T_LAST)  # time of the last impact (crossing instant, s)
    t_det = _state(K.F_T_DET)  # time the last impact was detected (s)
    k = _state(K.I_K, False)  # physics steps taken
    push_countdown = _state(K.I_COUNTDOWN, False)  # steps to the push (-1: none due)

    @property
    def swing_enabled(self) -> bool:
        return bool(self._i[K.I_SWING_ON])

    # -- state ----------------------------------------------------------------------------
    def _reset_counters(self) -> None:
        self.pending: _Pending | None = None
        self._i[[K.I_STAGE, K.I_PENDING, K.I_NSAMPLES, K.I_SWING_ON, K.I_K]] = 0
        self._i[K.I_STAGE] = K.S_START
        self.track = self.slip = self.pen = 0.0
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
        K.set_contype(self.m.geom_contype, self._ipar, self._i, stance, swing_on)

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
    def _drive(self, n_max: int, check: bool, events_only: bool = False) -> ImpactRecord | None:
        """Run the compiled loop (``advance``) for ``n_max`` steps, or to the next finished
        impact record (returned) or failure (None, ``status`` set) when ``check``; do the
        work it returns for in between."""
        f, i, ctrl, rec = self._f, self._i, self.ctrl, None
        i[K.I_DONE_STEPS] = 0
        # a controller act other than the compiled law's (a test's wrapper) acts from Python
        self._ipar[K.Q_PY_ACT] = getattr(ctrl.act, "__func__", None) is not _LAW_ACT
        if self.recorder is not None:
            f[K.F_NEXT_TRACE] = self.recorder.next_t
        while True:
            i[K.I_STANCE], f[K.F_T0] = ctrl.stance, ctrl.t0
            why = K.advance(*self._args, n_max, check, events_only)
            ctrl.last_error = float(f[K.F_ERROR])
            if why == K.R_ACT:
                ctrl.act(self.m, self.d)
                f[K.F_ERROR] = ctrl.last_error
            elif why == K.R_FINISH:
                rec = self._finish(self.pending)
                self.pending = None
                i[K.I_PENDING], i[K.I_GOT] = 0, 1
            elif why == K.R_TOUCH:
                self._touchdown(int(i[K.I_ROW]), self.foot[1 - ctrl.stance])
            elif why == K.R_SLIP_ROWS:
                self._sample_other_contacts(self._slip_rows[: i[K.I_NSLIP]].tolist())
            elif why == K.R_NOISE:
                self._noise_block[:] = self.rng.standard_normal(NOISE_BLOCK)
                i[K.I_NOISE_POS] = 0
            elif why == K.R_TRACE:
                self.recorder.maybe_record(float(self.d.time), self.d.qpos, self.n_impacts)
                f[K.F_NEXT_TRACE] = self.recorder.next_t
            elif why == K.R_FAILED:
                self._fail_reason(int(i[K.I_REASON]))
                return None
            else:  # R_RECORD, R_DONE, R_EVENTS
                return rec

    def step_physics(self, n: int = 1) -> ImpactRecord | None:
        """Up to ``n`` physics steps (no failure checks), ending early after a step that
        completes an impact record (returned)."""
        return self._drive(n, check=False)

    def events(self) -> ImpactRecord | None:
        """The event logic on the current (``mj_step1``) state, before the controller acts
        (for a caller that steps the physics itself): post-impact samples and the finished
        record (returned), the swing foot's collision rule and touch-down, stance-foot slip
        and penetration samples."""
        self._i[K.I_STAGE] = K.S_PENDING
        return self._drive(0, check=False, events_only=True)

    def _fail(self, status: str, message: str) -> None:
        self.status, self.message = status, message

    def _sample_stance_contact(self) -> None:
        """Stance-foot slip and penetration samples of the current (``mj_step1``) state
        (``kernel.sample_stance_contact``; the loop takes them every SLIP_CHECK_EVERY steps)."""
        self._i[K.I_STANCE] = self.ctrl.stance
        n = K.sample_stance_contact(self._args[1], self._f, self._i, self._ipar, self._slip_rows)
        self._sample_other_contacts(self._slip_rows[:n].tolist())

    def _sample_other_contacts(self, rows: list[int]) -> None:
        """The stance foot's slip and penetration maxima from contact rows without two
        tangent constraint rows (``events.contact_motion``; see the kernel's sampler)."""
        foot = self.foot[self.ctrl.stance]
        for row in rows:
            _, dist, _, _, _, slip = contact_motion(self.m, self.d, row, foot)
            if slip > self.slip:
                self.slip = slip
            if -dist > self.pen:
                self.pen = -dist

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
        self._i[K.I_PENDING], self._i[K.I_NSAMPLES] = 1, 0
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
        s = self._samples[: self._i[K.I_NSAMPLES]].copy()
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

    def _fail_reason(self, reason: int) -> None:
        t = self.d.time
        messages = {
            K.NONFINITE: (DIVERGED, f"non-finite state at t = {t:.3f} s"),
            K.BADQACC: (DIVERGED, f"MuJoCo reported a bad acceleration at t = {t:.3f} s"),
            K.HIP_LOW: (FALL, f"hip too low at t = {t:.3f} s"),
            K.SLIPPING: (SLIP, f"stance foot slips at {self.slip:.3g} m/s (t = {t:.3f} s)"),
            K.STALLED: (FALL, f"no impact for {MAX_STEP_TIME:g} s (stalled or fell back)"),
        }
        self._fail(*messages[reason])

    def _check(self) -> bool:
        """The failure checks on the current state (False and ``status`` set on failure)."""
        d = self.d
        reason = K.failure(
            d.qpos, d.qvel, native.time_ncon(d)[0], d.warning.number, self._f, self._par, self._ipar
        )
        if reason:
            self._fail_reason(reason)
        return not reason

    def run_to_impact(self) -> ImpactRecord | None:
        """Step until the next impact record is complete; None (and a status) on failure."""
        return self._drive(2**62, check=True)

    def run(self, steps: int, max_physics_steps: int | None = None) -> list[ImpactRecord]:
        """Up to ``steps`` impact records; stops at a failure or, if given, after
        ``max_physics_steps`` physics steps in all (a benchmark's fixed length)."""
        out: list[ImpactRecord] = []
        limit = 2**62 if max_physics_steps is None else max_physics_steps
        while len(out) < steps and self.k < limit:
            rec = self._drive(limit - self.k, check=True)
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
