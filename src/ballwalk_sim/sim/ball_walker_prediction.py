"""The ball walker's predicted walk as poses of its MJCF (the video's ghost).

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball". The prediction walks the rollout's own setup (plan, K, plant parameters, Section V
reset, bounds) from the rollout's start state:

* ``linear``: the paper's linear model (1)-(2) under u = -K x with the zero-order hold, the same
  ankle-torque noise draws (seed) and the collision model at each impact (``walk_linear``);
* ``nonlinear``: the rigid nonlinear single-support model (``nonlinear_flow``, RK4 under the
  same hold; no noise) with the same touchdown and collision model.

Poses: each state is placed on the MJCF by the observer's inverse (``control.ball_walker.
Placer``): the cylinder rolls without slipping (centre x advances r0 dtheta0), the stance hip
keeps the lock angle the MuJoCo run sets at each impact (torso angle continuous). The swing leg
is not in either model (massless in the paper): the ghost does not draw it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ballwalk_sim.control.ball_walker import LEGS, Layout, Placer, planar_angle, world_pose
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker_options import STATE_NAMES
from ballwalk_sim.sim.ball_walker_setup import Setup, run_linear
from ballwalk_sim.sim.prediction import Prediction, check_ghost_kind
from ballwalk_sim.sim.result import DIVERGED, ERROR, OK, Trace
from ballwalk_sim.theory.ball_walker.linear_walk import touchdown_impact
from ballwalk_sim.theory.ball_walker.nonlinear_flow import flow_batch

LABELS = {"linear": "linear model (1)-(2) + LQR (3)", "nonlinear": "nonlinear model + LQR (3)"}
IMPACT_DT = 1e-9  # s: a step's first state is placed just after the previous step's last


def start_state(setup: Setup) -> np.ndarray:
    """The rollout's initial state: the plan's x0 plus the scenario's init perturbation."""
    x0 = np.array(setup.theory.x0, dtype=float)
    for name, v in setup.options.init_perturbation.items():
        x0[STATE_NAMES.index(name)] += v
    return x0


def nonlinear_walk(setup: Setup, x_init: np.ndarray) -> tuple[list[tuple[int, np.ndarray]], str]:
    """(step, state) at every control instant of the nonlinear model's walk, and its status."""
    th, o = setup.theory, setup.options
    plan, T, h = th.plan, o.step_time, th.period
    out: list[tuple[int, np.ndarray]] = []
    x = np.array(x_init, dtype=float)
    for k in range(o.steps):
        _, traj = flow_batch(th.p_plant, th.K, x, T, h)
        states = np.real(traj)
        if not np.all(np.isfinite(states)) or np.max(np.abs(states)) > 1e3:
            return out, DIVERGED
        out += [(k, s) for s in states]
        err, imp = touchdown_impact(
            th.p_plant, th.p_nom, plan, th.K, th.cspec, states[-1], x, o.reset, o.bounded
        )
        if err is not None or imp is None:
            return out, ERROR
        x = np.asarray(imp.x_plus, dtype=float)
    return out, OK


def predicted_states(setup: Setup, kind: str) -> tuple[list[tuple[int, np.ndarray]], str]:
    """(step, state) at every control instant of the ``kind`` walk, and how it ended."""
    x_init = start_state(setup)
    if kind == "linear":
        traj: list[tuple[int, np.ndarray]] = []
        result = run_linear(setup, x_init=x_init, trajectory=traj)
        return traj, result.status
    return nonlinear_walk(setup, x_init)


@dataclass(frozen=True)
class StepFrame:
    """Where a predicted step is drawn: its initial state, the cylinder centre (x, z, m) and
    rotation (rad) at its start, and the stance hip's lock angle (rad)."""

    x_start: np.ndarray
    centre: np.ndarray
    phi: float
    hip_lock: float


class PosePlacer:
    """Linear-model states -> qpos of the MJCF (``Placer``, the observer's inverse)."""

    def __init__(self, model, r0: float, L0: float) -> None:
        self.model, self.r0, self.L0 = model, r0, L0
        self.layout = Layout.from_model(model)
        self.placer = Placer(model, self.layout)
        self.data = mujoco.MjData(model)

    def place(self, stance: int, x: np.ndarray, frame: StepFrame) -> np.ndarray:
        """qpos with leg ``stance`` in state ``x`` of the step drawn at ``frame``: the
        cylinder has rolled x[0] - x_start[0] since the step began."""
        roll = float(x[0] - frame.x_start[0])
        centre = frame.centre + np.array([self.r0 * roll, 0.0])
        pose = world_pose(x, centre, frame.phi + roll, self.r0, self.L0)
        self.placer.place(self.data, stance, pose, frame.hip_lock, np.zeros(3), np.zeros(3))
        return self.data.qpos.copy()

    def torso_angle(self) -> float:
        """Torso pitch (rad) of the last placed pose."""
        mujoco.mj_kinematics(self.model, self.data)
        return planar_angle(self.data.xmat[self.layout.torso])


def step_frames(steps: list[list[np.ndarray]], placer: PosePlacer) -> list[StepFrame]:
    """Each step's StepFrame: the cylinder carried over from the step before (it does not move
    at the impact), the hip lock set as the MuJoCo run sets it (torso angle continuous)."""
    frames: list[StepFrame] = []
    centre, phi, lock = np.array([0.0, placer.r0]), 0.0, 0.0
    for k, xs in enumerate(steps):
        frame = StepFrame(xs[0], centre, phi, lock)
        frames.append(frame)
        placer.place(k % 2, xs[-1], frame)  # the pre-impact pose
        roll = float(xs[-1][0] - xs[0][0])
        centre, phi = centre + np.array([placer.r0 * roll, 0.0]), phi + roll
        if k + 1 < len(steps):
            lock = float(np.sum(steps[k + 1][0][:3])) - placer.torso_angle()
    return frames


def ball_walker_prediction(setup: Setup, kind: str, model, times: np.ndarray) -> Prediction:
    """The ``kind`` prediction of the setup's rollout sampled at ``times`` (s), as qpos of
    ``model`` (the plant's MJCF)."""
    check_ghost_kind(kind)
    if setup.theory.x0 is None:
        raise BallwalkError("no plan to predict: the scenario has no gait")
    states, status = predicted_states(setup, kind)
    th, T = setup.theory, setup.options.step_time
    k_of = np.array([k for k, _ in states])
    steps = [[x for k, x in states if k == n] for n in range(int(k_of[-1]) + 1)]
    j = np.concatenate([np.arange(len(xs)) for xs in steps])
    # instant j of step k at k T + j h; a step's first state just after the last one's end
    t_states = k_of * T + j * th.period + np.where((j == 0) & (k_of > 0), IMPACT_DT, 0.0)
    placer = PosePlacer(model, th.p_plant.r0, th.p_plant.L0)
    frames = step_frames(steps, placer)
    times = np.asarray(times, dtype=float)
    if status != OK:  # the model's walk ended: no pose after it
        times = times[times <= t_states[-1] + 1e-12]
    pick = np.clip(np.searchsorted(t_states, times, side="right") - 1, 0, len(states) - 1)
    qpos = np.array([placer.place(k_of[i] % 2, states[i][1], frames[k_of[i]]) for i in pick])
    swing = (f"foot_{LEGS[1]}",), (f"foot_{LEGS[0]}",)
    noise = setup.options.noise_sigma > 0
    same = "plan, noise and seed" if kind == "linear" else "plan" + (", no noise" if noise else "")
    label = f"{LABELS[kind]}, same {same}; swing leg not modelled (not drawn)"
    trace = Trace(times, qpos.reshape(len(times), model.nq), k_of[pick])
    return Prediction(kind, label, trace, hidden_by_step=swing, status=status)
