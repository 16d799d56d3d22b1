"""The ball walker's MuJoCo step map in the contact swing (issue: real MuJoCo impacts): the
post-impact state after one full step simulated in MuJoCo (servoed real swing foot, MuJoCo's own
impact, support exchange on the real contact) under the paper's LQR balance law with the Section
V reset OFF, as a function of the step's start state s and the swing's pre-impact velocity qc-.

A gait of the real contact mode is a fixed point s = F(s; qc-) of this map (Yu Zheng and Katsu
Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling Ball", gait (33) with
MuJoCo in place of the rigid model and the collision model (17)-(29)). Realizability is MuJoCo's:
its contacts are one-sided.

The swing foot's touchdown target needs the stance leg's state at T; this map predicts it with the
rigid nonlinear step linearized about a fixed reference state ``x_ref`` (``StepPredictor``, the
same affine model the nonlinear reset uses), so F depends on (s, qc-) only and costs one MuJoCo
step (~0.15 s), not one rigid integration per call. With the reset off the controller uses the
plan's x0 only as the IK guess of the touchdown pose and qc- = the plan's; of qc- only
[alphadot, theta2dot, ldot] reach the servo (``ContactSwing.swing_joint_target``).

Units: rad, m, s; state s = [theta0, theta1, theta2, l, rates] (spec coordinates).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ballwalk_sim.plant import load_plant
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_monitor import USE_SOLE_NORMAL, USE_TIME
from ballwalk_sim.sim.ball_walker_options import STATE_NAMES, BallWalkerOptions
from ballwalk_sim.sim.ball_walker_record import StepRecord
from ballwalk_sim.sim.result import OK, RolloutResult
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.collision import ImpactOptions, solve_impact
from ballwalk_sim.theory.ball_walker.dynamics import com_position
from ballwalk_sim.theory.ball_walker.gait import GaitPlan, Optimum
from ballwalk_sim.theory.ball_walker.nominal import Theory, build_theory
from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow
from ballwalk_sim.theory.ball_walker.params import MODEL, PARAMETERS, BallWalkerParams
from ballwalk_sim.theory.ball_walker.reset import StepPredictor, inverse_kinematics
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec, load_controller_spec

VARIANT = "long-sole"
SERVO_QC = (2, 3, 4)  # indices of qc- the swing servo uses (alphadot, theta2dot, ldot)
# central-difference steps of the step map's Jacobian: rad, rad, rad, m, rad/s, ..., m/s
LOADING_TIME = 5e-3  # s after the start's placement before the stance contact force counts
DELTA = np.array([1e-4, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3])
# the stance end state the swing's touchdown is aimed at: "affine" (the rigid nonlinear step
# linearized about x_ref, one affine model for every start) or "nonlinear" (the rigid nonlinear
# step from each step's start, as a run with plan_model nonlinear or mujoco predicts it)
PREDICTIONS = ("affine", "nonlinear")


@dataclass(frozen=True)
class FixedPoint:
    """A fixed point of the step map: x (8,), max |F(x) - x| per Newton iterate, and the last
    Jacobian dF/dx (8x8; its eigenvalues are the gait's Floquet multipliers)."""

    x: np.ndarray
    residuals: list[float]
    jacobian: np.ndarray

    @property
    def multipliers(self) -> np.ndarray:
        """|eigenvalues| of the Jacobian, largest first."""
        return np.sort(np.abs(np.linalg.eigvals(self.jacobian)))[::-1]


@dataclass(frozen=True)
class AffinePredictionTheory(Theory):
    """The controller's theory with the stance end state predicted by a fixed affine model
    x(T) = c + A x(0) (the rigid nonlinear step linearized about ``x_ref``)."""

    pred_A: np.ndarray | None = None
    pred_c: np.ndarray | None = None

    def end_state(self, x: np.ndarray) -> np.ndarray:
        return self.pred_c + self.pred_A @ np.asarray(x, float)


class ContactStepMap:
    """F(s; qc-): one contact-swing MuJoCo step (reset off) from post-impact state s.

    walker: walker parameters on top of the model ``variant`` (default long-sole; e.g. l_heel,
    l_toe), the nominal model of plant and controller; speed (rad/s) is the target of
    ``residual`` (and of the reset's speed constraint (36)); step_time T (s). For walks beyond
    the map (``walk``):
    plant_params perturb the plant only (model error, as ``--param``), noise_sigma (N m) and
    seed the ankle-torque noise, reset / reset_model the Section V reset (off for F).
    prediction: the touchdown's stance end state (``PREDICTIONS``); cspec: the controller spec
    (default controllers/ball_walker_lqr.toml).
    """

    def __init__(
        self,
        x_ref: np.ndarray,
        walker: dict[str, float] | None = None,
        speed: float = 0.2,
        step_time: float = 0.5,
        *,
        plant_params: dict[str, float] | None = None,
        noise_sigma: float = 0.0,
        seed: int = 0,
        reset: bool = False,
        reset_model: str = "linear",
        variant: str = VARIANT,
        prediction: str = "affine",
        cspec: BallWalkerSpec | None = None,
    ) -> None:
        if prediction not in PREDICTIONS:
            raise ValueError(f"prediction must be one of {PREDICTIONS}, got '{prediction}'")
        self.prediction = prediction
        self.variant = str(variant)
        self.walker = dict(walker or {})
        self.speed = float(speed)
        self.step_time = float(step_time)
        self.plant_params = dict(plant_params or {})
        self.noise_sigma, self.seed = float(noise_sigma), int(seed)
        self.reset, self.reset_model = bool(reset), str(reset_model)
        nominal = load_plant(MODEL, PARAMETERS, self.walker, self.variant)
        plant_values = {**self.walker, **self.plant_params}
        self.plant = load_plant(MODEL, PARAMETERS, plant_values, self.variant)
        self.p = BallWalkerParams.from_model(nominal.model)
        self.p_plant = BallWalkerParams.from_model(self.plant.model)
        self.cspec = cspec or load_controller_spec()
        self.x_ref = np.asarray(x_ref, float)
        self.period = float(self.cspec.walk.control_period)
        base = self._theory(self.x_ref, np.zeros(5))
        pred = StepPredictor.nonlinear(self.p, base.K, self.step_time, self.x_ref, self.period)
        self.pred_A, self.pred_c = pred.affine(0.0)
        self.evaluations = 0

    def _theory(self, s: np.ndarray, qc: np.ndarray) -> Theory:
        opt = Optimum(np.asarray(s, float), 0.0, 0.0, True, np.asarray(qc, float), {}, True, [])
        plan = GaitPlan([opt], opt, 1.0, 0.0, self.step_time, self.speed, True, self.p, self.cspec)
        return build_theory(
            self.p,
            self.p_plant,
            self.cspec,
            plan,
            step_time=self.step_time,
            control_period=self.period,
            plan_model="nonlinear",
            reset_model=self.reset_model,
        )

    def options(self, steps: int, start: dict[str, float] | None = None) -> BallWalkerOptions:
        """The run's options: contact swing, the reset (off for F); ``start``: the start
        state's offset from the plan's x0 (``init_perturbation``)."""
        scenario = Scenario(
            "ball-walker",
            steps=steps,
            variant=self.variant,
            noise_sigma=self.noise_sigma,
            seed=self.seed,
            init_perturbation=dict(start or {}),
            options={
                "swing": "contact",
                "reset": self.reset,
                "reset_model": self.reset_model,
                "plan_model": "nonlinear",
                "bounded": True,
                "speed": self.speed,
                "step_time": self.step_time,
            },
        )
        return BallWalkerOptions.from_scenario(scenario)

    def run(
        self, s: np.ndarray, qc: np.ndarray, steps: int = 1, start: np.ndarray | None = None
    ) -> BallWalkerRun:
        """The MuJoCo run (not started) of ``steps`` contact-swing steps with the plan (x0 = s,
        qc-) and the reset off, from ``start`` (default s)."""
        th = self._theory(s, qc)
        if self.prediction == "affine":
            fields = {f.name: getattr(th, f.name) for f in dataclasses.fields(Theory)}
            th = AffinePredictionTheory(**fields, pred_A=self.pred_A, pred_c=self.pred_c)
        offset = None
        if start is not None:
            d = np.asarray(start, float) - np.asarray(s, float)
            offset = {n: float(v) for n, v in zip(STATE_NAMES, d) if v != 0.0}
        self.evaluations += 1
        return BallWalkerRun(self.plant, th, self.options(steps, offset))

    def walk(
        self, s: np.ndarray, qc: np.ndarray, steps: int = 1, start: np.ndarray | None = None
    ) -> RolloutResult:
        """``steps`` contact-swing steps (swing leg placed as planned, at rest relative to the
        torso) with the plan (x0 = s, qc-) and the reset off, from ``start`` (default s)."""
        return self.run(s, qc, steps, start).run()

    def walk_measured(
        self, s: np.ndarray, qc: np.ndarray, steps: int, start: np.ndarray | None = None
    ) -> tuple[RolloutResult, np.ndarray]:
        """``walk`` and the stance sole's total normal force from the cylinder (N) at every
        control instant of single support after the start's loading (``StanceForces``)."""
        run = self.run(s, qc, steps, start)
        forces = StanceForces(run)
        return run.run(), forces.normal_after(LOADING_TIME)

    def step(
        self, s: np.ndarray, qc: np.ndarray, start: np.ndarray | None = None
    ) -> StepRecord | None:
        """The step record of F(start; plan x0 = s, qc-) (start default s), or None when the
        step fails (fall, no touchdown)."""
        r = self.walk(s, qc, 1, start)
        if r.status != OK or not r.steps or r.steps[0].x_plus is None:
            return None
        return r.steps[0]

    def residual(self, z: np.ndarray, w_speed: float = 10.0, fail: float = np.nan) -> np.ndarray:
        """[F(s; qc-) - s, w_speed (roll / duration - speed)] for z = [s (8), qc- (5)]; every
        entry ``fail`` when the step fails."""
        rec = self.step(z[:8], z[8:])
        if rec is None:
            return np.full(9, fail)
        speed = rec.roll / rec.duration
        return np.concatenate([rec.x_plus - z[:8], [w_speed * (speed - self.speed)]])

    def jacobian(self, s: np.ndarray, qc: np.ndarray, delta: np.ndarray = DELTA) -> np.ndarray:
        """dF/d(start) (8x8) at start = s with the plan (x0 = s, qc-) held: the Floquet matrix
        of the gait when s is a fixed point (``jacobian_at``)."""
        return self.jacobian_at(s, qc, s, delta)

    def jacobian_at(
        self, s: np.ndarray, qc: np.ndarray, start: np.ndarray, delta: np.ndarray = DELTA
    ) -> np.ndarray:
        """dF/d(start) (8x8) at ``start`` with the plan (x0 = s, qc-) held; central
        differences (NaN columns where a step fails)."""
        start = np.asarray(start, float)
        J = np.full((8, 8), np.nan)
        for k in range(8):
            e = np.zeros(8)
            e[k] = delta[k]
            hi, lo = self.step(s, qc, start + e), self.step(s, qc, start - e)
            if hi is not None and lo is not None:
                J[:, k] = (hi.x_plus - lo.x_plus) / (2.0 * delta[k])
        return J

    def fixed_point(
        self, s: np.ndarray, qc: np.ndarray, start: np.ndarray, iters: int = 3, tol: float = 1e-6
    ) -> FixedPoint:
        """The fixed point x* = F(x*; plan x0 = s, qc-) of the start-state map with the plan
        held: Newton from ``start`` with the central-difference Jacobian of each iterate
        (``jacobian``), stopping at max |F(x) - x| < tol or after ``iters`` Newton steps."""
        x = np.asarray(start, float)
        history = []
        J = np.full((8, 8), np.nan)
        for _ in range(iters + 1):
            rec = self.step(s, qc, x)
            if rec is None:
                break
            r = rec.x_plus - x
            history.append(float(np.max(np.abs(r))))
            if history[-1] < tol or len(history) > iters:
                break
            J = self.jacobian_at(s, qc, x)
            if not np.all(np.isfinite(J)):
                break
            x = x - np.linalg.solve(J - np.eye(8), r)
        return FixedPoint(x, history, J)

    def model_step(self, s: np.ndarray, qc: np.ndarray, x: np.ndarray, model: str) -> np.ndarray:
        """The same step on the rigid models: the stance end state from x by the rigid
        NONLINEAR single-support step (``model`` "nonlinear") or Phi(T) x ("linear"), the
        touchdown pose by the same IK from it (guess: the plan's x0), then the collision model
        (17)-(29) with the plan's qc-; returns x+ (NaN when the IK or the impact fails)."""
        th = self._theory(s, qc)
        x = np.asarray(x, float)
        if model == "linear":
            xf = th.phi_T @ x
        else:
            xf = step_flow(self.p, th.K, x, self.step_time, self.period, deriv=False).xf
        rs = self.cspec.reset
        theta_c, _, ok = inverse_kinematics(
            self.p,
            com_position(self.p, xf[:4]),
            np.asarray(s, float)[:4],
            rs.ik_damping,
            rs.ik_tol,
            rs.ik_max_iter,
        )
        opts = ImpactOptions(
            theta_c, np.asarray(s, float)[4:], self.cspec.collision, self.cspec.bounds
        )
        imp = solve_impact(self.p, xf, np.asarray(qc, float), opts)
        if not ok or imp.status != "ok":
            return np.full(8, np.nan)
        return np.asarray(imp.x_plus, float)

    def model_jacobian(
        self, s: np.ndarray, qc: np.ndarray, x: np.ndarray, model: str, delta: np.ndarray = DELTA
    ) -> np.ndarray:
        """d(model_step)/dx (8x8) by central differences at x, the plan held."""
        x = np.asarray(x, float)
        cols = []
        for k in range(8):
            e = np.zeros(8)
            e[k] = delta[k]
            hi, lo = self.model_step(s, qc, x + e, model), self.model_step(s, qc, x - e, model)
            cols.append((hi - lo) / (2.0 * delta[k]))
        return np.stack(cols, 1)

    def sensitivity(
        self, s: np.ndarray, qc: np.ndarray, k: int, h: float, start: np.ndarray | None = None
    ) -> float:
        """max |F(x + h e_k) - F(x)| / h at x = ``start`` (default s) with the plan (x0 = s,
        qc-) held: the map's local gain in start direction k at step h."""
        x = np.asarray(s if start is None else start, float)
        e = np.zeros(8)
        e[k] = h
        a, b = self.step(s, qc, x), self.step(s, qc, x + e)
        if a is None or b is None:
            return np.nan
        return float(np.max(np.abs(b.x_plus - a.x_plus)) / h)


class StanceForces:
    """Records, at each of the run's contact samples (every ``MONITOR_EVERY`` control periods,
    before ``mj_step1``, where the contact list and ``efc_force`` belong to the same physics
    step; the compiled loops hand them to ``StepMonitor.fold_uses``), the time (s) and the
    total normal force of the stance sole's contacts with the cylinder (N, ``mj_contactForce``
    summed by the monitor; MuJoCo's contacts are one-sided, so this is >= 0: it shows the
    margin). The start's placement sets the walker on the cylinder with no contact force:
    ``normal_after`` leaves out that loading transient."""

    def __init__(self, run: BallWalkerRun) -> None:
        self.run = run
        self.normal: list[float] = []
        self.times: list[float] = []
        self._fold = run.monitor.fold_uses
        run.monitor.fold_uses = self.fold  # type: ignore[method-assign]

    def fold(self, uses: np.ndarray) -> None:
        self.times.extend(uses[:, USE_TIME].tolist())
        self.normal.extend(uses[:, USE_SOLE_NORMAL].tolist())
        self._fold(uses)

    def normal_after(self, t: float) -> np.ndarray:
        """The normal forces (N) sampled after time t (s)."""
        return np.asarray(self.normal)[np.asarray(self.times) > t]
