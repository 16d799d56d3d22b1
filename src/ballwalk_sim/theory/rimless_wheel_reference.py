"""Reference numeric step maps of the rimless wheel with torso (scipy ``solve_ivp`` with events,
not MuJoCo): the linear model (13) and the nonlinear model (1) under exact output following,
the latter with an optional round foot (radius r, centre at l - r from the hub), a wheel inertia
J about the hub and a ground slope, so that MuJoCo can be compared with a model of exactly what
it simulates; the passive wheel; the contact demand; and the start speed of a rollout.

F. Asano, "Stability Analysis Method Independent of Numerical Integration for Limit Cycle
Walking with Constraint on Impact Posture", sections II-IV.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad, solve_ivp

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.numerics import (
    StepMapError,
    fixed_point_scalar,
    iterate_stance_map,
    qbar_finite_difference,
    qbar_mean_first,
)
from ballwalk_sim.resources import cache_dir
from ballwalk_sim.theory.rimless_wheel import (
    WheelParams,
    analytic,
    desired_output,
    omega_hat,
    rbar,
    total_inertia,
)

# --- reference numeric step maps (solve_ivp with events) --------------------------------


@dataclass(frozen=True)
class StanceResult:
    """One simulated stance: pre-impact speed at the next impact and the stance duration."""

    vminus: float
    period: float


class StanceModel:
    """Closed-loop stance dynamics theta1'' = f(t, theta1, theta1') of one reference model."""

    def __init__(self, p: WheelParams, tset: float, linear: bool, passive: bool = False):
        self.p, self.tset, self.linear, self.passive = p, tset, linear, passive
        self.r = p.foot_radius
        self.d = p.l - p.foot_radius
        self.J = p.wheel_inertia + (p.I if passive else 0.0)
        self.Ic = 0.0 if passive else p.I  # torso inertia on the output-following channel
        self.w2 = omega_hat(p) ** 2
        self.b = p.I / total_inertia(p)

    def m11(self, th: float) -> float:
        """Wheel+hub inertia about the rolling contact (kg m^2)."""
        p, r, d = self.p, self.r, self.d
        return p.M * (r * r + d * d + 2 * r * d * math.cos(th)) + self.J

    def accel(self, t: float, th: float, om: float) -> float:
        p = self.p
        ydd = 0.0 if self.passive else desired_output(t, p.alpha, self.tset)[2]
        if self.linear:
            return self.w2 * th + self.b * ydd  # eq. (12)
        r, d, g, s = self.r, self.d, p.g, p.slope
        # h1 = (1/2) dm11/dth om^2 + dV/dth; V = M g (cos(s) z - sin(s) x), rolling round foot
        dm = -2 * p.M * r * d * math.sin(th)
        dV = p.M * g * (-math.cos(s) * d * math.sin(th) - math.sin(s) * (r + d * math.cos(th)))
        h1 = 0.5 * dm * om * om + dV
        # (m11 + I) th'' + h1 = I y_d'' (torso channel eliminated with y = y_d), eq. (1)
        return (self.Ic * ydd - h1) / (self.m11(th) + self.Ic)

    def rbar(self) -> float:
        """Impact ratio with the torso locked, angular momentum about the new contact."""
        if self.linear:
            return rbar(self.p)
        return nonlinear_rbar(self.p)


def nonlinear_rbar(p: WheelParams) -> float:
    """R-bar of the round-foot wheel with hub inertia J and locked torso I (eq. (5) generalised).

    Conservation of angular momentum about the new contact point:
    R = [M((r + d c)^2 - d^2 s^2) + J + I] / [M((r + d c)^2 + d^2 s^2) + J + I],
    c = cos(alpha/2), s = sin(alpha/2), d = l - r. Reduces to eq. (5) for r = J = 0.
    """
    r, d = p.foot_radius, p.l - p.foot_radius
    c, s = math.cos(p.alpha / 2), math.sin(p.alpha / 2)
    Jt = p.wheel_inertia + p.I
    num = p.M * ((r + d * c) ** 2 - (d * s) ** 2) + Jt
    den = p.M * ((r + d * c) ** 2 + (d * s) ** 2) + Jt
    return num / den


def simulate_stance(
    model: StanceModel,
    vplus: float,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    t_max: float = 20.0,
    dense: bool = False,
):
    """Integrate one stance from theta1 = -alpha/2 with speed v+ to the next impact posture.

    Returns the StanceResult; with ``dense`` also the solve_ivp solutions of the stance (its
    pieces before and after T_set, with dense output ``sol``). Raises StepMapError on early
    impact (before T_set), falling back, or no impact in t_max.
    """
    h = model.p.alpha / 2
    T = 0.0 if model.passive else model.tset

    def rhs(t, x):
        return [x[1], model.accel(t, x[0], x[1])]

    def hit(t, x):
        return x[0] - h

    hit.terminal, hit.direction = True, 1.0

    def back(t, x):
        return x[0] + h

    back.terminal, back.direction = True, -1.0
    x0 = [-h, vplus]
    t0 = 0.0
    opts = {"method": "DOP853", "rtol": rtol, "atol": atol, "events": (hit, back)}
    pieces = []
    if T > 0:
        sol = solve_ivp(rhs, (0.0, T), x0, dense_output=dense, **opts)
        if sol.status == 1:
            if sol.t_events[0].size:
                raise StepMapError("impact posture reached before T_set")
            raise StepMapError("wheel falls back during the stance")
        x0, t0 = sol.y[:, -1], T
        pieces.append(sol)
    sol = solve_ivp(rhs, (t0, t0 + t_max), x0, dense_output=dense, **opts)
    if sol.status != 1 or not sol.t_events[0].size:
        raise StepMapError("the impact posture is not reached (falls back)")
    result = StanceResult(float(sol.y_events[0][0][1]), float(sol.t_events[0][0]))
    return (result, [*pieces, sol]) if dense else result


@dataclass(frozen=True)
class NumericPrediction:
    """A reference model's fixed point and Q-bar by (34)-(35) and by finite differences."""

    tset: float
    valid: bool
    reason: str
    rbar: float
    vminus_eq: float | None
    vplus_eq: float | None
    qbar_fd: float | None
    qbar_34: float | None
    step_period: float | None


def numeric(
    p: WheelParams,
    tset: float,
    linear: bool,
    passive: bool = False,
    v_guess: float | None = None,
    delta: float = 1e-4,
    perturbation: float = 0.01,
    rtol: float = 1e-11,
) -> NumericPrediction:
    """Fixed point and Q-bar of the linear model (13) or the nonlinear model (1), numerically.

    The fixed point is the model's own (never the analytic one); Q-bar by finite
    differences of v+ -> v-_next at it, and the paper's (34)-(35) started from
    v+_eq + ``perturbation`` (the paper uses 0.01 rad/s).
    """
    model = StanceModel(p, tset, linear, passive)
    R = model.rbar()

    def stance(v: float) -> float:
        return simulate_stance(model, v, rtol=rtol).vminus

    def fail(reason: str) -> NumericPrediction:
        return NumericPrediction(tset, False, reason, R, None, None, None, None, None)

    if v_guess is None:
        if passive:
            v_guess = passive_fixed_point(p)
        else:
            a = analytic(p, tset)
            v_guess = a.vminus_eq if a.vminus_eq else 1.0
    try:
        fp = fixed_point_scalar(lambda vm: stance(R * vm), v_guess, tol=1e-13)
    except StepMapError as exc:
        return fail(str(exc))
    vm = fp.value
    vp = R * vm
    try:
        q_fd = qbar_finite_difference(stance, vp, delta)
        vps, vms = iterate_stance_map(stance, R, vp + perturbation, 3)
        q34 = qbar_mean_first(vps, vms, vp, vm, 3)
        period = simulate_stance(model, vp, rtol=rtol).period
    except StepMapError as exc:
        return fail(str(exc))
    return NumericPrediction(tset, True, "", R, vm, vp, q_fd, q34, period)


def stance_map(p: WheelParams, tset: float, linear: bool, passive: bool = False):
    """The stance map v+ -> v-_next of a reference model (a callable), and its R-bar."""
    model = StanceModel(p, tset, linear, passive)
    return (lambda v: simulate_stance(model, v).vminus), model.rbar()


# --- passive rimless wheel (torso welded, u = 0, on a slope) ------------------------------


def passive_fixed_point(p: WheelParams) -> float:
    """Closed-form pre-impact speed of the passive rimless wheel on slope ``p.slope`` (rad/s).

    Torso welded: the hub inertia J + I enters both the impact factor (``nonlinear_rbar``)
    and the kinetic energy. Energy balance over one stance (round foot of radius r: the hub
    advances r alpha + 2 d sin(alpha/2) along the floor and returns to the same height):
    (1/2) m11(alpha/2) v-^2 (1 - R^2) = M g sin(slope) (r alpha + 2 d sin(alpha/2)).
    For r = 0: v- = sqrt(4 M g l sin(alpha/2) sin(slope) / (I' (1 - R^2))), I' = M l^2 + J + I.
    """
    if not p.slope > 0:
        raise ValueError("passive walking needs a positive (downhill) slope")
    r, d = p.foot_radius, p.l - p.foot_radius
    R = nonlinear_rbar(p)
    m_imp = p.M * (r * r + d * d + 2 * r * d * math.cos(p.alpha / 2)) + p.wheel_inertia + p.I
    work = p.M * p.g * math.sin(p.slope) * (r * p.alpha + 2 * d * math.sin(p.alpha / 2))
    return math.sqrt(2 * work / (m_imp * (1 - R * R)))


def coefficients_by_quadrature(p: WheelParams, tset: float) -> tuple[float, float]:
    """(C1, C0) of eq. (27) by nested adaptive quadrature, independent of the exponential.

    theta1(s) by variation of constants for eq. (12):
    theta1 = -h cosh(w s) + (v+/w) sinh(w s) + (b/w) int_0^s sinh(w (s - tau)) y_d''(tau) dtau,
    and J = int_0^T y_d'(s) theta1(s) ds by ``scipy.integrate.quad``; Delta E = -I w^2 J.
    """

    w = omega_hat(p)
    h = p.alpha / 2
    b = p.I / total_inertia(p)
    R = rbar(p)

    def ydot(s: float) -> float:
        return desired_output(s, p.alpha, tset)[1]

    def forced(s: float) -> float:
        val, _ = quad(
            lambda tau: math.sinh(w * (s - tau)) * desired_output(tau, p.alpha, tset)[2],
            0.0,
            s,
            epsabs=0.0,
            epsrel=1e-13,
            limit=200,
        )
        return b / w * val

    opts = dict(epsabs=0.0, epsrel=1e-13, limit=200)
    j1, _ = quad(lambda s: ydot(s) * math.sinh(w * s) / w, 0.0, tset, **opts)
    j0a, _ = quad(lambda s: ydot(s) * (-h * math.cosh(w * s)), 0.0, tset, **opts)
    j0b, _ = quad(lambda s: ydot(s) * forced(s), 0.0, tset, **opts)
    k = p.I * w * w
    return k * R * j1, k * (j0a + j0b)


def contact_demand(p: WheelParams, tset: float, vplus: float, n: int = 400) -> tuple[float, float]:
    """(min normal force N, max friction ratio |F_t / F_n|) over one nonlinear stance.

    Limits outside the paper's model (it pins the stance foot): a negative normal force
    means the foot would lift off; the friction ratio is the friction coefficient the stance
    needs. The ground reaction is M times the hub acceleration plus its weight (the torso's
    centre of mass is at the hub; level ground or the slope's tilted gravity).
    """
    model = StanceModel(p, tset, linear=False)
    h = p.alpha / 2

    def rhs(t, x):
        return [x[1], model.accel(t, x[0], x[1])]

    def hit(t, x):
        return x[0] - h

    hit.terminal, hit.direction = True, 1.0
    sol = solve_ivp(
        rhs,
        (0.0, 20.0),
        [-h, vplus],
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        events=hit,
        dense_output=True,
    )
    ts = np.linspace(0.0, sol.t[-1], n)
    th, om = sol.sol(ts)
    acc = np.array([model.accel(t, a, b) for t, a, b in zip(ts, th, om)])
    r, d = model.r, model.d
    xdd = acc * (r + d * np.cos(th)) - d * np.sin(th) * om**2
    zdd = -d * (np.sin(th) * acc + np.cos(th) * om**2)
    gx, gz = p.g * math.sin(p.slope), -p.g * math.cos(p.slope)
    fx, fz = p.M * (xdd - gx), p.M * (zdd - gz)
    return float(fz.min()), float(np.max(np.abs(fx / fz)))


# --- the gait a rollout starts on ------------------------------------------------------------


# version of the start speeds on disk: bump when analytic(), numeric() or start_speed change
# what they return for the same inputs (an entry of another version is never read)
START_CACHE_VERSION = "rw-start-1"


@functools.lru_cache(maxsize=64)
def start_speed(p: WheelParams, tset: float, passive: bool = False) -> float:
    """Post-impact speed to start from (rad/s): the nonlinear reference's own fixed point of
    the given (nominal) geometry; passive: the closed-form passive fixed point times R-bar.
    Cached per process and on disk (``resources.cache_dir('rimless_start')``, off with
    ``BALLWALK_CACHE=off``): a sweep's cases share a few T_set values, ~0.3 s each, and its
    worker processes would each compute them.

    Raises NoGaitError (one line, with the reason) when there is no gait (not cached).
    """
    if passive:
        if not p.slope > 0:
            raise NoGaitError(
                f"passive walking needs a downhill slope (--param slope=...), got {p.slope}"
            )
        return nonlinear_rbar(p) * passive_fixed_point(p)
    folder = cache_dir("rimless_start")
    text = repr((START_CACHE_VERSION, p, float(tset)))
    path = folder / f"{hashlib.sha256(text.encode()).hexdigest()[:32]}.json" if folder else None
    if path is not None and path.is_file():
        try:
            entry = json.loads(path.read_text())
            if entry.get("key") == text:
                return float(entry["vplus"])
        except (OSError, ValueError, KeyError, TypeError):
            pass  # unreadable: recomputed and overwritten
    vplus = _start_speed(p, tset)
    if path is not None:
        try:
            write_json_atomic(path, {"key": text, "vplus": vplus})
        except OSError:
            pass
    return vplus


def _start_speed(p: WheelParams, tset: float) -> float:
    """start_speed's computation (actuated wheel)."""
    # the existence of the simulated gait is decided by the model of what MuJoCo simulates
    # (nonlinear, MJCF geometry); the paper's analytic verdict is quoted when it agrees
    a = analytic(p, tset)
    ref = numeric(p, tset, linear=False, v_guess=a.vminus_eq or 1.0)
    if not ref.valid or ref.vplus_eq is None:
        why = ref.reason if a.valid else f"{a.reason}; nonlinear reference: {ref.reason}"
        raise NoGaitError(f"no gait at T_set = {tset:g} s: {why}")
    return float(ref.vplus_eq)
