"""Output following of the hip angle (41) for the semicircular-foot biped inside MuJoCo.

Exact, contact-aware output following (the compiled law: ``control.semicircular_biped_law``):
for the current state and active contact set MuJoCo's forward dynamics makes the joint
acceleration affine in the hip torque, so two probes of ``mj_forwardSkip`` (torque 0 and
``probe``) give the torque for which the hip angle's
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

from ballwalk_sim import native
from ballwalk_sim.control.semicircular_biped_law import (  # noqa: F401 - re-exported
    HIP_DOF,
    commanded,
    desired_output,
    hip_torque,
)
from ballwalk_sim.control.spec import load_spec
from ballwalk_sim.errors import BallwalkError

DEFAULT_SPEC = "semicircular_biped_output_following"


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
        # (alpha, tset, kp, kd, probe): the compiled law's constants
        self.law = np.array([self.alpha, spec.tset, spec.kp, spec.kd, spec.probe])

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

    def probed(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple:
        """The law's arguments for the plant ``model``/``data`` (``hip_torque`` after m, d):
        the probed model's and data's addresses (the nominal copy's with a perturbed plant),
        both datas' time views, their (qpos, qvel, qacc, ctrl), both models' geom_contype."""
        pm, pd = (model, data) if self.nominal is None else (self.nominal, self.nominal_data)
        views = [(x.qpos, x.qvel, x.qacc, x.ctrl) for x in (data, pd)]
        return (
            *native.addresses(pm, pd),
            native.time_ncon(data)[0],
            native.time_ncon(pd)[0],
            *views,
            model.geom_contype,
            pm.geom_contype,
        )

    def commanded_acceleration(self, data: mujoco.MjData) -> tuple[float, float]:
        """(sigma, target): the stance sign and the hip angle's commanded acceleration
        (rad/s^2) at the current state; sets ``last_error`` = y_d - y (rad)."""
        s, self.last_error, target = commanded(
            data.time, self.t0, self.stance, self.law, data.qpos, data.qvel
        )
        return s, target

    def act(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Hip torque command (N m on the MJCF hip joint). Call after mj_step1 (positions,
        velocities and contacts of the current state computed); leaves data.ctrl as returned
        (the returned array is ``data.ctrl``); sets ``last_error`` = y_d - y (rad)."""
        if self.spec.passive:
            data.ctrl[0] = 0.0
            return data.ctrl
        if data is not self._data or model is not self._model:
            self._model, self._data = model, data
            nm, nd, time, ntime, own, nom, contype, ncontype = self.probed(model, data)
            self._args = (*native.addresses(model, data), nm, nd, time)
            self._rest = (self.law, own, nom, contype, ncontype, ntime)
        _, self.last_error = hip_torque(*self._args, self.t0, self.stance, *self._rest)
        return data.ctrl
