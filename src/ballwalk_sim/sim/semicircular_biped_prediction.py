"""The semicircular-foot biped's predicted walk as poses of its MJCF (the video's ghost).

The prediction is the theory's model of the same gait integrated from the rollout's start
(theta = [-alpha, alpha], both legs at the planned post-impact rate v+) under exact output
following y = y_d(t), eq. (41), with the impact xi1 of (38)-(39) and the legs relabelled:

* ``linear``: the "LTI plus switching rule" model, the closed loop (40);
* ``nonlinear``: the zero dynamics of (36) (theta2 = theta1 - y_d).

Both on the controller's nominal parameters. Poses: the stance foot's arc rolls on the floor
(arc centre (X_k + r theta1, r), hip = centre + (l - r)(sin theta1, cos theta1)); qpos is
[hip x, hip z, leg1 angle, leg1 - leg2] (``BipedSim.set_leg_state``), leg1 the first stance leg.
"""

from __future__ import annotations

import math

import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.numerics import StepMapError
from ballwalk_sim.sim.prediction import Prediction, check_ghost_kind
from ballwalk_sim.sim.result import FALL, OK, Trace
from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory.semicircular_biped_reference import stance

LABELS = {"linear": "linear model (40), xi1 (38)-(39)", "nonlinear": "nonlinear model (36), xi1"}


def predicted_walk(
    p: sb.BipedParams, tset: float, vplus: float, kind: str, t_end: float
) -> tuple[list[tuple[float, list]], str]:
    """Stances of the predicted walk until ``t_end`` (s): (start time, solve_ivp pieces), and
    how it ended ('ok', or 'fall' when the model falls or passes the impact angle early)."""
    xi1 = sb.xi1_impulse(p)
    stances, t0, v = [], 0.0, float(vplus)
    while t0 <= t_end:
        try:
            out, s1, s2 = stance(p, tset, v, kind, dense=True)
        except StepMapError:
            return stances, FALL
        stances.append((t0, [s1, s2]))
        t0, v = t0 + out.t_impact, xi1 * out.vminus
    return stances, OK


def leg_angles(pieces: list, kind: str, p: sb.BipedParams, tset: float, t: float):
    """[stance, swing] leg angles (rad) at ``t`` s into a stance."""
    sol = pieces[0] if t <= pieces[0].t[-1] else pieces[1]
    z = sol.sol(min(max(t, sol.t[0]), sol.t[-1]))
    if kind == "linear":
        return float(z[0]), float(z[1])
    th1 = float(z[0])
    return th1, th1 - sb.y_desired(p.alpha, tset, min(t, tset))


def biped_prediction(
    p: sb.BipedParams,
    geometry: sb.BipedParams,
    tset: float,
    vplus: float,
    kind: str,
    model,
    times: np.ndarray,
) -> Prediction:
    """The ``kind`` prediction sampled at ``times`` (s), as qpos of ``model``.

    p: the parameters the prediction integrates (nominal); geometry: the plant's (leg length,
    foot radius) that places the drawn legs."""
    check_ghost_kind(kind)
    times = np.asarray(times, dtype=float)
    stances, status = predicted_walk(p, tset, vplus, kind, float(times.max(initial=0)))
    if not stances:
        raise BallwalkError(f"the {kind} model has no stance from v+ = {vplus:.4g} rad/s")
    r, arm = geometry.r, geometry.l - geometry.r
    starts = np.array([s[0] for s in stances])
    offsets = [0.0]  # X_k: the new stance arc centre is the old swing arc centre at impact
    for k in range(1, len(stances)):
        th_st, th_sw = leg_angles(stances[k - 1][1], kind, p, tset, stances[k][0] - starts[k - 1])
        hip_x = offsets[-1] + r * th_st + arm * math.sin(th_st)
        offsets.append(hip_x - arm * math.sin(th_sw) - r * th_sw)
    qpos = np.zeros((len(times), model.nq))
    steps = np.zeros(len(times), dtype=int)
    kept = 0
    for i, t in enumerate(times):
        k = max(int(np.searchsorted(starts, t + 1e-12, side="right") - 1), 0)
        tau = t - starts[k]
        if status != OK and k == len(stances) - 1 and tau > stances[k][1][-1].t[-1]:
            break  # the model fell: no pose after its last stance
        th_st, th_sw = leg_angles(stances[k][1], kind, p, tset, tau)
        hip = (offsets[k] + r * th_st + arm * math.sin(th_st), r + arm * math.cos(th_st))
        if k % 2 == 0:  # leg1 in stance
            qpos[i] = (hip[0], hip[1], th_st, th_st - th_sw)
        else:
            qpos[i] = (hip[0], hip[1], th_sw, th_sw - th_st)
        steps[i] = k
        kept = i + 1
    label = f"{LABELS[kind]}, from the run's v+ = {vplus:.4f} rad/s"
    return Prediction(kind, label, Trace(times[:kept], qpos[:kept], steps[:kept]), status=status)
