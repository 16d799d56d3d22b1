"""Cyclic gait (33) on the rigid NONLINEAR single-support model (plan_model = "nonlinear").

Same problem as ``gait.GaitProblem`` (E = e_CoM (24) + e_state (29), collision model (27) with
the same cones and qc-/impulse bounds, speed (32), box bounds, sole (31) with the same margin),
with one change, stated wherever a result uses it: the support leg's step x0 -> x(T) and the
theta1 path of (31) come from the nonlinear model (``nonlinear_flow``: u = -K x with the
nominal K, zero-order hold at the control period, as the MuJoCo loop applies it) instead of the
linear Phi(t) x0. (31) is imposed at every control instant. Exact x0-derivatives of the flow by
complex steps; the Gauss-Newton/SQP solver of ``gait`` is reused unchanged.

Starts and continuation: the lowest-energy exact optimum of the bounded linear plan, carried
onto the nonlinear model by a homotopy in the step model ((1 - s) linear + s nonlinear, s from
0 to 1, ``continue_to_nonlinear``); the plan records the largest s with an exact gait.
Optional deviation from the paper's x0 box (``rate_box``, and box "sole"), labelled in the
plan's stats. The energy of an optimum stays the linear torque Gramian's x0^T W x0 (ranking).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ballwalk_sim.theory.ball_walker.contact_forces import contact_forces
from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.gait import (
    GaitPlan,
    GaitProblem,
    Optimum,
    assemble_plan,
    with_realizability,
)
from ballwalk_sim.theory.ball_walker.gait_sqp import ineq_jacobian, random_starts
from ballwalk_sim.theory.ball_walker.gait_statistics import plan_statistics
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition
from ballwalk_sim.theory.ball_walker.nonlinear_flow import StepFlow, complex_step_points, step_flow
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

FLOW_CACHE = 6  # nonlinear steps kept per problem (by x0)
SUBSTEPS = 1  # RK4 steps per control period (1 ms): end-state error ~7e-8 vs 8 substeps


class NonlinearGaitProblem(GaitProblem):
    """(33) with the nonlinear single-support step in place of Phi(T) (see module doc)."""

    def __init__(
        self,
        p: BallWalkerParams,
        spec: BallWalkerSpec,
        speed: float,
        T: float,
        bounded: bool,
        box: str = "auto",
        substeps: int = SUBSTEPS,
        rate_box: float | None = None,
        blend: float = 1.0,
        sole_margin: float | None = None,
    ) -> None:
        super().__init__(p, spec, speed, T, bounded, box, "gn")
        if rate_box is not None:  # |theta0dot|, |theta1dot|, |theta2dot| <= rate_box (rad/s)
            self.lo[4:7], self.hi[4:7] = -float(rate_box), float(rate_box)
        if sole_margin is not None:  # centre-of-pressure margin inside both sole limits (rad)
            set_sole_margin(self, sole_margin)
        self.period = float(spec.walk.control_period)
        self.lm = linear_model(p)
        self.substeps = int(substeps)
        self._flows: dict[bytes, StepFlow] = {}  # the last FLOW_CACHE steps, by x0
        # homotopy parameter s: the step is (1 - s) linear + s nonlinear (1 = nonlinear model)
        self.blend = float(blend)
        n = round(T / self.period)
        self._theta1_lin = np.array(
            [
                closed_loop_transition(self.lm.A, self.lm.B, self.K, k * self.period)[1]
                for k in range(n + 1)
            ]
        )

    def set_blend(self, s: float) -> None:
        """Homotopy parameter s in [0, 1] (1 = the nonlinear model); clears the caches."""
        self.blend = float(s)
        self._flows = {}
        self._cache_key = None
        self._force_key = None

    # -- the nonlinear step -----------------------------------------------------------------
    def flow(self, x0: np.ndarray, deriv: bool = False) -> StepFlow:
        """The nonlinear step from x0 with its x0-derivatives (``deriv`` is accepted for the
        callers' intent: the complex-step batch costs about what one real step costs, 0.3 s,
        so every step is computed with derivatives and the last FLOW_CACHE are kept: the
        Gauss-Newton line search returns to its base point and trial points repeatedly)."""
        x0 = np.asarray(x0, float)
        key = x0.tobytes()
        f = self._flows.get(key)
        if f is not None:
            return f
        f = step_flow(self.p, self.K, x0, self.T, self.period, self.substeps, True)
        s = self.blend
        if s != 1.0:
            X = f.traj[0]
            f = StepFlow(
                f.x0,
                (1 - s) * (self.Phi @ x0) + s * f.xf,
                (1 - s) * self.Phi + s * f.dxf,
                (1 - s) * (self._theta1_lin @ x0) + s * f.theta1,
                (1 - s) * self._theta1_lin + s * f.dtheta1,
                (1 - s) * np.einsum("kij,bj->kbi", self.Phi_k, X) + s * f.traj,
            )
        if len(self._flows) >= FLOW_CACHE:
            self._flows.pop(next(iter(self._flows)))
        self._flows[key] = f
        return f

    def end_state(self, x0: np.ndarray) -> np.ndarray:
        return self.flow(x0).xf

    def step_states(self, x0: np.ndarray) -> np.ndarray:
        return np.real(self.flow(x0).traj[:, 0])

    def force_path(self, x0: np.ndarray, deriv: bool = False) -> tuple[np.ndarray, Any]:
        """The rigid model's contact forces along the (blended) nonlinear step's states at the
        control instants, u = -K x (zero-order hold: the force just after each update)."""
        traj = self.flow(np.asarray(x0, float), deriv).traj
        F = contact_forces(self.p, traj, -(traj @ self.K.T))
        return self._split(F, deriv)

    def theta1_path(self, x0: np.ndarray) -> np.ndarray:
        return self.flow(x0).theta1

    def speed_residual(self, x0: np.ndarray) -> float:
        return float(self.flow(x0).xf[0] - x0[0] - self.speed * self.T)

    # -- NLP pieces (overrides of the linear ones) ------------------------------------------
    def _step_points(self, x0: np.ndarray, deriv: bool) -> tuple[np.ndarray, np.ndarray]:
        """End-of-step states from the nonlinear step; their x0-derivatives (exact, from the
        flow's Jacobian) enter as the complex-step directions of the collision build."""
        f = self.flow(x0, deriv)
        if not deriv:
            return x0[None, :], f.xf[None, :]
        return complex_step_points(x0), complex_step_points(f.xf, f.dxf.T)

    def residual(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x0, z = v[:8], self.D * v[8:]
        f = self.flow(x0, deriv=True)
        p0, J0 = self._com(x0[:4])
        pf, Jf = self._com(f.xf[:4])
        sw = np.sqrt(self.spec.gait.w_p)
        r = np.concatenate([sw * (pf - p0), self.P @ z - x0[4:]])
        J = np.zeros((6, 34))
        J[:2, :8] = sw * (Jf @ f.dxf[:4])
        J[:2, :4] -= sw * J0
        J[2:, 4:8] = -np.eye(4)
        J[2:, 8:] = self.P * self.D
        return r, J

    def objective(self, v: np.ndarray) -> tuple[float, np.ndarray]:
        r, J = self.residual(v)
        return 0.5 * float(r @ r), J.T @ r

    def eq(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0)
        return np.concatenate([pc["Q"] @ z - pc["b"], [self.speed_residual(x0)]])

    def eq_jac(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0, deriv=True)
        J = np.zeros((24, 34))
        J[:23, :8] = (pc["dQ"] @ z - pc["db"]).T
        J[:23, 8:] = pc["Q"] * self.D
        J[23, :8] = self.flow(x0, deriv=True).dxf[0] - np.eye(8)[0]
        return J

    def ineq(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0)
        th1 = self.theta1_path(x0)
        g = self.force_rows(x0)[0]
        return np.concatenate([pc["C"] @ z - pc["d"], g, th1 - self.t1_lo, self.t1_hi - th1])

    def ineq_jac(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0, deriv=True)
        dth = self.flow(x0, deriv=True).dtheta1
        return ineq_jacobian(pc, z, self.D, self.force_rows(x0, deriv=True)[1], dth)

    def solve_warm(self, x: np.ndarray, start: int = -1) -> Optimum:
        """One local solve of the problem as configured (realizability included when on)
        from x used as given (a warm start from a neighbouring problem's optimum)."""
        return self._solve_from(x, start, project=False)

    def project_start(self, x: np.ndarray) -> np.ndarray:
        """Starts are used as given (clipped to the box): the linear optima, or random draws
        (the linear projection's sole and speed rows do not hold for the nonlinear step)."""
        return np.clip(np.asarray(x, float), self.lo, self.hi)


def set_sole_margin(problem: GaitProblem, margin: float) -> None:
    """(31) tightened: the contact point's theta1 stays ``margin`` (rad) inside both sole
    limits over the whole step."""
    lo1, hi1 = problem.p.theta1_limits
    if not 0.0 <= margin < 0.5 * (hi1 - lo1):
        raise ValueError(f"sole margin must be in [0, {0.5 * (hi1 - lo1):.3g}) rad, got {margin}")
    problem.t1_lo, problem.t1_hi = lo1 + float(margin), hi1 - float(margin)


SOLE_MARGIN = 0.03  # rad, default --sole-margin of the nonlinear plan (MuJoCo adds ~0.01 rad)
HOMOTOPY_DS = 0.25  # first blend step of the linear -> nonlinear continuation
HOMOTOPY_DS_MIN = 0.05  # the continuation stops when the blend step falls below this


def continue_to_nonlinear(
    problem: NonlinearGaitProblem, x_linear: np.ndarray, start: int = -1
) -> tuple[Optimum, float]:
    """Homotopy from an exact linear optimum to the nonlinear model: the step is blended,
    (1 - s) Phi(T) x0 + s F(x0) (theta1 path likewise), s raised from 0 to 1, each solve
    started from the last exact gait; a failed step is halved down to HOMOTOPY_DS_MIN.

    Returns the optimum at s = 1 (exact, or the non-exact point reached from the last exact
    gait) and s_exact, the largest blend with an exact gait (1.0 when the continuation made
    it; 0.0 when none beyond the linear start)."""
    x, s, ds = np.asarray(x_linear, float), 0.0, HOMOTOPY_DS
    while s < 1.0 and ds >= HOMOTOPY_DS_MIN:
        problem.set_blend(min(1.0, s + ds))
        o = problem.solve_from(x, start)
        if o.exact:
            s, x = problem.blend, o.x0
        else:
            ds *= 0.5
    problem.set_blend(1.0)
    return problem.solve_from(x, start), s


def plan_gait_nonlinear(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    speed: float,
    step_time: float,
    starts_x0: list[np.ndarray],
    bounded: bool = True,
    box: str = "auto",
    rate_box: float | None = None,
    sole_margin: float = SOLE_MARGIN,
    continuation: bool = True,
) -> GaitPlan:
    """Solve (33) on the nonlinear model by continuation (``continue_to_nonlinear``) from each
    given exact linear optimum (``continuation`` False: one solve on the nonlinear model from
    each given start, a committed warm start of ``plan_starts``). Single process. stats:
    plan_model, box, rate_box, sole_margin, the largest blend with an exact gait per start
    (homotopy_s_exact; 1.0 for a direct solve), the sole margin the best gait achieves
    (sole_margin_achieved, rad) and its realizability."""
    t0 = time.perf_counter()
    problem = NonlinearGaitProblem(
        p,
        spec,
        float(speed),
        float(step_time),
        bounded,
        box,
        rate_box=rate_box,
        sole_margin=sole_margin,
    )
    if continuation:
        runs = [continue_to_nonlinear(problem, x, i) for i, x in enumerate(starts_x0)]
    else:
        runs = [(problem.solve_warm(x, i), 1.0) for i, x in enumerate(starts_x0)]
    optima: list[Optimum] = [o for o, _ in runs]
    stats = {
        **plan_statistics(optima),
        "plan_model": "nonlinear",
        "box": box,
        "rate_box": rate_box,
        "sole_margin": sole_margin,
        "homotopy_s_exact": [s for _, s in runs],
        "start": "continuation" if continuation else "committed warm start",
    }
    best_cost = min((o.cost for o in optima), default=np.inf)
    no_gait = (
        f"no exact cyclic gait (E < {spec.gait.exact_tol:g}) on the nonlinear model at "
        f"speed {speed} rad/s, T = {step_time} s from {len(optima)} starts (lowest E = "
        f"{best_cost:.3g}; exact gaits end at blend s = "
        f"{max(stats['homotopy_s_exact'], default=0.0):.3g} of linear -> nonlinear)"
    )
    plan = assemble_plan(optima, stats, no_gait, t0, speed, step_time, bounded, p, spec)
    if plan.best is not None:
        th1 = problem.theta1_path(plan.best.x0)
        lo1, hi1 = p.theta1_limits
        plan.stats["sole_margin_achieved"] = float(min(th1.min() - lo1, hi1 - th1.max()))
    return with_realizability(plan, problem)


LINEAR_STARTS = 1  # distinct exact optima of the linear plan used as starts
LINEAR_RANDOM_STARTS = 40  # random starts of the linear problem with a widened box


def linear_plan_starts(linear_plan: GaitPlan, n: int = LINEAR_STARTS) -> list[np.ndarray]:
    """The ``n`` lowest-energy distinct exact optima of a linear plan (starts of the
    continuation onto the nonlinear model)."""
    return _lowest_distinct([o for o in linear_plan.optima if o.exact], n)


def _lowest_distinct(optima: list[Optimum], n: int) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for o in sorted(optima, key=lambda o: o.energy):
        if not any(np.max(np.abs(o.x0 - x)) < 1e-4 for x in out):
            out.append(np.asarray(o.x0, float))
        if len(out) == n:
            break
    return out


def linear_starts_widened(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    speed: float,
    step_time: float,
    bounded: bool,
    box: str,
    rate_box: float,
    n: int = LINEAR_STARTS,
    seed: int = 0,
    sole_margin: float | None = None,
) -> list[np.ndarray]:
    """Exact optima of the LINEAR (33) with the x0 rate box widened to +-rate_box (rad/s)
    (seeded random starts, single process): the starts for a widened nonlinear plan."""
    lin = GaitProblem(p, spec, float(speed), float(step_time), bounded, box)
    lin.lo[4:7], lin.hi[4:7] = -float(rate_box), float(rate_box)
    if sole_margin is not None:
        set_sole_margin(lin, sole_margin)
    xs = random_starts(lin.lo, lin.hi, LINEAR_RANDOM_STARTS, seed)
    optima = [lin.solve_from(x, i) for i, x in enumerate(xs)]
    return _lowest_distinct([o for o in optima if o.exact], n)


def _nonlinear_key(tag: str, *parts: Any) -> str:
    """Plan-cache key of a nonlinear plan (code version, the continuation's settings, parts)."""
    import hashlib

    from ballwalk_sim.theory.ball_walker import plan_cache as pc

    text = repr(
        (
            pc.CACHE_VERSION,
            "nonlinear-5",  # 5: the compiled flow kernel (rounding-level change of every step)
            SUBSTEPS,
            HOMOTOPY_DS,
            HOMOTOPY_DS_MIN,
            *parts,
        )
    )
    return tag + hashlib.sha256(text.encode()).hexdigest()[:20]


def get_nonlinear_plan(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    linear_plan: GaitPlan,
    box: str = "auto",
    rate_box: float | None = None,
    sole_margin: float = SOLE_MARGIN,
) -> GaitPlan:
    """The nonlinear-model plan continued from linear optima (same speed, T, bounds): from
    ``linear_plan`` (paper box) or, with ``rate_box`` or a box other than "auto", from the
    linear problem with that box (``get_widened_nonlinear_plan``, ``linear_plan`` unused but
    for its speed, T and bounds); from the plan cache (memory and disk, as ``plan_cache``) or
    computed."""
    from ballwalk_sim.theory.ball_walker import plan_cache as pc

    sp, T, bd = linear_plan.speed, linear_plan.step_time, linear_plan.bounded
    if rate_box is not None or box != "auto":
        return get_widened_nonlinear_plan(p, spec, sp, T, bd, box, rate_box, sole_margin)
    starts = linear_plan_starts(linear_plan)
    key = _nonlinear_key(
        "nl-",
        sole_margin,
        p.key(),
        repr(spec),
        sp,
        T,
        bd,
        box,
        rate_box,
        [tuple(np.round(x, 12)) for x in starts],
    )
    return pc.cached(
        key,
        lambda: plan_gait_nonlinear(p, spec, sp, T, starts, bd, box, rate_box, sole_margin),
    )


def get_widened_nonlinear_plan(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    speed: float,
    step_time: float,
    bounded: bool,
    box: str,
    rate_box: float | None,
    sole_margin: float = SOLE_MARGIN,
) -> GaitPlan:
    """The nonlinear plan continued from the linear problem's own optima with the x0 box
    ``box`` and rates within +-``rate_box`` (rad/s; None: pi/2), seeded random linear starts
    (``linear_starts_widened``): needs no multistart linear plan. Cached as every plan."""
    from ballwalk_sim.theory.ball_walker import plan_cache as pc

    sp, T, bd = float(speed), float(step_time), bool(bounded)
    key = _nonlinear_key(
        "nlw-", sole_margin, p.key(), repr(spec), sp, T, bd, box, rate_box, LINEAR_RANDOM_STARTS
    )

    def compute() -> GaitPlan:
        rb = np.pi / 2 if rate_box is None else rate_box
        starts = linear_starts_widened(p, spec, sp, T, bd, box, rb, sole_margin=sole_margin)
        return plan_gait_nonlinear(p, spec, sp, T, starts, bd, box, rate_box, sole_margin)

    return pc.cached(key, compute)


def committed_start_plan(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    speed: float,
    step_time: float,
    bounded: bool,
    box: str = "auto",
    rate_box: float | None = None,
    sole_margin: float = SOLE_MARGIN,
) -> GaitPlan | None:
    """The nonlinear plan solved from the committed warm start for exactly these inputs
    (``plan_starts``; cached like every plan), or None when no start was committed for them."""
    import hashlib

    from ballwalk_sim.theory.ball_walker import plan_cache as pc
    from ballwalk_sim.theory.ball_walker.plan_starts import PlanInputs, find_start

    if not spec.gait.realizable:
        return None
    inputs = PlanInputs.of(p, spec, speed, step_time, bounded, box, rate_box, sole_margin)
    x = find_start(inputs)
    if x is None:
        return None
    text = repr((pc.CACHE_VERSION, "nonlinear-start-2", SUBSTEPS, repr(spec), inputs, x.tolist()))
    key = "nls-" + hashlib.sha256(text.encode()).hexdigest()[:20]
    return pc.cached(
        key,
        lambda: plan_gait_nonlinear(
            p, spec, speed, step_time, [x], bounded, box, rate_box, sole_margin, False
        ),
    )
