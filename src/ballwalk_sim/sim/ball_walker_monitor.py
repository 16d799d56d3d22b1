"""Per-step monitoring of a MuJoCo ball-walker run: theta1 range, contact point on the sole,
friction-cone use, loss of the stance contact, divergence and a fallen lump mass.

The checks are compiled (numba) so the compiled stance loop (``sim.ball_walker_loop``) and the
Python callers (contact swing, environment) run the same code; a check returns a failure code
and ``failure`` words it. The step's running record lives in ``StepMonitor.state`` (an array
the compiled loop updates in place).

Frames: MuJoCo x forward, z up; theta1 is the stance leg's rolling-contact angle (rad).
"""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from ballwalk_sim import native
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
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)

# StepMonitor.state: the step's running record (NaN "since" = the condition does not hold)
T_START, TH1_MIN, TH1_MAX, C_MIN, C_MAX, USE_FLOOR, USE_SOLE, ENERGY = range(8)
OFF_SINCE, NO_CONTACT_SINCE, ON_SOLE, SAMPLES = range(8, 12)
# a contact sample's pair sums for the friction use (StepMonitor.fold_uses): floor normal,
# tangential, tangential, mu; the same for the stance sole; the sample's time (s)
USE_FIELDS = 9
USE_SOLE_NORMAL, USE_TIME = 4, 8
# failure codes of the checks (``failure`` words them)
OK_CODE, NO_CONTACT, OFF_SOLE, NON_FINITE, OUT_OF_RANGE, BAD_QACC, LUMP_FELL = range(7)


@numba.njit(cache=True)
def _since(since: float, active: bool, t: float) -> float:
    """When a condition that is ``active`` at time t (s) began: ``since`` if it already was,
    t if it starts now, NaN when it does not hold."""
    if not active:
        return math.nan
    return t if math.isnan(since) else since


@numba.njit(cache=True)
def sample_period(mon, th1, tau2, period, t, r0, l_heel, l_toe):
    """``StepMonitor.sample``'s record of one control period into ``mon`` (the state array);
    returns (code, r0 theta1)."""
    mon[SAMPLES] += 1.0
    if th1 < mon[TH1_MIN]:
        mon[TH1_MIN] = th1
    if th1 > mon[TH1_MAX]:
        mon[TH1_MAX] = th1
    mon[ENERGY] += tau2 * tau2 * period
    # rolling contact point on the sole: r0 theta1 ahead of the ankle, on the sole per eq. (31)
    s = r0 * th1
    off = s < -l_heel or s > l_toe
    if off:
        mon[ON_SOLE] = 0.0
    mon[OFF_SINCE] = _since(mon[OFF_SINCE], off, t)
    if off and t - mon[OFF_SINCE] > OFF_SOLE_TIME:
        return OFF_SOLE, s
    return OK_CODE, s


@numba.njit(cache=True)
def sample_contacts(m, d, xpos, xmat, foot, sole, cyl, floor, f, mon, use):
    """``StepMonitor.sample_contacts`` on the data at address d: the contact point range on
    the sole into ``mon``, the pair sums into ``use`` (USE_FIELDS,), the loss of the stance
    contact; returns the code. f: (6,) scratch for ``mj_contactForce``."""
    t = native.load_f64(d, native.DATA_TIME)
    ncon = native.load_i32(d, native.DATA_NCON)
    base = native.load_u64(d, native.DATA_CONTACT)
    ax0, ax1 = xmat[foot, 0], xmat[foot, 6]  # foot x axis (world x, z components)
    pf0, pf2 = xpos[foot, 0], xpos[foot, 2]
    # per pair (floor-cylinder, sole-cylinder): sums of normal and tangential force in the
    # contact frame (the points of one pair share the normal, so their frames coincide)
    fl0 = fl1 = fl2 = so0 = so1 = so2 = 0.0
    mu_fl = mu_so = 1.0
    n_sole = 0
    for i in range(ncon):
        c = base + i * native.CONTACT_SIZE
        g1 = native.load_i32(c, native.CONTACT_GEOM)
        g2 = native.load_i32(c, native.CONTACT_GEOM + 4)
        if cyl != g1 and cyl != g2:
            continue
        native.mj_contactForce(m, d, i, f.ctypes.data)
        if floor == g1 or floor == g2:
            mu_fl = native.load_f64(c, native.CONTACT_FRICTION)
            fl0 += f[0]
            fl1 += f[1]
            fl2 += f[2]
        elif sole == g1 or sole == g2:
            mu_so = native.load_f64(c, native.CONTACT_FRICTION)
            n_sole += 1
            p0 = native.load_f64(c, native.CONTACT_POS)
            p2 = native.load_f64(c, native.CONTACT_POS + 16)
            local = (p0 - pf0) * ax0 + (p2 - pf2) * ax1
            if local < mon[C_MIN]:
                mon[C_MIN] = local
            if local > mon[C_MAX]:
                mon[C_MAX] = local
            so0 += f[0]
            so1 += f[1]
            so2 += f[2]
    use[0], use[1], use[2], use[3] = fl0, fl1, fl2, mu_fl
    use[4], use[5], use[6], use[7] = so0, so1, so2, mu_so
    use[USE_TIME] = t
    lost = n_sole == 0
    mon[NO_CONTACT_SINCE] = _since(mon[NO_CONTACT_SINCE], lost, t)
    if lost and t - mon[NO_CONTACT_SINCE] > NO_CONTACT_TIME:
        return NO_CONTACT
    return OK_CODE


@numba.njit(cache=True)
def state_code(x, qpos, qvel, warning, xipos, xpos, torso, cyl, r0, L0, full):
    """``check_state``'s test: (code, lump height above the cylinder centre, m).

    The cheap part (the observed state x, NaN-safe) always, the rest (every qpos/qvel
    finite, MuJoCo's instability warning count ``warning`` (the bindings' warning.number),
    lump height) when ``full``."""
    if not (
        abs(x[0]) <= DIVERGE_STATE
        and abs(x[1]) <= DIVERGE_STATE
        and abs(x[2]) <= DIVERGE_STATE
        and abs(x[3]) <= DIVERGE_LEG
    ):
        for v in x:
            if not math.isfinite(v):
                return NON_FINITE, 0.0
        return OUT_OF_RANGE, 0.0
    if not full:
        return OK_CODE, 0.0
    for v in qpos:
        if not math.isfinite(v):
            return NON_FINITE, 0.0
    for v in qvel:
        if not math.isfinite(v):
            return NON_FINITE, 0.0
    if warning[_BADQACC] > 0:
        return BAD_QACC, 0.0
    h = xipos[torso, 2] - xpos[cyl, 2]
    if h < r0 + FALL_LUMP_HEIGHT * L0:
        return LUMP_FELL, h
    return OK_CODE, h


def failure(code: int, t: float, value: float) -> tuple[str, str]:
    """(status, message) of a check's failure code at time t (s); value: r0 theta1 (m) of an
    off-sole contact point, the lump's height (m) of a fallen lump."""
    if code == NO_CONTACT:
        return FALL, f"stance foot left the cylinder at t = {t:.3f} s"
    if code == OFF_SOLE:
        return FALL, f"contact point off the sole (r0 theta1 = {value:.3f} m) at t = {t:.3f} s"
    if code == NON_FINITE:
        return DIVERGED, f"non-finite state at t = {t:.3f} s"
    if code == OUT_OF_RANGE:
        return DIVERGED, f"state left the linear model's range at t = {t:.3f} s"
    if code == BAD_QACC:
        return DIVERGED, f"MuJoCo reported an unstable acceleration at t = {t:.3f} s"
    return FALL, f"lump mass fell ({value:.3f} m above the cylinder centre) at t = {t:.3f} s"


def _field(i: int, kind: type = float) -> property:
    """A StepMonitor attribute stored in its state array at index i."""

    def get(self: StepMonitor):
        return kind(self.state[i])

    def put(self: StepMonitor, value) -> None:
        self.state[i] = value

    return property(get, put)


def _since_field(i: int) -> property:
    """A StepMonitor "since" time (s) stored in its state array at index i (NaN: None)."""

    def get(self: StepMonitor) -> float | None:
        v = float(self.state[i])
        return None if math.isnan(v) else v

    def put(self: StepMonitor, value: float | None) -> None:
        self.state[i] = math.nan if value is None else value

    return property(get, put)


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
        self._use = np.zeros(USE_FIELDS)
        self.state = np.zeros(12)
        self.start(0.0)

    def start(self, t: float) -> None:
        """A new step's record from time t (s)."""
        inf, nan = math.inf, math.nan
        # t_start, theta1 min / max, contact min / max, uses, energy, off-sole and
        # no-contact since, on the sole, samples
        self.state[:] = (t, inf, -inf, inf, -inf, 0.0, 0.0, 0.0, nan, nan, 1.0, 0.0)

    t_start = _field(T_START)
    theta1_min = _field(TH1_MIN)
    theta1_max = _field(TH1_MAX)
    contact_min = _field(C_MIN)
    contact_max = _field(C_MAX)
    use_floor = _field(USE_FLOOR)
    use_sole = _field(USE_SOLE)
    energy = _field(ENERGY)
    on_sole = _field(ON_SOLE, bool)
    samples = _field(SAMPLES, int)
    off_sole_since = _since_field(OFF_SINCE)
    no_contact_since = _since_field(NO_CONTACT_SINCE)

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
        t = float(data.time)
        code, s = sample_period(
            self.state, float(x[1]), tau2, period, t, self.r0, self.l_heel, self.l_toe
        )
        return None if code == OK_CODE else failure(code, t, s)[1]

    def sample_contacts(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int
    ) -> str | None:
        """Contacts of the last physics step (call before ``mj_step1``: after it the contact
        list is new but ``efc_force`` still belongs to the previous one): friction-cone use,
        contact point on the sole, loss of the stance contact."""
        lay = self.lay
        leg = lay.legs[stance]
        m, d = native.addresses(model, data)
        code = sample_contacts(
            m,
            d,
            data.xpos,
            data.xmat,
            leg.foot,
            leg.sole,
            lay.cylinder_geom,
            lay.floor,
            self._f,
            self.state,
            self._use,
        )
        self.fold_uses(self._use[None, :])
        return None if code == OK_CODE else failure(code, float(data.time), 0.0)[1]

    def fold_uses(self, uses: np.ndarray) -> None:
        """The friction-cone use |f_t| / (mu f_n) of each contact pair from contact samples'
        pair sums (rows of ``sample_contacts``' ``use``), in sample order (Python's
        math.hypot: numba's is libm's, which differs in the last bit)."""
        s = self.state
        use_floor, use_sole = float(s[USE_FLOOR]), float(s[USE_SOLE])
        for fl0, fl1, fl2, mu_fl, so0, so1, so2, mu_so, _t in uses.tolist():
            if fl0 > MIN_NORMAL_FORCE:
                use_floor = max(use_floor, math.hypot(fl1, fl2) / (mu_fl * fl0))
            if so0 > MIN_NORMAL_FORCE:
                use_sole = max(use_sole, math.hypot(so1, so2) / (mu_so * so0))
        s[USE_FLOOR], s[USE_SOLE] = use_floor, use_sole


def check_state(
    data: mujoco.MjData, lay: Layout, x: np.ndarray, r0: float, L0: float, full: bool = True
) -> tuple[str, str] | None:
    """(status, message) for a divergence or a fallen lump mass, else None (``state_code``).

    The cheap part (the observed state, NaN-safe) runs every control period, the rest
    (every qpos/qvel finite, MuJoCo's instability warning, lump height) when ``full``."""
    code, h = state_code(
        np.asarray(x, float),
        data.qpos,
        data.qvel,
        data.warning.number,
        data.xipos,
        data.xpos,
        lay.torso,
        lay.cylinder,
        r0,
        L0,
        full,
    )
    return None if code == OK_CODE else failure(code, float(data.time), h)
