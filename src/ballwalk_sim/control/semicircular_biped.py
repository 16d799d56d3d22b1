"""Output following of the hip angle (41) for the semicircular-foot biped inside MuJoCo.

Exact, contact-aware output following: for the current state and active contact set MuJoCo's
forward dynamics makes the joint acceleration affine in the hip torque, so two probes of
``mj_forwardSkip`` (torque 0 and ``probe``) give the torque for which the hip angle's
acceleration equals yddot_d(t) + kp (y_d - y) + kd (ydot_d - ydot). This includes the contact
forces, so the hip stays locked through the (soft, ~1 ms) impacts without a special case; the
locking torque reaches ~1000 N m for a millisecond (the MJCF's ctrlrange is +-3000 N m).
With a perturbed plant (``--param``) the probes run on the nominal model at the measured state.

Sign convention: y = theta_stance - theta_swing. The MJCF hip joint is q = theta_leg1 - theta_leg2,
so y = sigma q with sigma = +1 when leg1 is the stance leg, -1 otherwise, and u_H = sigma * ctrl.
Passive mode: u = 0 (the legs swing freely; slope walking).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ballwalk_sim.control.base import at_measured_state
from ballwalk_sim.control.spec import load_spec
from ballwalk_sim.errors import BallwalkError

HIP_DOF = 3  # qvel index of the hip joint
_FORWARD_SKIP = mujoco.mj_forwardSkip
# the probes' skip stage as a plain int (the enum's conversion costs ~0.4 us per call)
_VEL_STAGE = int(mujoco.mjtStage.mjSTAGE_VEL)
DEFAULT_SPEC = "semicircular_biped_output_following"


# --- the control law, for one state (floats) or a batch of them (numpy arrays) ----------------
# Only + - * / on float64: Python floats and numpy arrays give the same bits, so the single path
# (BipedOutputFollowing.act) and the lockstep batch (sim/batch_semicircular_biped.py) call the
# same functions and agree bit for bit (a power would not: numpy's may differ from libm's).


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


def hip_acceleration_target(desired, y, ydot, kp, kd):
    """(e, target): the tracking error y_d - y (rad) and the hip angle's commanded
    acceleration yddot_d + kp e + kd (ydot_d - ydot) (rad/s^2)."""
    y_d, yd_d, ydd_d = desired
    e = y_d - y
    return e, ydd_d + kp * e + kd * (yd_d - ydot)


def probe_gain(a0, a_probe, probe):
    """d(hip acceleration)/d(torque) (1/(kg m^2)) from the probes at 0 and ``probe`` N m."""
    return (a_probe - a0) / probe


@dataclass(frozen=True)
class OutputFollowingSpec:
    """controllers/semicircular_biped_output_following.toml (the values live only there).

    tset: s, duration of the quintic (41); kp: 1/s^2, kd: 1/s (tracking-error correction on
    the hip angle's acceleration); probe: N m, second probe torque; passive: u = 0 instead.
    """

    tset: float
    kp: float
    kd: float
    probe: float
    passive: bool

    def __post_init__(self) -> None:
        if not self.tset > 0:
            raise BallwalkError(f"controller: tset must be positive, got {self.tset}")
        if self.kp < 0 or self.kd < 0:
            raise BallwalkError("controller: kp and kd must be non-negative")
        if self.probe == 0:
            raise BallwalkError("controller: probe must be non-zero")


def load_controller_spec(
    name_or_path: str | None = None, overrides: dict | None = None
) -> OutputFollowingSpec:
    """Load the TOML spec (bundled by default) with dotted overrides."""
    return load_spec(OutputFollowingSpec, name_or_path or DEFAULT_SPEC, overrides)


class BipedOutputFollowing:
    """Controller protocol implementation; ``stance`` is 0 (leg1) or 1 (leg2)."""

    def __init__(
        self, spec: OutputFollowingSpec, alpha: float, nominal: mujoco.MjModel | None = None
    ) -> None:
        """``nominal``: the controller's model when the plant is perturbed (``--param``); the
        probes then run on it at the measured state, so a model error is felt as a tracking
        error. None: probe the plant itself (exact output following)."""
        self.spec = spec
        self.alpha = float(alpha)
        self.nominal = nominal
        self.nominal_data = mujoco.MjData(nominal) if nominal is not None else None
        self.stance = 0
        self.t0 = 0.0  # time of the last impact (s)
        self.last_error = 0.0  # y_d - y (rad)
        self._model: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None

    # -- protocol -------------------------------------------------------------------------
    def reset(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int = 0, t0: float | None = None
    ) -> None:
        self.stance = int(stance)
        self.t0 = float(data.time if t0 is None else t0)
        self.last_error = 0.0

    def on_impact(
        self, model: mujoco.MjModel, data: mujoco.MjData, t_impact: float | None = None
    ) -> None:
        """Support exchange: the swing leg becomes the stance leg; the quintic restarts."""
        self.stance = 1 - self.stance
        self.t0 = float(data.time if t_impact is None else t_impact)

    def sigma(self) -> float:
        return 1.0 if self.stance == 0 else -1.0

    def output(self, data: mujoco.MjData) -> tuple[float, float]:
        """(y, ydot) in the paper's convention (rad, rad/s)."""
        s = self.sigma()
        return s * float(data.qpos[HIP_DOF]), s * float(data.qvel[HIP_DOF])

    def _bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Cache views into ``data`` and the spec's numbers (hot path: every MjData attribute
        access builds a new view; a memoryview reads and writes one element of a fixed-size
        MjData array as a Python float, several times faster than numpy indexing)."""
        self._model, self._data = model, data
        self._ctrl = data.ctrl
        self._qpos, self._qvel = memoryview(data.qpos), memoryview(data.qvel)
        self._qacc, self._ctrl_mv = memoryview(data.qacc), memoryview(data.ctrl)
        sp = self.spec
        self._T, self._kp, self._kd, self._probe = sp.tset, sp.kp, sp.kd, sp.probe

    def commanded_acceleration(self, data: mujoco.MjData) -> tuple[float, float]:
        """(sigma, target): the stance sign and the hip angle's commanded acceleration
        (``hip_acceleration_target``, rad/s^2) at the current state; sets ``last_error`` =
        y_d - y (rad). ``data`` must be the bound one (``act`` binds it)."""
        T = self._T
        s = 1.0 if self.stance == 0 else -1.0
        tau = min(max(data.time - self.t0, 0.0) / T, 1.0)
        e, target = hip_acceleration_target(
            desired_output(self.alpha, T, tau),
            s * self._qpos[HIP_DOF],
            s * self._qvel[HIP_DOF],
            self._kp,
            self._kd,
        )
        self.last_error = e
        return s, target

    def act(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Hip torque command (N m on the MJCF hip joint). Call after mj_step1 (positions,
        velocities and contacts of the current state computed); leaves data.ctrl as returned
        (the returned array is ``data.ctrl``)."""
        if data is not self._data or model is not self._model:
            self._bind(model, data)
        ctrl = self._ctrl_mv
        if self.spec.passive:
            ctrl[0] = 0.0
            return self._ctrl
        s, target = self.commanded_acceleration(data)
        qacc, pm, pd, pctrl, fwd, vel = self._qacc, model, data, ctrl, _FORWARD_SKIP, _VEL_STAGE
        if self.nominal is not None:  # the nominal model at the measured state and contacts
            pm, pd = self.nominal, self.nominal_data
            pm.geom_contype[:] = model.geom_contype  # the sim switches the swing foot's contact
            at_measured_state(data, pm, pd)
            qacc, pctrl = memoryview(pd.qacc), memoryview(pd.ctrl)
        pctrl[0] = 0.0
        fwd(pm, pd, vel, 1)  # sensors skipped: mj_step2 computes them at the torque applied
        a0 = s * qacc[HIP_DOF]
        pctrl[0] = self._probe
        fwd(pm, pd, vel, 1)
        gain = probe_gain(a0, s * qacc[HIP_DOF], self._probe)
        ctrl[0] = (target - a0) / gain if gain != 0 else 0.0
        return self._ctrl
