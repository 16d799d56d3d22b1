"""Output-following controller of the rimless wheel with torso, inside MuJoCo.

y = theta1 - theta2 follows the quintic y_d of eq. (10) from -alpha/2 to alpha/2 and is held
at alpha/2 after T_set. The torque is computed torque on MuJoCo's own nonlinear dynamics:
for a fixed contact set the joint acceleration is affine in the control, so two forward
probes (u = 0 and u = 1, ``mj_forwardSkip`` from the velocity stage) give it exactly,
including contact forces (essential in the impact step, where the torso must stay locked).
A PD term on the tracking error is added to y_d_ddot. The stance spoke is identified and
relabelled from contacts by the simulation loop (``on_impact``). In passive mode the torque
is zero (the plant has the torso welded to the wheel).

The law is one numba-compiled function (``act_kernel``, no fastmath), called per physics step
by the compiled simulation loop (sim/rimless_wheel.py) and by ``act`` from Python (policies);
it performs the same floating-point operations in the same order as the Python law it
replaced (golden logs unchanged). Its state lives in one float array (``CS_*`` slots) so that
both callers share it.

Coordinates (see models/rimless_wheel_torso.xml): qpos = [x, z, phi, q_t];
theta1 = phi + k alpha (stance spoke k, wrapped to (-pi, pi]), theta2 = phi + q_t,
y = theta1 - theta2, y_dot = -q_t_dot; ctrl = u of eq. (1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.control.spec import load_spec
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.theory.rimless_wheel import quintic_coefficients

DEFAULT_SPEC = "rimless_wheel_output_following"


@dataclass
class OutputFollowingSpec:
    """controllers/rimless_wheel_output_following.toml (see the comments there; the values,
    defaults included, live only there)."""

    law: str
    tset: float
    kp: float
    kd: float
    period_steps: int
    transient: float

    def check(self) -> None:
        if self.law != "output_following":
            raise BallwalkError(f"controller law '{self.law}' is not 'output_following'")
        if not self.tset > 0:
            raise BallwalkError(f"tset must be positive, got {self.tset}")
        if self.kp < 0 or self.kd < 0:
            raise BallwalkError("kp and kd must be non-negative")
        if self.period_steps < 1:
            raise BallwalkError("period_steps must be >= 1")
        if self.transient < 0:
            raise BallwalkError("transient must be >= 0")


def load_controller_spec(
    name_or_path: str | None, overrides: dict | None = None, tset: float | None = None
) -> OutputFollowingSpec:
    """Load and check the controller TOML (``tset`` from the CLI overrides the file)."""
    spec = load_spec(OutputFollowingSpec, name_or_path or DEFAULT_SPEC, overrides)
    if tset is not None:
        spec.tset = float(tset)
    spec.check()
    return spec


@dataclass
class ControllerState:
    """What the controller carries between steps (copied with a saved MuJoCo state)."""

    stance: int  # stance spoke index
    t_impact: float  # time of the last impact (crossing instant), s
    u: float = 0.0  # torque held over the control period, N m
    countdown: int = 0  # physics steps left in the current control period


def probe_torque_range(model: mujoco.MjModel, passive: bool) -> tuple[float, float]:
    """(lo, hi) of the first probe torque u0 (N m): the second probe, u0 + 1, must stay inside
    the actuator's ctrlrange too, since a clamped probe has no slope."""
    if passive or not model.actuator_ctrllimited[0]:
        return -math.inf, math.inf
    lo, hi = model.actuator_ctrlrange[0]
    return float(lo), float(hi) - 1.0


# controller state slots (float64 array; integers stored exactly)
CS_STANCE, CS_T_IMPACT, CS_U, CS_COUNTDOWN, CS_MAX_ABS_U, CS_LAST_ERROR, CS_NCON = range(7)
CS_NOISE_POS = 7  # next unused draw of the noise block
CS_SIZE = 8
# law parameter slots (float64 array); _P2 and _P3 hold the exponents 2 and 3: read from the
# array, LLVM cannot fold pow(s, 2.0) into s * s, which differs from libm's pow (Python's
# s**2) in the last bit for about 0.1 % of arguments (measured), and numba's s**3 is
# repeated multiplication (differs for about 30 %); math.pow with a runtime exponent is libm's
_TSET, _KP, _KD, _HOLD, _TRANSIENT, _ALPHA, _LO, _HI, _SIGMA, _P2, _P3 = range(11)
LAW_SIGMA = _SIGMA  # the noise's standard deviation (N m; 0: no noise)
_CP, _CV, _CA = 11, 17, 22  # quintic coefficients of y_d, y_d_dot, y_d_ddot (6, 5, 4)
LAW_SIZE = 26
# index slots (int64 array): the torso dof, the wheel and torso qpos addresses
_I_TORSO, _Q_WHEEL, _Q_TORSO = range(3)
NOISE_BLOCK = 256  # standard normals drawn at once (the stream does not depend on it)
_TWO_PI = 2.0 * math.pi
_VEL = native.STAGE_VEL
_fwd_skip, _fwd_pos, _fwd_vel = native.mj_forwardSkip, native.mj_fwdPosition, native.mj_fwdVelocity


@numba.njit(cache=True)
def desired_kernel(s, law):
    """(y_d, y_d_dot, y_d_ddot) at time s since impact, eq. (10)."""
    if s >= law[_TSET]:
        return law[_ALPHA] / 2, 0.0, 0.0
    if s < 0:
        s = 0.0
    cp, cv, ca = _CP, _CV, _CA
    p2, p3 = law[_P2], law[_P3]
    y = law[cp] + math.pow(s, p3) * (law[cp + 3] + s * (law[cp + 4] + s * law[cp + 5]))
    yd = math.pow(s, p2) * (law[cv + 2] + s * (law[cv + 3] + s * law[cv + 4]))
    ydd = s * (law[ca + 1] + s * (law[ca + 2] + s * law[ca + 3]))
    return y, yd, ydd


@numba.njit(cache=True)
def act_kernel(
    pm,
    pd,
    nominal,
    time,
    ncon,
    qpos,
    qvel,
    ctrl,
    ptime,
    pqpos,
    pqvel,
    pctrl,
    pacc,
    cs,
    law,
    ix,
    noise,
):
    """The torque u (N m) of the current state into ``ctrl[0]``; ``mj_step1`` has run on it.

    (pm, pd): the MjModel/MjData addresses the probes run on, the plant's own or, with
    ``nominal``, the controller's nominal copy (p* views: its arrays), put at the plant's
    measured state (qpos, qvel, time) and its position and velocity stages run first.
    time, ncon: ``native.time_ncon`` views of the plant's data. cs: the state (CS_* slots),
    law: the parameters, ix: the indices, noise: standard normals (CS_NOISE_POS the next).
    """
    s = time[0] - cs[CS_T_IMPACT]
    if cs[CS_COUNTDOWN] > 0 and s > law[_TRANSIENT] and ncon[0] == cs[CS_NCON]:
        cs[CS_COUNTDOWN] -= 1
        ctrl[0] = cs[CS_U]
        return
    yd, yd_dot, yd_ddot = desired_kernel(s, law)
    # the output (y, y_dot) of the current state
    phi = qpos[ix[_Q_WHEEL]]
    th1 = phi + cs[CS_STANCE] * law[_ALPHA]
    th1 -= _TWO_PI * np.rint(th1 / _TWO_PI)  # Python's round: half to even
    th2 = phi + qpos[ix[_Q_TORSO]]
    y, y_dot = th1 - th2, -qvel[ix[_I_TORSO]]
    cs[CS_LAST_ERROR] = abs(yd - y)
    cs[CS_NCON] = ncon[0]
    cmd = yd_ddot + law[_KD] * (yd_dot - y_dot) + law[_KP] * (yd - y)
    target = -cmd  # y_ddot = -q_t_ddot
    if nominal:  # at the measured state (control.base.at_measured_state)
        pqpos[:] = qpos
        pqvel[:] = qvel
        ptime[0] = time[0]
        _fwd_pos(pm, pd)
        _fwd_vel(pm, pd)
    # probe at the last torque and one N m above it (stays in the contact solver's current
    # zone, where the acceleration is affine in u); min(max(u, lo), hi) as Python's
    u0 = cs[CS_U]
    if law[_LO] > u0:
        u0 = law[_LO]
    if law[_HI] < u0:
        u0 = law[_HI]
    i = ix[_I_TORSO]
    pctrl[0] = u0
    _fwd_skip(pm, pd, _VEL, 1)
    a0 = pacc[i]
    pctrl[0] = u0 + 1.0
    _fwd_skip(pm, pd, _VEL, 1)
    u = u0 + (target - a0) / (pacc[i] - a0)
    if law[_SIGMA] > 0:
        u += law[_SIGMA] * noise[int(cs[CS_NOISE_POS])]
        cs[CS_NOISE_POS] += 1
    cs[CS_U] = u
    cs[CS_COUNTDOWN] = law[_HOLD]
    ctrl[0] = u
    if abs(u) > cs[CS_MAX_ABS_U]:
        cs[CS_MAX_ABS_U] = abs(u)


class OutputFollowingController:
    """Computed-torque output following through MuJoCo's forward dynamics (two probes)."""

    def __init__(
        self,
        spec: OutputFollowingSpec,
        model: mujoco.MjModel,
        n_spokes: int,
        passive: bool = False,
        noise_sigma: float = 0.0,
        seed: int = 0,
        nominal: mujoco.MjModel | None = None,
    ) -> None:
        """``nominal``: the controller's own model when the plant is perturbed (model error);
        the probes then run on it (the plant's state copied in), else on the plant's data."""
        self.spec = spec
        self.alpha = 2.0 * math.pi / n_spokes
        self.n = n_spokes
        self.passive = passive
        self.noise_sigma = float(noise_sigma)
        self.rng = np.random.default_rng(seed)
        a = quintic_coefficients(self.alpha, spec.tset)
        i_torso = int(model.jnt_dofadr[model.joint("torso").id]) if not passive else -1
        self.i_wheel = int(model.jnt_dofadr[model.joint("wheel").id])
        self.q_wheel = int(model.jnt_qposadr[model.joint("wheel").id])
        self.q_torso = int(model.jnt_qposadr[model.joint("torso").id]) if not passive else -1
        self.i_torso = i_torso
        lo, hi = probe_torque_range(model, passive)
        law = np.zeros(LAW_SIZE)
        law[[_TSET, _KP, _KD, _HOLD, _TRANSIENT, _ALPHA, _LO, _HI, _SIGMA, _P2, _P3]] = (
            spec.tset, spec.kp, spec.kd, spec.period_steps - 1, spec.transient, self.alpha,
            lo, hi, self.noise_sigma, 2.0, 3.0,
        )  # fmt: skip
        law[_CP : _CP + 6] = a
        law[_CV : _CV + 5] = [(k + 1) * a[k + 1] for k in range(5)]
        law[_CA : _CA + 4] = [(k + 2) * (k + 1) * a[k + 2] for k in range(4)]
        self.law = law
        self.ix = np.array([i_torso, self.q_wheel, self.q_torso], dtype=np.int64)
        self.nominal = nominal
        self.nominal_data = mujoco.MjData(nominal) if nominal is not None else None
        self.cs = np.zeros(CS_SIZE)
        self.cs[CS_NCON] = -1  # contact count at the last evaluation (a change forces one)
        self.noise = np.zeros(0)  # drawn in blocks of NOISE_BLOCK (refill_noise)
        self.cs[CS_NOISE_POS] = 0
        self._views: tuple | None = None
        self._views_of: mujoco.MjData | None = None

    # --- state ------------------------------------------------------------------------------

    @property
    def state(self) -> ControllerState:
        """A copy of the state (assign a ControllerState to set it)."""
        c = self.cs
        return ControllerState(
            int(c[CS_STANCE]), float(c[CS_T_IMPACT]), float(c[CS_U]), int(c[CS_COUNTDOWN])
        )

    @state.setter
    def state(self, st: ControllerState) -> None:
        c = self.cs
        c[CS_STANCE], c[CS_T_IMPACT], c[CS_U], c[CS_COUNTDOWN] = (
            st.stance,
            st.t_impact,
            st.u,
            st.countdown,
        )

    @property
    def last_error(self) -> float:
        """|y_d - y| at the last evaluation (rad)."""
        return float(self.cs[CS_LAST_ERROR])

    @property
    def max_abs_u(self) -> float:
        """Largest |u| since the last reset (N m)."""
        return float(self.cs[CS_MAX_ABS_U])

    def refill_noise(self) -> None:
        """Draw the next block of standard normals once the block is used up (the values are
        those of one ``rng.standard_normal()`` per control period)."""
        if self.noise_sigma > 0 and self.cs[CS_NOISE_POS] >= self.noise.size:
            self.noise = self.rng.standard_normal(NOISE_BLOCK)
            self.cs[CS_NOISE_POS] = 0

    # --- protocol -------------------------------------------------------------------------

    def reset(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int = 0, t_impact: float = 0.0
    ) -> None:
        self.state = ControllerState(stance, t_impact)
        self.cs[CS_MAX_ABS_U] = 0.0

    def on_impact(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int = 0, t_impact: float = 0.0
    ) -> None:
        """Relabel: the new stance spoke and the impact (crossing) time reset the clock.

        The torque is then re-evaluated every physics step for ``spec.transient`` seconds
        (the contact transient, where the locking torque changes within one step).
        """
        c = self.cs
        c[CS_STANCE], c[CS_T_IMPACT], c[CS_COUNTDOWN] = stance, t_impact, 0

    def desired(self, s: float) -> tuple[float, float, float]:
        """(y_d, y_d_dot, y_d_ddot) at time s since impact, eq. (10)."""
        return desired_kernel(float(s), self.law)

    def views(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple:
        """``act_kernel``'s arguments before the state: the probe target and the views of
        ``data`` (and of the nominal copy); cached per data (the views alias its memory)."""
        if data is not self._views_of:
            if self.nominal is None:
                pm, pd = model, data
            else:
                pm, pd = self.nominal, self.nominal_data
            time, ncon = native.time_ncon(data)
            ptime = native.time_ncon(pd)[0]
            self._views = (
                *native.addresses(pm, pd), self.nominal is not None, time, ncon,
                data.qpos, data.qvel, data.ctrl, ptime, pd.qpos, pd.qvel, pd.ctrl, pd.qacc,
            )  # fmt: skip
            self._views_of = data
        return self._views

    def act(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Torque u (N m) for the current state; ``mj_step1`` must have run on it.

        Leaves ``data.ctrl`` set; the caller then runs ``mj_step2``.
        """
        if self.passive:  # torso welded, no actuator
            return data.ctrl
        self.refill_noise()
        act_kernel(*self.views(model, data), self.cs, self.law, self.ix, self.noise)
        return data.ctrl
