"""Reference numeric step maps of the semicircular-foot biped (scipy ``solve_ivp`` with events).

Two stance maps v+ -> v-_next (rad/s, stance-leg rates), both under exact output following
y = y_d(t) of (41) and impact at theta1 = alpha after T_set:
- ``linear``: the LTI closed loop x' = A x + B yddot_d of (40) (the "LTI plus switching rule"
  model; with the linear inertia it is exactly what the analytic Q-bar describes);
- ``nonlinear``: the zero dynamics of (36): with theta2 = theta1 - y_d, the sum of both rows of
  (36) eliminates u_H: (1^T M 1) theta1dd = (1^T M e2) yddot_d - 1^T h.
The impact is xi1 of (38)-(39) in both (the nonlinear collision). Q-bar is reported by the
paper's estimator (34)-(35) and as the finite-difference derivative at the model's own fixed point.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.numerics import (
    StepMapError,
    fixed_point_scalar,
    iterate_stance_map,
    qbar_finite_difference,
    qbar_mean_first,
)
from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory import semicircular_biped_energy as sb_energy

RTOL = 1e-11
ATOL = 1e-12
T_AFTER_MAX = 5.0  # s allowed after T_set to reach the impact posture


@dataclass(frozen=True)
class StanceOutcome:
    """End of one stance: pre-impact speed (rad/s), impact time since the last impact (s)."""

    vminus: float
    t_impact: float


def _linear_rhs(p: sb.BipedParams, tset: float):
    A, B = sb.closed_loop(p)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return A @ x + B * sb.ydd_desired(p.alpha, tset, t)

    return rhs


def _nonlinear_rhs(p: sb.BipedParams, tset: float):
    alpha = p.alpha

    def rhs(t: float, z: np.ndarray) -> list[float]:
        th1, th1d = float(z[0]), float(z[1])
        y = sb.y_desired(alpha, tset, t)
        yd = sb.yd_desired(alpha, tset, t)
        ydd = sb.ydd_desired(alpha, tset, t)
        M11, M12, M22, h1, h2 = sb.dynamics_scalar(p, th1, th1 - y, th1d, th1d - yd)
        # (1^T M 1) th1dd = (1^T M e2) yddot_d - 1^T h
        th1dd = ((M12 + M22) * ydd - (h1 + h2)) / (M11 + 2 * M12 + M22)
        return [th1d, th1dd]

    return rhs


def stance(
    p: sb.BipedParams, tset: float, vplus: float, model: str = "nonlinear", dense: bool = False
):
    """Integrate one stance from theta = [-alpha, alpha], thetadot = vplus [1, 1].

    Returns StanceOutcome (and the solve_ivp solutions if ``dense``). Raises StepMapError
    when the posture theta1 = alpha is passed before T_set or never reached afterwards.
    """
    if model == "linear":
        rhs = _linear_rhs(p, tset)
        x0 = np.array([-p.alpha, p.alpha, vplus, vplus])
        i_th, i_v = 0, 2
    elif model == "nonlinear":
        rhs = _nonlinear_rhs(p, tset)
        x0 = np.array([-p.alpha, vplus])
        i_th, i_v = 0, 1
    else:
        raise ValueError(model)

    def passed(t, x):
        return x[i_th] - p.alpha

    passed.terminal = True
    passed.direction = 1

    def fell(t, x):
        return x[i_th] + math.pi / 2 - p.alpha

    fell.terminal = True
    fell.direction = -1

    s1 = solve_ivp(
        rhs,
        (0.0, tset),
        x0,
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        events=(passed, fell),
        dense_output=dense,
    )
    if s1.status == 1:
        if s1.t_events[0].size:
            raise StepMapError("stance leg passes the impact angle before T_set")
        raise StepMapError("the walker falls backwards during stance")
    if not s1.success:
        raise StepMapError(f"integration failed: {s1.message}")

    def back(t, x):  # rolled back past the top of the locked potential (falls back)
        return x[i_v] + 1e-9 if x[i_th] < 0 else 1.0

    back.terminal = True
    back.direction = -1
    s2 = solve_ivp(
        rhs,
        (tset, tset + T_AFTER_MAX),
        s1.y[:, -1],
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        events=(passed, back, fell),
        dense_output=dense,
    )
    if not s2.t_events[0].size:
        raise StepMapError("the locked walker falls back before the impact posture")
    out = StanceOutcome(float(s2.y_events[0][0][i_v]), float(s2.t_events[0][0]))
    return (out, s1, s2) if dense else out


def stance_map(p: sb.BipedParams, tset: float, model: str = "nonlinear"):
    """The scalar map v+ -> v-_next."""

    def f(vplus: float) -> float:
        return stance(p, tset, vplus, model).vminus

    return f


@dataclass(frozen=True)
class ReferenceResult:
    """A numeric reference's fixed point and Q-bar at one T_set."""

    tset: float
    model: str
    valid: bool
    reason: str
    vminus_eq: float | None = None
    qbar_fd: float | None = None
    qbar_34: float | None = None  # (34)-(35), first 3 steps from v+_eq + 0.01
    period: float | None = None  # step time at the fixed point (s)
    xi1: float | None = None


def reference(
    p: sb.BipedParams,
    tset: float,
    model: str = "nonlinear",
    v_guess: float | None = None,
    delta: float = 1e-4,
    paper_perturbation: float = 0.01,
) -> ReferenceResult:
    """Fixed point (secant on P(v) - v), finite-difference and (34)-(35) Q-bar of one model."""
    xi1 = sb.xi1_impulse(p)
    smap = stance_map(p, tset, model)

    def ret(vminus: float) -> float:
        return smap(xi1 * vminus)

    if v_guess is None:
        guess = sb_energy.predict(p, tset, "linear" if model == "linear" else "paper").vminus_eq
        v_guess = guess if guess else 1.0
    try:
        try:
            v_eq = fixed_point_scalar(ret, v_guess).value
        except StepMapError:
            v_eq = _iterate_to_fixed_point(ret, v_guess)
        vplus_eq = xi1 * v_eq
        q_fd = qbar_finite_difference(smap, vplus_eq, delta)
        period = stance(p, tset, vplus_eq, model).t_impact
    except StepMapError as exc:
        return ReferenceResult(tset, model, False, str(exc), xi1=xi1)
    try:  # the paper's finite perturbation can leave the basin near the gait's edge
        vp, vm = iterate_stance_map(smap, xi1, vplus_eq + paper_perturbation, 3)
        q_paper = qbar_mean_first(vp, vm, vplus_eq, v_eq)
    except StepMapError:
        q_paper = None
    return ReferenceResult(tset, model, True, "", v_eq, q_fd, q_paper, period, xi1)


def _iterate_to_fixed_point(ret, v: float, steps: int = 200, tol: float = 1e-13) -> float:
    """Walk the return map (the gait is attracting inside its range) when the secant search
    strays into speeds without a gait; raises StepMapError if the walk itself fails."""
    for _ in range(steps):
        nxt = ret(v)
        if abs(nxt - v) <= tol * max(1.0, abs(v)):
            return nxt
        v = nxt
    raise StepMapError(f"return map did not settle in {steps} steps")


def energy_trace(
    p: sb.BipedParams,
    tset: float,
    vminus0: float,
    steps: int,
    model: str = "nonlinear",
    samples_per_step: int = 200,
) -> dict[str, list]:
    """Fig. 7: total mechanical energy (nonlinear) or E(x) of (8) (linear) over a few steps.

    Starts just after an impact with pre-impact speed vminus0; returns time (s), energy (J).
    """
    xi1 = sb.xi1_impulse(p)
    M0, G0 = sb.linearization(p)
    pmax = sb.potential(p.with_(slope=0.0), np.zeros(2))
    t_all: list[float] = []
    e_all: list[float] = []
    t_off = 0.0
    v = vminus0
    for _ in range(steps):
        _, s1, s2 = stance(p, tset, xi1 * v, model, dense=True)
        t_end = float(s2.t_events[0][0])
        ts = np.linspace(0.0, t_end, samples_per_step)
        for t in ts:
            sol = s1 if t <= tset else s2
            x = sol.sol(t)
            if model == "linear":
                e = pmax + 0.5 * x[:2] @ G0 @ x[:2] + 0.5 * x[2:] @ M0 @ x[2:]
            else:
                y = sb.y_desired(p.alpha, tset, t)
                yd = sb.yd_desired(p.alpha, tset, t)
                th = np.array([x[0], x[0] - y])
                thd = np.array([x[1], x[1] - yd])
                e = sb.energy(p, th, thd)
            t_all.append(t_off + float(t))
            e_all.append(float(e))
        v = float(s2.y_events[0][0][2 if model == "linear" else 1])
        t_off += t_end
    return {"time": t_all, "energy": e_all}


@dataclass(frozen=True)
class ContactDemand:
    """Ground reaction on the stance foot over one stance of the nonlinear model.

    min_normal: smallest normal force (N; <= 0 means the foot would lift off: unilateral
    contact violated); max_friction_ratio: largest |F_tangential| / F_normal (the friction
    coefficient the gait needs).
    """

    min_normal: float
    max_friction_ratio: float


def contact_demand(
    p: sb.BipedParams, tset: float, vplus: float, samples: int = 400
) -> ContactDemand:
    """Ground reaction F = sum m_i (a_i - g) along a nonlinear stance (exact output following;
    point masses, so the legs' own inertia J adds no force), at ``samples`` instants."""
    _, s1, s2 = stance(p, tset, vplus, "nonlinear", dense=True)
    t_end = float(s2.t_events[0][0])
    rhs = _nonlinear_rhs(p, tset)
    g = sb.gravity_vector(p)
    fmin, ratio = math.inf, 0.0
    for t in np.linspace(0.0, t_end, samples):
        z = (s1 if t <= tset else s2).sol(t)
        th1dd = rhs(t, z)[1]
        y = sb.y_desired(p.alpha, tset, t)
        yd = sb.yd_desired(p.alpha, tset, t)
        ydd = sb.ydd_desired(p.alpha, tset, t)
        th = np.array([z[0], z[0] - y])
        thd = np.array([z[1], z[1] - yd])
        thdd = np.array([th1dd, th1dd - ydd])
        force = np.zeros(2)
        for mass, J, (H0, H1) in sb._mass_jacobians(p, th):
            acc = J @ thdd + (H0 * thd[0] + H1 * thd[1]) @ thd
            force += mass * (acc - g)
        fmin = min(fmin, float(force[1]))
        if force[1] > 0:
            ratio = max(ratio, abs(float(force[0])) / float(force[1]))
        else:
            ratio = math.inf
    return ContactDemand(fmin, ratio)


@functools.lru_cache(maxsize=64)
def start_vminus(p: sb.BipedParams, tset: float) -> float:
    """Pre-impact speed to start a rollout from (rad/s): the nonlinear reference's own fixed
    point (cached per process: a sweep's cases share a few T_set values; ~0.3 s each).
    Raises NoGaitError (one line, with the reason) when the analytic model or the nonlinear
    reference has no gait at this T_set."""
    a = sb_energy.predict(p, tset, "paper")
    if not a.valid:
        raise NoGaitError(f"no biped gait at T_set = {tset:g} s: {a.reason}")
    nl = reference(p, tset, "nonlinear", v_guess=a.vminus_eq)
    if not nl.valid:
        raise NoGaitError(f"no biped gait at T_set = {tset:g} s (nonlinear model): {nl.reason}")
    return float(nl.vminus_eq)
