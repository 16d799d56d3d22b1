"""Single-support contact forces of the rigid ball-walker model and the realizability check.

The single-support model (``dynamics``, ``nonlinear_flow``) treats the foot-cylinder and the
cylinder-floor contacts as bilateral rolling constraints. A one-sided contact can carry a step
only where the constraint forces these need push (normal force > 0) and stay inside the
friction cone. The forces follow from linear-momentum balance of the rigid model
(Newton's second law, world frame, x forward, y up, g along -y):

- cylinder on the foot (acting on everything above the cylinder: foot m1 with its CoM at the
  ankle, lump m2, and a swing leg m_swing at S where the model has one; the ankle torque and
  the leg force are internal there)
  F1 = m1 (a_A + g e_y) + m2 (a_M + g e_y) [+ m_swing (a_S + g e_y)];
- floor on the cylinder (the whole walker; the cylinder's centre moves with a_c = (r0
  theta0'', 0) when rolling)  F0 = m0 (a_c + g e_y) + F1.

F1 is resolved along the cylinder's outward normal at the contact angle a = theta0 + theta1,
n = (sin a, cos a), and the tangent t = (cos a, -sin a) (clockwise along the surface); F0 along
e_y (normal) and e_x (tangent). Everything is batched and analytic (complex steps pass through),
so the gait problems get exact x0-derivatives of the forces along a step.

Units: N; state x = [theta0, theta1, theta2, l, rates] (spec coordinates); u = [tau2 (N m),
f (N, beyond the static m2 g)].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ballwalk_sim.theory.ball_walker.nonlinear_flow import accelerations
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams

FORCE_NAMES = ("sole_normal", "sole_tangent", "floor_normal", "floor_tangent")


def contact_forces(p: BallWalkerParams, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """[N1, T1, N0, T0] (..., 4): normal and tangential force of the cylinder on the stance
    foot and of the floor on the cylinder (N), rigid nonlinear single-support model at state
    x (..., 8) under input u (..., 2)."""
    acc = accelerations(p, x, u)
    g = p.g
    F1x = p.m1 * acc["aA"][..., 0] + p.m2 * acc["aM"][..., 0]
    F1y = p.m1 * (acc["aA"][..., 1] + g) + p.m2 * (acc["aM"][..., 1] + g)
    if p.m_swing:  # the swing leg hangs from the lump (dynamics module docstring)
        F1x = F1x + p.m_swing * acc["aS"][..., 0]
        F1y = F1y + p.m_swing * (acc["aS"][..., 1] + g)
    a = acc["a"]
    sa, ca = np.sin(a), np.cos(a)
    N1 = F1x * sa + F1y * ca
    T1 = F1x * ca - F1y * sa
    F0x = p.m0 * p.r0 * acc["qdd"][..., 0] + F1x
    F0y = p.m0 * g + F1y
    return np.stack([N1, T1, F0y, F0x], -1)


def static_forces(p: BallWalkerParams) -> np.ndarray:
    """Closed form at rest upright (x = 0, u = 0): N1 = (m1 + m2 + m_swing) g,
    N0 = (m0 + m1 + m2 + m_swing) g, no tangential force (N)."""
    above = p.m1 + p.m2 + p.m_swing
    return np.array([above * p.g, 0.0, (p.m0 + p.m1 + p.m2 + p.m_swing) * p.g, 0.0])


@dataclass(frozen=True)
class RealizabilityLimits:
    """What a one-sided contact with friction can carry (spec gait.*):
    normal forces >= normal_min (N), |tangential| <= friction_use * mu * normal."""

    normal_min: float
    mu: float
    friction_use: float

    def rows(self, forces: np.ndarray) -> np.ndarray:
        """Inequality rows g >= 0 (..., 6) of forces [N1, T1, N0, T0] (..., 4): both normal
        margins, then the two faces of each friction cone (linear in the forces)."""
        N1, T1, N0, T0 = (forces[..., k] for k in range(4))
        c = self.friction_use * self.mu
        return np.stack(
            [
                N1 - self.normal_min,
                N0 - self.normal_min,
                c * N1 - T1,
                c * N1 + T1,
                c * N0 - T0,
                c * N0 + T0,
            ],
            -1,
        )


def force_report(forces: np.ndarray, u: np.ndarray | None = None) -> dict[str, Any]:
    """Minimum normal forces (N), worst friction ratios |T|/N and (with u) the largest
    actuator commands over a step's control instants; forces (n, 4), u (n, 2)."""
    N1, T1, N0, T0 = forces.T
    out: dict[str, Any] = {
        "min_normal_force_sole": float(N1.min()),
        "min_normal_force_floor": float(N0.min()),
        "worst_friction_ratio_sole": _worst_ratio(N1, T1),
        "worst_friction_ratio_floor": _worst_ratio(N0, T0),
    }
    if u is not None:
        out["max_abs_ankle_torque"] = float(np.max(np.abs(u[:, 0])))
        out["max_abs_leg_force"] = float(np.max(np.abs(u[:, 1])))
    return out


def _worst_ratio(N: np.ndarray, T: np.ndarray) -> float | None:
    """max |T| / N over the instants; None (no finite ratio) where the contact pulls (N <= 0)."""
    if np.min(N) <= 0.0:
        return None
    return float(np.max(np.abs(T) / N))
