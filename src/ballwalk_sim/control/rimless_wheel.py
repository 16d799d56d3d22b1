"""Output-following controller of the rimless wheel with torso, inside MuJoCo.

y = theta1 - theta2 follows the quintic y_d of eq. (10) from -alpha/2 to alpha/2 and is held
at alpha/2 after T_set. The torque is computed torque on MuJoCo's own nonlinear dynamics:
for a fixed contact set the joint acceleration is affine in the control, so two forward
probes (u = 0 and u = 1, ``mj_forwardSkip`` from the velocity stage) give it exactly,
including contact forces (essential in the impact step, where the torso must stay locked).
A PD term on the tracking error is added to y_d_ddot. The stance spoke is identified and
relabelled from contacts by the simulation loop (``on_impact``). In passive mode the torque
is zero (the plant has the torso welded to the wheel).

Coordinates (see models/rimless_wheel_torso.xml): qpos = [x, z, phi, q_t];
theta1 = phi + k alpha (stance spoke k, wrapped to (-pi, pi]), theta2 = phi + q_t,
y = theta1 - theta2, y_dot = -q_t_dot; ctrl = u of eq. (1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ballwalk_sim.control.base import at_measured_state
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
        self._c_acc = [(k + 2) * (k + 1) * a[k + 2] for k in range(4)]  # y_d_ddot coeffs
        self._c_vel = [(k + 1) * a[k + 1] for k in range(5)]
        self._c_pos = list(a)
        self.i_wheel = int(model.jnt_dofadr[model.joint("wheel").id])
        self.i_torso = int(model.jnt_dofadr[model.joint("torso").id]) if not passive else -1
        self.q_wheel = int(model.jnt_qposadr[model.joint("wheel").id])
        self.q_torso = int(model.jnt_qposadr[model.joint("torso").id]) if not passive else -1
        self._probe_lo, self._probe_hi = probe_torque_range(model, passive)
        self.nominal = nominal
        self.nominal_data = mujoco.MjData(nominal) if nominal is not None else None
        self.state = ControllerState(0, 0.0)
        self.max_abs_u = 0.0
        self.last_error = 0.0  # |y_d - y| at the last evaluation (rad)
        self._ncon = -1  # contact count at the last evaluation (a change forces one)
        self._data: mujoco.MjData | None = None

    # --- protocol -------------------------------------------------------------------------

    def reset(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int = 0, t_impact: float = 0.0
    ) -> None:
        self.state = ControllerState(stance, t_impact)
        self.max_abs_u = 0.0

    def on_impact(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int = 0, t_impact: float = 0.0
    ) -> None:
        """Relabel: the new stance spoke and the impact (crossing) time reset the clock.

        The torque is then re-evaluated every physics step for ``spec.transient`` seconds
        (the contact transient, where the locking torque changes within one step).
        """
        self.state.stance = stance
        self.state.t_impact = t_impact
        self.state.countdown = 0

    def desired(self, s: float) -> tuple[float, float, float]:
        """(y_d, y_d_dot, y_d_ddot) at time s since impact, eq. (10)."""
        T = self.spec.tset
        if s >= T:
            return self.alpha / 2, 0.0, 0.0
        if s < 0:
            s = 0.0
        cp, cv, ca = self._c_pos, self._c_vel, self._c_acc
        y = cp[0] + s**3 * (cp[3] + s * (cp[4] + s * cp[5]))
        yd = s**2 * (cv[2] + s * (cv[3] + s * cv[4]))
        ydd = s * (ca[1] + s * (ca[2] + s * ca[3]))
        return y, yd, ydd

    def _bind(self, data: mujoco.MjData) -> None:
        """Cache views into ``data`` (hot path: a view per attribute access is not free)."""
        self._data = data
        self._qpos, self._qvel, self._qacc, self._ctrl = data.qpos, data.qvel, data.qacc, data.ctrl
        self._transient = self.spec.transient
        self._kp, self._kd = self.spec.kp, self.spec.kd
        self._hold = self.spec.period_steps - 1
        self._two_pi = 2.0 * math.pi
        self._vel_stage = mujoco.mjtStage.mjSTAGE_VEL

    def output(self, data: mujoco.MjData) -> tuple[float, float]:
        """(y, y_dot) of the current state (rad, rad/s)."""
        qpos = data.qpos if data is not self._data else self._qpos
        phi = qpos[self.q_wheel]
        th1 = phi + self.state.stance * self.alpha
        th1 -= self._two_pi * round(th1 / self._two_pi)
        th2 = phi + qpos[self.q_torso]
        qvel = data.qvel if data is not self._data else self._qvel
        return th1 - th2, -qvel[self.i_torso]

    def act(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Torque u (N m) for the current state; ``mj_step1`` must have run on it.

        Leaves ``data.ctrl`` set; the caller then runs ``mj_step2``.
        """
        if data is not self._data:
            self._bind(data)
        st = self.state
        ctrl = self._ctrl
        if self.passive:  # torso welded, no actuator
            return ctrl
        s = data.time - st.t_impact
        if st.countdown > 0 and s > self._transient and data.ncon == self._ncon:
            st.countdown -= 1
            ctrl[0] = st.u
            return ctrl
        yd, yd_dot, yd_ddot = self.desired(s)
        y, y_dot = self.output(data)
        self.last_error = abs(yd - y)
        self._ncon = data.ncon
        cmd = yd_ddot + self._kd * (yd_dot - y_dot) + self._kp * (yd - y)
        target = -cmd  # y_ddot = -q_t_ddot
        i = self.i_torso
        if self.nominal is None:
            pm, pd, pctrl, pacc = model, data, ctrl, self._qacc
        else:
            pm, pd = self.nominal, self.nominal_data
            at_measured_state(data, pm, pd)
            pctrl, pacc = pd.ctrl, pd.qacc
        # probe at the last torque and one N m above it (stays in the contact solver's
        # current zone, where the acceleration is affine in u)
        u0 = min(max(st.u, self._probe_lo), self._probe_hi)
        pctrl[0] = u0
        mujoco.mj_forwardSkip(pm, pd, self._vel_stage, 1)
        a0 = pacc[i]
        pctrl[0] = u0 + 1.0
        mujoco.mj_forwardSkip(pm, pd, self._vel_stage, 1)
        u = u0 + (target - a0) / (pacc[i] - a0)
        if self.noise_sigma > 0:
            u += self.noise_sigma * self.rng.standard_normal()
        st.u = u
        st.countdown = self._hold
        ctrl[0] = u
        if abs(u) > self.max_abs_u:
            self.max_abs_u = abs(u)
        return ctrl
