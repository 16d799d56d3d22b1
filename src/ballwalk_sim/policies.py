"""The testbed's own controllers as policies ``policy(time_step) -> action`` for ``envs``.

Each policy needs only the observation.

Ball walker (``BallWalkerLQR``): the stance LQR law (eq. (3), the nominal model's K and static
support force) on the observed stance state ``x`` every control step, and on the impact step
the touchdown of ``control.ball_walker_touchdown.TouchdownPlanner`` (the Section V reset from
the measured pre-impact state, or with the reset off the plan's qc- and an IK pose): the
native run's own controller objects on the nominal theory, so at the native control period
the environment's step log equals the native one bit for bit.

Asano walkers: It keeps the controller's nominal model (compiled
from the unmodified MJCF, so a perturbed plant never reaches it) and a mirror ``MjData`` of
it: each call copies the observed qpos, qvel, time and the constraint solver's warm start into
the mirror, recomputes positions, velocities and contacts (``mj_fwdPosition``,
``mj_fwdVelocity``: what ``mj_step1`` computes) and runs the native controller on the mirror
(its two ``mj_forwardSkip`` probes). A change of the observed stance is the impact the native
loop reports to the controller (``on_impact``). With the control timestep equal to the physics
timestep the command is the native controller's, bit for bit (tests/test_envs_policies.py).
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from typing import Any

import dm_env
import mujoco
import numpy as np

from ballwalk_sim.control import rimless_wheel as rimless_control
from ballwalk_sim.control import semicircular_biped as biped_control
from ballwalk_sim.control.ball_walker import Actuation, Layout, StanceLQR
from ballwalk_sim.control.ball_walker_touchdown import TouchdownPlanner
from ballwalk_sim.envs import ball_walker as ball_env
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.params import rimless_wheel as rimless_params
from ballwalk_sim.params import semicircular_biped as biped_params
from ballwalk_sim.params.semicircular_biped import params_from_model
from ballwalk_sim.sim.ball_walker_mjcf import build_models
from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.sim.scenario import Scenario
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


class BallWalkerLQR:
    """LQR stance law + Section V swing-leg reset (Zheng and Yamane) on the nominal model.

    options: the ball walker's scenario options that shape the controller (speed, step_time,
    reset, bounded, reset_bounded, speed_correction, plan_model, reset_model ...; the plan is
    the native run's, from the plan cache); controller: a controller TOML instead of
    controllers/ball_walker_lqr.toml. The environment's plant parameters never reach it.
    """

    def __init__(
        self, options: Mapping[str, object] | None = None, controller: str | None = None
    ) -> None:
        scenario = Scenario("ball-walker", options=dict(options or {}), controller=controller)
        setup = setup_for(scenario)
        th, o = setup.theory, setup.options
        if th.x0 is None:
            raise BallwalkError("ball walker: no gait to walk (the plan has no exact optimum)")
        model = build_models(setup.plant, "kinematic")[0]
        self.theory = th
        self.step_time = o.step_time
        self.lqr = StanceLQR(
            th.K, th.p_nom.m2 * th.p_nom.g, Layout.from_model(model), Actuation.from_model(model)
        )
        self.touchdown = TouchdownPlanner(
            th, o.step_time, o.reset, o.reset_bounded, o.speed_correction
        )
        self._ctrl = types.SimpleNamespace(ctrl=np.zeros(ball_env.CTRL))
        self.step_index: int | None = None

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        obs = time_step.observation
        x, stance = obs["x"], int(obs["stance"][0])
        step = int(obs["step_index"][0])
        if time_step.first() or step != self.step_index:  # a single support starts
            self.step_index, self.x_start = step, x.copy()
            self.phi0 = float(obs["cylinder"][2])
        action = np.zeros(ball_env.ACTION_SIZE)
        if obs["impact_due"][0]:
            th, x0 = self.theory, self.x_start
            predicted = float(th.end_state(x0)[0] - x0[0])
            self.touchdown.note_roll(float(obs["cylinder"][2]) - self.phi0, predicted)
            sp = self.touchdown.plan(x, self.step_time, x0)
            if sp.error is not None:
                raise BallwalkError(f"step {step}: {sp.error}")
            action[ball_env.THETA_C] = sp.theta_c
            action[ball_env.QC_MINUS] = sp.qc_minus
            return action
        ctrl = self._ctrl.ctrl
        ctrl[:] = 0.0
        self.lqr.apply(self._ctrl, stance, self.lqr.command(x))
        action[: ball_env.CTRL] = ctrl
        return action


NATIVE = {
    "rimless-wheel": RimlessOutputFollowing,
    "biped": BipedOutputFollowing,
    "ball-walker": BallWalkerLQR,
}


def native_policy(walker: str, tset: float | None = None, options=None):
    """The testbed's own controller of ``walker`` as a policy (``tset``: the Asano
    walkers' T_set; ``options``: the ball walker's scenario options)."""
    if walker == "ball-walker":
        return BallWalkerLQR(options)
    return NATIVE[walker](tset=tset)
