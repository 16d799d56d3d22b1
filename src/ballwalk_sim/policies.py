"""The testbed's own controllers as policies ``policy(time_step) -> action`` for ``envs``.

Each policy needs only the observation. It keeps the controller's nominal model (compiled
from the unmodified MJCF, so a perturbed plant never reaches it) and a mirror ``MjData`` of
it: each call copies the observed qpos, qvel, time and the constraint solver's warm start into
the mirror, recomputes positions, velocities and contacts (``mj_fwdPosition``,
``mj_fwdVelocity``: what ``mj_step1`` computes) and runs the native controller on the mirror
(its two ``mj_forwardSkip`` probes). A change of the observed stance is the impact the native
loop reports to the controller (``on_impact``). With the control timestep equal to the physics
timestep the command is the native controller's, bit for bit (tests/test_envs_policies.py).
"""

from __future__ import annotations

from typing import Any

import dm_env
import mujoco
import numpy as np

from ballwalk_sim.control import rimless_wheel as rimless_control
from ballwalk_sim.control import semicircular_biped as biped_control
from ballwalk_sim.params import rimless_wheel as rimless_params
from ballwalk_sim.params import semicircular_biped as biped_params
from ballwalk_sim.params.semicircular_biped import params_from_model
from ballwalk_sim.sim.semicircular_biped import FEET, FOOT_CONTYPE


class _MirrorPolicy:
    """A nominal model and a mirror MjData filled from the observation."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.stance: int | None = None

    def mirror(self, obs: dict[str, Any]) -> mujoco.MjData:
        d = self.data
        d.qpos[:] = obs["qpos"]
        d.qvel[:] = obs["qvel"]
        d.qacc_warmstart[:] = obs["qacc_warmstart"]
        d.time = float(obs["time"][0])
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        return d


class RimlessOutputFollowing(_MirrorPolicy):
    """Output following of y = theta1 - theta2 (Asano, eqs. (10)-(11)) on the rimless wheel
    with torso: ``control.rimless_wheel.OutputFollowingController`` on the mirror."""

    def __init__(self, tset: float | None = None, controller: str | None = None) -> None:
        super().__init__(rimless_params.load().model)
        spec = rimless_control.load_controller_spec(controller, None, tset)
        n = rimless_params.wheel_params(self.model).n_spokes
        self.controller = rimless_control.OutputFollowingController(spec, self.model, n)

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        obs = time_step.observation
        stance, t_impact = int(obs["stance"][0]), float(obs["t_impact"][0])
        d = self.mirror(obs)
        if time_step.first() or self.stance is None:
            self.controller.reset(self.model, d, stance=stance, t_impact=t_impact)
        elif stance != self.stance:
            self.controller.on_impact(self.model, d, stance=stance, t_impact=t_impact)
        self.stance = stance
        return self.controller.act(self.model, d).copy()


class BipedOutputFollowing(_MirrorPolicy):
    """Output following of the hip angle (Asano, eq. (41)) on the semicircular-foot biped:
    ``control.semicircular_biped.BipedOutputFollowing`` on the mirror, whose foot contacts
    follow the observed stance and ``swing_contact`` (the plant's swing-foot rule)."""

    def __init__(self, tset: float | None = None, controller: str | None = None) -> None:
        super().__init__(biped_params.load().model)
        overrides = {} if tset is None else {"tset": float(tset)}
        spec = biped_control.load_controller_spec(controller, overrides)
        alpha = params_from_model(self.model).alpha
        self.controller = biped_control.BipedOutputFollowing(spec, alpha)
        self.feet = [self.model.geom(name).id for name in FEET]

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        obs = time_step.observation
        stance, t_impact = int(obs["stance"][0]), float(obs["t_impact"][0])
        m = self.model
        m.geom_contype[self.feet[stance]] = FOOT_CONTYPE
        m.geom_contype[self.feet[1 - stance]] = FOOT_CONTYPE if obs["swing_contact"][0] else 0
        d = self.mirror(obs)
        if time_step.first() or self.stance is None:
            self.controller.reset(m, d, stance=stance, t0=t_impact)
        elif stance != self.stance:
            self.controller.on_impact(m, d, t_impact=t_impact)
        self.stance = stance
        return self.controller.act(m, d).copy()


NATIVE = {"rimless-wheel": RimlessOutputFollowing, "biped": BipedOutputFollowing}


def native_policy(walker: str, tset: float | None = None):
    """The testbed's own controller of ``walker`` as a policy."""
    return NATIVE[walker](tset=tset)
