"""Cyclic gait (33) on the rigid NONLINEAR single-support model (plan_model = "nonlinear").

Same problem as ``gait.GaitProblem`` (E = e_CoM (24) + e_state (29), collision model (27) with
the same cones and qc-/impulse bounds, speed (32), box bounds, sole (31) with the same margin),
with one change, stated wherever a result uses it: the support leg's step x0 -> x(T) and the
theta1 path of (31) come from the nonlinear model (``nonlinear_flow``: u = -K x with the
nominal K, zero-order hold at the control period, as the MuJoCo loop applies it) instead of the
linear Phi(t) x0. (31) is imposed at every control instant. Exact x0-derivatives of the flow by
complex steps; the Gauss-Newton/SQP solver of ``gait`` is reused unchanged.

Starts: the exact optima of the bounded linear plan (a continuation from the linear model),
then random starts from the same box if none of those converges.
"""

from __future__ import annotations

import time

import numpy as np

from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.dynamics import linear_model
from ballwalk_sim.theory.ball_walker.gait import (
    H_CS,
    GaitPlan,
    GaitProblem,
    Optimum,
    _random_starts,
    plan_statistics,
)
from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition
from ballwalk_sim.theory.ball_walker.nonlinear_flow import StepFlow, step_flow
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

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
    ) -> None:
        super().__init__(p, spec, speed, T, bounded, box, "gn")
        if rate_box is not None:  # |theta0dot|, |theta1dot|, |theta2dot| <= rate_box (rad/s)
            self.lo[4:7], self.hi[4:7] = -float(rate_box), float(rate_box)
        self.period = float(spec.walk.control_period)
        self.lm = linear_model(p)
        self.substeps = int(substeps)
        self._flow_key: bytes | None = None
        self._flow: StepFlow | None = None
        # homotopy parameter s: the step is (1 - s) linear + s nonlinear (1 = nonlinear model)
        self.blend = float(blend)
        n = round(T / self.period)
        self._theta1_lin = np.array(
            [
                closed_loop_transition(self.lm.A, self.lm.B, self.K, k * self.period)[1]
                for k in range(n + 1)
            ]
        )

    # -- the nonlinear step -----------------------------------------------------------------
    def flow(self, x0: np.ndarray, deriv: bool = False) -> StepFlow:
        """The nonlinear step from x0 (cached for the last x0; derivatives on request)."""
        x0 = np.asarray(x0, float)
        key = x0.tobytes()
        f = self._flow
        if key == self._flow_key and f is not None and (not deriv or np.isfinite(f.dxf[0, 0])):
            return f
        f = step_flow(self.p, self.K, x0, self.T, self.period, self.substeps, deriv)
        s = self.blend
        if s != 1.0:
            f = StepFlow(
                f.x0,
                (1 - s) * (self.Phi @ x0) + s * f.xf,
                (1 - s) * self.Phi + s * f.dxf,
                (1 - s) * (self._theta1_lin @ x0) + s * f.theta1,
                (1 - s) * self._theta1_lin + s * f.dtheta1,
            )
        self._flow, self._flow_key = f, key
        return f

    def end_state(self, x0: np.ndarray) -> np.ndarray:
        return self.flow(x0).xf

    def theta1_path(self, x0: np.ndarray) -> np.ndarray:
        return self.flow(x0).theta1

    def speed_residual(self, x0: np.ndarray) -> float:
        return float(self.flow(x0).xf[0] - x0[0] - self.speed * self.T)

    # -- NLP pieces (overrides of the linear ones) ------------------------------------------
    def _pieces(self, x0: np.ndarray, deriv: bool = False) -> dict:
        key = x0.tobytes()
        if key == self._cache_key and (not deriv or "dQ" in self._cache):
            return self._cache
        coll = self.spec.collision
        f = self.flow(x0, deriv)
        if deriv:
            X = x0[None, :] + 1j * H_CS * np.vstack([np.zeros(8), np.eye(8)])
            XF = f.xf[None, :] + 1j * H_CS * np.vstack([np.zeros(8), f.dxf.T])
        else:
            X, XF = x0[None, :], f.xf[None, :]
        sysm = col.collision_system(self.p, X[:, :4], XF, coll.beta)
        C, d, names = col.inequality_rows(sysm, coll, self.bounds_spec, include_box=False)
        out = {
            "Q": np.real(sysm.Q[0]),
            "b": np.real(sysm.b[0]),
            "C": np.real(C[0]),
            "d": np.real(d[0]),
            "names": names,
        }
        if deriv:
            out["dQ"] = np.imag(sysm.Q[1:]) / H_CS
            out["db"] = np.imag(sysm.b[1:]) / H_CS
            out["dC"] = np.imag(C[1:]) / H_CS
            out["dd"] = np.imag(d[1:]) / H_CS
        self._cache, self._cache_key = out, key
        return out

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
        return np.concatenate([pc["C"] @ z - pc["d"], th1 - self.t1_lo, self.t1_hi - th1])

    def ineq_jac(self, v: np.ndarray) -> np.ndarray:
        x0, z = v[:8], self.D * v[8:]
        pc = self._pieces(x0, deriv=True)
        dth = self.flow(x0, deriv=True).dtheta1
        nc, ng = pc["C"].shape[0], dth.shape[0]
        J = np.zeros((nc + 2 * ng, 34))
        if nc:
            J[:nc, :8] = (pc["dC"] @ z - pc["dd"]).T
            J[:nc, 8:] = pc["C"] * self.D
        J[nc : nc + ng, :8] = dth
        J[nc + ng :, :8] = -dth
        return J

    def project_start(self, x: np.ndarray) -> np.ndarray:
        """Starts are used as given (clipped to the box): the linear optima, or random draws
        (the linear projection's sole and speed rows do not hold for the nonlinear step)."""
        return np.clip(np.asarray(x, float), self.lo, self.hi)


def plan_gait_nonlinear(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    speed: float,
    step_time: float,
    starts_x0: list[np.ndarray],
    random_starts: int = 0,
    seed: int = 0,
    bounded: bool = True,
    box: str = "auto",
) -> GaitPlan:
    """Solve (33) on the nonlinear model from the given starts (then ``random_starts`` seeded
    random draws from the box if none converged to an exact gait). Single process."""
    t0 = time.perf_counter()
    problem = NonlinearGaitProblem(p, spec, float(speed), float(step_time), bounded, box)
    optima: list[Optimum] = [problem.solve_from(x, i) for i, x in enumerate(starts_x0)]
    if random_starts and not any(o.exact for o in optima):
        xs = _random_starts(problem.lo, problem.hi, int(random_starts), int(seed))
        optima += [problem.solve_from(x, len(starts_x0) + i) for i, x in enumerate(xs)]
    exact = [o for o in optima if o.exact]
    best = min(exact, key=lambda o: o.energy) if exact else None
    stats = {**plan_statistics(optima), "plan_model": "nonlinear"}
    best_cost = min((o.cost for o in optima), default=np.inf)
    msg = (
        ""
        if exact
        else (
            f"no exact cyclic gait (E < {spec.gait.exact_tol:g}) on the nonlinear model at "
            f"speed {speed} rad/s, T = {step_time} s from {len(optima)} starts "
            f"(lowest E = {best_cost:.3g})"
        )
    )
    return GaitPlan(
        optima,
        best,
        len(exact) / max(len(optima), 1),
        time.perf_counter() - t0,
        float(step_time),
        float(speed),
        bounded,
        p,
        spec,
        stats,
        msg,
    )


LINEAR_STARTS = 2  # distinct exact optima of the bounded linear plan used as starts


def linear_plan_starts(linear_plan: GaitPlan, n: int = LINEAR_STARTS) -> list[np.ndarray]:
    """The ``n`` lowest-energy distinct exact optima of a linear plan (starts of the
    continuation onto the nonlinear model)."""
    out: list[np.ndarray] = []
    for o in sorted((o for o in linear_plan.optima if o.exact), key=lambda o: o.energy):
        if not any(np.max(np.abs(o.x0 - x)) < 1e-4 for x in out):
            out.append(np.asarray(o.x0, float))
        if len(out) == n:
            break
    return out


def get_nonlinear_plan(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    linear_plan: GaitPlan,
    random_starts: int = 0,
    seed: int = 0,
) -> GaitPlan:
    """The nonlinear-model plan continued from ``linear_plan`` (same speed, T, bounds), from
    the plan cache (memory and disk, as ``plan_cache``) or computed (single process)."""
    import hashlib
    import os
    import pickle

    from ballwalk_sim.theory.ball_walker import plan_cache as pc

    starts = linear_plan_starts(linear_plan)
    text = repr(
        (
            pc.CACHE_VERSION,
            "nonlinear-1",
            SUBSTEPS,
            p.key(),
            repr(spec),
            linear_plan.speed,
            linear_plan.step_time,
            linear_plan.bounded,
            [tuple(np.round(x, 12)) for x in starts],
            int(random_starts),
            int(seed),
        )
    )
    key = "nl-" + hashlib.sha256(text.encode()).hexdigest()[:20]
    if key in pc._MEMORY:
        return pc._MEMORY[key]
    folder = pc._cache_dir()
    path = folder / f"{key}.pkl" if folder else None
    if path is not None and path.is_file():
        try:
            with open(path, "rb") as fh:
                plan = pickle.load(fh)
            pc._MEMORY[key] = plan
            return plan
        except Exception:  # a corrupt or stale cache file is recomputed
            pass
    plan = plan_gait_nonlinear(
        p,
        spec,
        linear_plan.speed,
        linear_plan.step_time,
        starts,
        random_starts,
        seed,
        linear_plan.bounded,
    )
    pc._MEMORY[key] = plan
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            with open(tmp, "wb") as fh:
                pickle.dump(plan, fh)
            os.replace(tmp, path)
        except OSError:
            pass
    return plan
