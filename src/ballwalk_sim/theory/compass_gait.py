"""Passive compass gait: the biped model (36) with u = 0 on a slope, as a hybrid ODE.

Same model as ``theory.semicircular_biped`` (rolling arc feet of radius r; r -> 0 is the
classic point-foot compass gait) with gravity tilted by the slope. Stance: M(theta) thetadd =
-h(theta, thetadot) (scipy ``solve_ivp``). The swing foot is on the ground line whenever
theta2 = +-theta1 (equal legs); it scuffs through the floor at mid-swing (the model ignores
that, like the MuJoCo model, see the MJCF), is "armed" once it is ahead of the hip and above the
ground (theta1 > 0, theta1 + theta2 < 0) and strikes when theta1 + theta2 returns to 0.
Impact: the hip is free; impulse equations of the floating-base model with the new foot's
rolling contact (equivalently: angular momentum of the whole walker about the new contact and
of the old stance leg about the hip are conserved), then relabelling.

Poincare section: just after impact, z = (phi, theta1dot+, theta2dot+) with theta+ =
[-phi, phi]. The fixed point solves P(z) = z; the eigenvalues of dP/dz (finite differences)
decide stability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.numerics import StepMapError, jacobian_fd
from ballwalk_sim.theory import semicircular_biped as sb

RTOL = 1e-11
ATOL = 1e-12
T_MAX = 4.0


def _rhs(p: sb.BipedParams):
    def rhs(t: float, x: np.ndarray) -> list[float]:
        t1, t2, d1, d2 = (float(v) for v in x)
        M11, M12, M22, h1, h2 = sb.dynamics_scalar(p, t1, t2, d1, d2)
        det = M11 * M22 - M12 * M12
        return [d1, d2, (-M22 * h1 + M12 * h2) / det, (M12 * h1 - M11 * h2) / det]

    return rhs


def _armed(t, x):
    return min(x[0], -(x[0] + x[1]))


_armed.terminal = True
_armed.direction = 1


def _strike(t, x):
    return x[0] + x[1]


_strike.terminal = True
_strike.direction = 1


def _fallen(t, x):
    return x[0] - (math.pi / 2 - 0.1) if x[0] > 0 else -x[0] - (math.pi / 2 - 0.1)


_fallen.terminal = True
_fallen.direction = 1


@dataclass(frozen=True)
class PassiveStep:
    """One passive step: post-impact section state of the next step and the step time (s)."""

    z_next: np.ndarray  # (phi, theta1dot+, theta2dot+)
    step_time: float
    theta_minus: np.ndarray
    thetadot_minus: np.ndarray


def post_impact_state(z: np.ndarray) -> np.ndarray:
    """x+ = [-phi, phi, theta1dot+, theta2dot+]."""
    phi, w1, w2 = z
    return np.array([-phi, phi, w1, w2])


def step(p: sb.BipedParams, z: np.ndarray) -> PassiveStep:
    """Integrate one passive stance from section state z to the next heel strike and impact."""
    x0 = post_impact_state(np.asarray(z, dtype=float))
    rhs = _rhs(p)
    s1 = solve_ivp(
        rhs, (0.0, T_MAX), x0, method="DOP853", rtol=RTOL, atol=ATOL, events=(_armed, _fallen)
    )
    if not s1.t_events[0].size:
        raise StepMapError("the swing foot never gets ahead of the hip and above the ground")
    t1 = float(s1.t_events[0][0])
    s2 = solve_ivp(
        rhs,
        (t1, t1 + T_MAX),
        s1.y_events[0][0],
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        events=(_strike, _fallen),
    )
    if not s2.t_events[0].size:
        raise StepMapError("no heel strike (the walker falls)")
    xm = s2.y_events[0][0]
    phi = 0.5 * (xm[0] - xm[1])
    th_m = np.array([phi, -phi])
    Xi = sb.impact_map(p, hip_locked=False, theta_minus=th_m)
    w_plus = Xi @ xm[2:]
    return PassiveStep(
        np.array([phi, w_plus[0], w_plus[1]]), float(s2.t_events[0][0]), th_m, xm[2:].copy()
    )


@dataclass(frozen=True)
class PassiveGait:
    """Fixed point z* = (phi, theta1dot+, theta2dot+) (rad, rad/s), period (s), eigenvalues."""

    z: np.ndarray
    period: float
    eigenvalues: np.ndarray
    residual: float

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.eigenvalues)) < 1.0)


def fixed_point(
    p: sb.BipedParams, z_guess: np.ndarray, settle: int = 0, delta: float = 1e-6
) -> PassiveGait:
    """Solve P(z) = z (scipy.optimize.root, MINPACK hybrid Powell, from z_guess, optionally
    after ``settle`` plain iterations), then the eigenvalues of the finite-difference Jacobian
    of P at z*."""
    z = np.asarray(z_guess, dtype=float)
    for _ in range(settle):
        z = step(p, z).z_next

    def res(zz: np.ndarray) -> np.ndarray:
        return step(p, zz).z_next - zz

    sol = root(res, z, method="hybr", options={"xtol": 1e-12})
    if not sol.success:
        raise StepMapError(f"no passive fixed point found: {sol.message}")
    zs = sol.x
    st = step(p, zs)
    J = jacobian_fd(lambda zz: step(p, zz).z_next, zs, delta)
    eig = np.linalg.eigvals(J)
    eig = eig[np.argsort(-np.abs(eig))]
    return PassiveGait(zs, st.step_time, eig, float(np.max(np.abs(st.z_next - zs))))


PASSIVE_GUESS = (0.27, 1.09, 0.38)  # (phi, stance rate, swing rate) near the 3-degree gait


def passive_start(p: sb.BipedParams) -> np.ndarray:
    """Post-impact section state (phi, rates) of the hybrid compass-gait model's fixed point
    near PASSIVE_GUESS. Raises NoGaitError without a downhill slope or a fixed point."""
    if not p.slope > 0:
        raise NoGaitError(
            f"passive walking needs a downhill slope (--param slope=...), got {p.slope:g}"
        )
    try:
        return fixed_point(p, np.array(PASSIVE_GUESS), settle=4).z
    except StepMapError as exc:
        raise NoGaitError(f"no passive gait on slope {p.slope:g} rad: {exc}") from None
