"""The rimless wheel's predicted walk as poses of its MJCF (the video's ghost).

The prediction is the theory's model of the same gait integrated from the rollout's start
(theta1 = -alpha/2, theta2 = 0, the planned post-impact speed v+) under exact output
following y = y_d(t), eq. (10):

* ``linear``: the paper's linear stance dynamics (12) and impact ratio R-bar (5);
* ``nonlinear``: the nonlinear model (1) of what MuJoCo simulates (round feet, wheel inertia,
  slope) with its angular-momentum impact ratio (``nonlinear_rbar``).

Both on the controller's nominal geometry (as the plan). Poses: the stance foot's sphere rolls
on the floor (hub x = x_c + r (theta1 - theta1+) + (l - r) sin theta1, z = r + (l - r) cos
theta1), the wheel angle continues through each impact (phi = theta1 + k alpha after k
impacts), the torso is at theta2 = theta1 - y_d (welded to the hub when passive).
"""

from __future__ import annotations

import math

import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.numerics import StepMapError
from ballwalk_sim.sim.prediction import Prediction, check_ghost_kind
from ballwalk_sim.sim.result import FALL, OK, Trace
from ballwalk_sim.theory.rimless_wheel import WheelParams, desired_output
from ballwalk_sim.theory.rimless_wheel_reference import StanceModel, simulate_stance

LABELS = {
    "linear": "linear model (12), R-bar (5)",
    "nonlinear": "nonlinear model (1), round feet",
}


def predicted_walk(
    p: WheelParams, tset: float, passive: bool, vplus: float, kind: str, t_end: float
) -> tuple[list[tuple[float, float, list]], str]:
    """Stances of the predicted walk until ``t_end`` (s): (start time, v+, solve_ivp pieces)
    per stance, and how the prediction ended ('ok', or 'fall' when the model falls back)."""
    model = StanceModel(p, tset, kind == "linear", passive)
    R = model.rbar()
    stances, t0, v = [], 0.0, float(vplus)
    while t0 <= t_end:
        try:
            res, pieces = simulate_stance(model, v, dense=True)
        except StepMapError:
            return stances, FALL
        stances.append((t0, v, pieces))
        t0, v = t0 + res.period, R * res.vminus
    return stances, OK


def _state(pieces: list, t: float) -> tuple[float, float]:
    """theta1 (rad) and its rate at ``t`` s into a stance, from the dense solutions."""
    for sol in pieces:
        if t <= sol.t[-1] + 1e-12:
            th, om = sol.sol(max(t, sol.t[0]))
            return float(th), float(om)
    th, om = pieces[-1].sol(pieces[-1].t[-1])
    return float(th), float(om)


def wheel_prediction(
    p: WheelParams,
    geometry: WheelParams,
    tset: float,
    passive: bool,
    vplus: float,
    kind: str,
    model,
    times: np.ndarray,
) -> Prediction:
    """The ``kind`` prediction sampled at ``times`` (s), as qpos of ``model`` (slide joints
    x, z of the hub, wheel hinge, torso hinge when present).

    p: the parameters the prediction integrates (nominal); geometry: the plant's (leg length,
    foot radius) that places the drawn wheel."""
    check_ghost_kind(kind)
    times = np.asarray(times, dtype=float)
    stances, status = predicted_walk(p, tset, passive, vplus, kind, float(times.max(initial=0)))
    if not stances:
        raise BallwalkError(f"the {kind} model has no stance from v+ = {vplus:.4g} rad/s")
    alpha = 2 * math.pi / geometry.n_spokes
    r, arm = geometry.foot_radius, geometry.l - geometry.foot_radius
    base = model.body_pos[model.body("hub").id]
    has_torso = model.nq > 3
    starts = np.array([s[0] for s in stances])
    # foot-centre x at each stance start: one step is r alpha (rolling) + 2 arm sin(alpha / 2)
    stride = r * alpha + 2 * arm * math.sin(alpha / 2)
    qpos = np.zeros((len(times), model.nq))
    steps = np.zeros(len(times), dtype=int)
    kept = 0
    for i, t in enumerate(times):
        k = int(np.searchsorted(starts, t + 1e-12, side="right") - 1)
        k = max(k, 0)
        tau = t - starts[k]
        if status != OK and k == len(stances) - 1 and tau > stances[k][2][-1].t[-1]:
            break  # the model fell: no pose after its last stance
        th1, _ = _state(stances[k][2], tau)
        x_hub = k * stride + r * (th1 + alpha / 2) + arm * math.sin(th1)
        z_hub = r + arm * math.cos(th1)
        phi = th1 + k * alpha
        qpos[i, :3] = (x_hub - base[0], z_hub - base[2], phi)
        if has_torso and passive:
            qpos[i, 3] = alpha / 2  # welded where the rollout starts it (theta2 = 0 at v+)
        elif has_torso:
            theta2 = th1 - float(desired_output(tau, alpha, tset)[0])
            qpos[i, 3] = theta2 - phi  # torso hinge: theta2 = phi + q_t
        steps[i] = k
        kept = i + 1
    label = f"{LABELS[kind]}, from the run's v+ = {vplus:.4f} rad/s"
    trace = Trace(times[:kept], qpos[:kept], steps[:kept])
    return Prediction(kind, label, trace, status=status)
