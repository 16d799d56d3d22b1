"""Floquet multipliers from a finite-difference Poincare map of the full state at a section.

Generic: a walker supplies its return map ``P``, "state on the impact section -> state on the
next impact section" (e.g. the post-impact state of step i to that of step i+1, in section
coordinates: the full MuJoCo state minus the coordinate the section fixes). This module finds
the map's own fixed point (never an analytic one), differentiates P there by central
differences, and returns the eigenvalues of the Jacobian (the Floquet multipliers of the
limit cycle, eqs. (31)-(32) of Asano generalised to the full state).

``P`` may be given for many states at once (``many=True``: an (k, n) array in, (k, n) out),
so that all 2n perturbed states run as one lockstep MuJoCo batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ballwalk_sim.errors import NoGaitError

Map = Callable[[np.ndarray], np.ndarray]


@dataclass
class FloquetResult:
    """Fixed point, Jacobian and multipliers of a return map (section coordinates)."""

    labels: list[str]
    fixed_point: np.ndarray
    residual: float  # max |P(x*) - x*| in section units
    iterations: int
    delta: np.ndarray  # finite-difference step per coordinate
    jacobian: np.ndarray
    multipliers: np.ndarray  # eigenvalues, sorted by decreasing modulus
    fd_error: float  # max |J(delta) - J(delta/2)|: the finite-difference error estimate
    # (jacobian and multipliers are those with ``delta``; extra holds the delta/2 spectrum)
    extra: dict = field(default_factory=dict)

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.multipliers.size else 0.0

    def to_dict(self) -> dict:
        mult = self.multipliers
        return {
            "labels": self.labels,
            "fixed_point": self.fixed_point,
            "residual": self.residual,
            "iterations": self.iterations,
            "delta": self.delta,
            "jacobian": self.jacobian,
            "multipliers_real": mult.real,
            "multipliers_imag": mult.imag,
            "multipliers_abs": np.abs(mult),
            "spectral_radius": self.spectral_radius,
            "fd_error": self.fd_error,
            **_split_complex(self.extra),
        }


def _split_complex(obj):
    """JSON-ready copy: complex arrays and numbers become {"real": ..., "imag": ...}."""
    if isinstance(obj, dict):
        return {k: _split_complex(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_split_complex(v) for v in obj]
    if isinstance(obj, np.ndarray) and np.iscomplexobj(obj):
        return {"real": obj.real.copy(), "imag": obj.imag.copy()}
    if isinstance(obj, complex | np.complexfloating):
        return {"real": float(obj.real), "imag": float(obj.imag)}
    return obj


def _as_many(step_map: Map, many: bool) -> Map:
    if many:
        return lambda X: np.asarray(step_map(np.atleast_2d(X)), dtype=float)
    return lambda X: np.array([np.asarray(step_map(x), dtype=float) for x in np.atleast_2d(X)])


def jacobian_central(step_many: Map, x: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian dP/dx at x, all 2n perturbed states in one call."""
    n = x.size
    E = np.diag(delta)
    X = np.vstack([x + E, x - E])
    Y = step_many(X)
    if not np.all(np.isfinite(Y)):
        raise NoGaitError("the return map failed near its fixed point (perturbation too large?)")
    return ((Y[:n] - Y[n:]) / (2 * delta[:, None])).T


def fixed_point(
    step_map: Map,
    x0: Sequence[float],
    *,
    many: bool = False,
    tol: float = 1e-10,
    max_iter: int = 20,
    delta: float | Sequence[float] = 1e-5,
    relax_iterations: int = 2,
) -> tuple[np.ndarray, float, int]:
    """Fixed point of P near x0: a few plain iterations, then Newton on P(x) - x with a
    finite-difference Jacobian. Returns (x*, residual, iterations)."""
    step_many = _as_many(step_map, many)
    x = np.asarray(x0, dtype=float).copy()
    d = np.broadcast_to(np.asarray(delta, dtype=float), x.shape).copy()
    it = 0
    for _ in range(relax_iterations):
        x = step_many(x)[0]
        it += 1
    res = np.inf
    for _ in range(max_iter):
        fx = step_many(x)[0]
        if not np.all(np.isfinite(fx)):
            raise NoGaitError("the return map failed: no limit cycle from this state")
        g = fx - x
        res = float(np.max(np.abs(g)))
        if res <= tol * max(1.0, float(np.max(np.abs(x)))):
            return x, res, it
        J = jacobian_central(step_many, x, d)
        try:
            x = x - np.linalg.solve(J - np.eye(x.size), g)
        except np.linalg.LinAlgError:
            x = fx
        it += 1
    return x, res, it


def floquet(
    step_map: Map,
    x0: Sequence[float],
    *,
    labels: Sequence[str] | None = None,
    many: bool = False,
    delta: float | Sequence[float] = 1e-5,
    tol: float = 1e-10,
    find_fixed_point: bool = True,
    max_iter: int = 20,
) -> FloquetResult:
    """Floquet multipliers of the return map P at its fixed point near x0.

    delta: finite-difference step (per coordinate, in section units); the Jacobian is also
    computed with delta/2 and their difference reported as ``fd_error``.
    """
    x0 = np.asarray(x0, dtype=float)
    labels = list(labels) if labels is not None else [f"x{i}" for i in range(x0.size)]
    step_many = _as_many(step_map, many)
    if find_fixed_point:
        x, res, it = fixed_point(step_map, x0, many=many, tol=tol, max_iter=max_iter, delta=delta)
    else:
        x, it = x0, 0
        res = float(np.max(np.abs(step_many(x)[0] - x)))
    d = np.broadcast_to(np.asarray(delta, dtype=float), x.shape).copy()
    J = jacobian_central(step_many, x, d)
    J2 = jacobian_central(step_many, x, d / 2)
    mult = linear_map_multipliers(J)
    mult2 = linear_map_multipliers(J2)
    return FloquetResult(
        labels,
        x,
        res,
        it,
        d,
        J,
        mult,
        float(np.max(np.abs(J - J2))),
        {
            "multipliers_half_delta": mult2,
            "multipliers_fd_change": float(np.max(np.abs(mult - mult2))),
        },
    )


def linear_map_multipliers(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of a linear return map, sorted by decreasing modulus (for predictions)."""
    mult = np.linalg.eigvals(np.asarray(A, dtype=float))
    return mult[np.argsort(-np.abs(mult), kind="stable")]


# --- the rimless wheel with torso: MuJoCo's return map at a late-stance section --------------

RIMLESS_LABELS = ["y", "theta1_dot", "y_dot"]


class _Crossed(Exception):
    """Raised from inside WheelSim.run's loop when the section is reached (ends the run)."""

    def __init__(self, coords: np.ndarray, state: np.ndarray, ctrl_state, time: float) -> None:
        super().__init__("section reached")
        self.coords, self.state, self.ctrl_state, self.time = coords, state, ctrl_state, time


class _SectionWatch:
    """A stand-in for the run's TraceRecorder: called after every physics step, it finds
    the crossing of theta1 = theta_s in a stance that began after an impact (step >= 1) and
    interpolates the section coordinates linearly between the two bracketing steps."""

    def __init__(self, section: RimlessWheelSection) -> None:
        self.section = section
        self.prev: tuple[int, float, np.ndarray] | None = None

    def maybe_record(self, t: float, qpos: np.ndarray, step: int) -> None:
        sec = self.section
        stance = sec.sim.controller.state.stance
        th1, x = sec.state_coords()
        prev = self.prev
        self.prev = (stance, th1, x)
        if step < 1 or prev is None or prev[0] != stance:
            return
        if prev[1] < sec.theta_s <= th1:
            f = (sec.theta_s - prev[1]) / (th1 - prev[1])
            import mujoco

            m, d = sec.sim.model, sec.sim.data
            state = np.zeros(mujoco.mj_stateSize(m, sec.sim.spec_state))
            mujoco.mj_getState(m, d, state, sec.sim.spec_state)
            c = sec.sim.controller.state
            raise _Crossed(
                prev[2] + f * (x - prev[2]),
                state,
                (c.stance, c.t_impact, c.u, c.countdown),
                float(d.time),
            )

    def trace(self):  # pragma: no cover - the run never ends normally with a watch
        return None


class RimlessWheelSection:
    """MuJoCo's full-state return map of the rimless wheel at a late-stance section.

    Section: theta1 = theta_s (the stance spoke's angle from vertical, rad) late in the
    stance, after T_set, where y_d is constant, so that the controller's clock is no state
    and no contact transient is near. Section coordinates: y = theta1 - theta2 (rad),
    theta1_dot and y_dot (rad/s); the hub's position and velocity follow from theta1 and
    theta1_dot by rolling on the stance foot (x is translation-invariant), so these three are
    the wheel-and-torso state. Crossings are interpolated linearly between physics steps.
    One evaluation = one stance and one impact simulated by the walker's own ``WheelSim.run``.
    """

    def __init__(self, scenario, theta_s: float | None = None, settle_steps: int = 3) -> None:
        from dataclasses import replace

        from ballwalk_sim.control.rimless_wheel import load_controller_spec
        from ballwalk_sim.walkers import rimless_wheel as rw

        opts = scenario.options
        self.spec = load_controller_spec(
            scenario.controller, scenario.controller_overrides, opts.get("tset")
        )
        self.nominal = rw.load(None, opts.get("model"), False)
        self.plant = rw.make_plant(scenario) if scenario.params else self.nominal
        self.sim = rw.build_sim(
            self.plant, self.spec, False, 0.0, 0, self.nominal.model if scenario.params else None
        )
        self.params = rw.wheel_params(self.plant)
        alpha = 2 * math.pi / self.params.n_spokes
        self.theta_s = 0.35 * alpha if theta_s is None else float(theta_s)
        p = replace(rw.wheel_params(self.nominal), slope=self.params.slope)
        self.sim.set_post_impact(rw.start_speed(p, self.spec.tset, False))
        res = self.sim.run(settle_steps, save_states=True)
        if res.status != "ok":
            raise NoGaitError(f"rimless wheel did not walk {settle_steps} steps: {res.message}")
        self.sim.restore(self.sim.saved[-1])
        hit = self._run_to_section(require_impact=False)
        if hit is None:
            raise NoGaitError("the limit cycle never reached the section")
        self.base = hit
        if hit.time - hit.ctrl_state[1] < self.spec.tset:
            raise NoGaitError(
                f"section theta1 = {self.theta_s:.3g} rad comes before T_set; choose a later one"
            )

    def state_coords(self) -> tuple[float, np.ndarray]:
        """(theta1, [y, theta1_dot, y_dot]) of the simulation's current state."""
        sim, d = self.sim, self.sim.data
        th1 = sim.theta1(sim.controller.state.stance)
        phi, qt = d.qpos[sim.q_wheel], d.qpos[3]
        return th1, np.array([th1 - (phi + qt), d.qvel[sim.i_wheel], -d.qvel[3]])

    def _run_to_section(self, require_impact: bool = True) -> _Crossed | None:
        watch = _SectionWatch(self)
        if not require_impact:  # already past the impact: any crossing counts
            watch.maybe_record = _any_step(watch.maybe_record)
        try:
            self.sim.run(2, trace=watch)
        except _Crossed as hit:
            return hit
        return None

    def _set(self, x: np.ndarray) -> None:
        """The base section state moved to coordinates x (theta1 = theta_s exactly)."""
        import mujoco

        from ballwalk_sim.control.rimless_wheel import ControllerState

        sim, b = self.sim, self.base
        m, d = sim.model, sim.data
        mujoco.mj_setState(m, d, b.state, sim.spec_state)
        sim.controller.state = ControllerState(*b.ctrl_state)
        r, dd = self.params.foot_radius, self.params.l - self.params.foot_radius
        th1_now = sim.theta1(b.ctrl_state[0])
        th1 = self.theta_s
        e = th1 - th1_now  # roll the wheel back onto the section about its stance foot
        d.qpos[0] += r * e + dd * (math.sin(th1) - math.sin(th1_now))
        d.qpos[1] += dd * (math.cos(th1) - math.cos(th1_now))
        d.qpos[sim.q_wheel] += e
        phi = d.qpos[sim.q_wheel]
        d.qpos[3] = th1 - x[0] - phi
        w = x[1]
        d.qvel[0] = w * (r + dd * math.cos(th1))
        d.qvel[1] = -w * dd * math.sin(th1)
        d.qvel[sim.i_wheel] = w
        d.qvel[3] = -x[2]
        mujoco.mj_forward(m, d)

    def coords(self) -> np.ndarray:
        return self.base.coords.copy()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """One stance and impact from section state x -> the next section state."""
        self._set(np.asarray(x, dtype=float))
        hit = self._run_to_section()
        return np.full(3, np.nan) if hit is None else hit.coords

    def predicted(self) -> dict:
        """The paper's prediction: lambda = Q-bar R-bar (eqs. 31-32) and two zeros (exact
        output following leaves the stance speed as the only state); also lambda of the
        nonlinear reference model of the MJCF's own geometry (foot radius, wheel inertia)."""
        from ballwalk_sim.theory.rimless_wheel import analytic, numeric

        a = analytic(self.params.point_foot(), self.spec.tset)
        nl = numeric(self.params, self.spec.tset, linear=False, v_guess=a.vminus_eq)
        lam_nl = nl.qbar_fd * nl.rbar if nl.valid and nl.qbar_fd is not None else None
        return {
            "qbar_analytic": a.qbar,
            "rbar": a.rbar,
            "lambda_analytic": a.multiplier,
            "lambda_nonlinear": lam_nl,
            "multipliers": [a.multiplier, 0.0, 0.0],
        }


def _any_step(record):
    def wrapped(t: float, qpos: np.ndarray, step: int) -> None:
        return record(t, qpos, step + 1)

    return wrapped


def rimless_wheel_floquet(
    scenario,
    delta: Sequence[float] = (1e-3, 1e-2, 1e-2),
    theta_s: float | None = None,
    max_iter: int = 3,
) -> FloquetResult:
    """Floquet multipliers of the rimless wheel's MuJoCo limit cycle beside the theory's.

    delta (y rad, theta1_dot and y_dot rad/s): the discrete-time parts of the MuJoCo loop
    (impact detected at a physics step, the torque held for ``period_steps``) make the map
    rough on the scale of a physics step, so the steps must be well above ~1e-3 rad/s for
    the speed; the delta/2 spectrum is reported beside as the finite-difference check.
    """
    section = RimlessWheelSection(scenario, theta_s)
    res = floquet(
        section,
        section.coords(),
        labels=RIMLESS_LABELS,
        delta=np.asarray(delta),
        tol=1e-9,
        max_iter=max_iter,
    )
    res.extra.update(
        {"tset": section.spec.tset, "theta_s": section.theta_s, "prediction": section.predicted()}
    )
    return res


# --- the semicircular-foot biped: MuJoCo's return map at its post-impact section --------------

BIPED_LABELS = ["phi", "theta_stance_dot", "theta_swing_dot"]


class BipedSection:
    """MuJoCo's return map of the biped on the walker's own post-impact section.

    Section coordinates (sim/semicircular_biped.ImpactRecord.section): phi, the half
    inter-leg angle at the crossing (theta+ = [-phi, phi]), and the stance and swing leg rates
    just after the impact. The hip position and velocity follow from the stance leg by rolling
    on its arc foot, so these three are the biped's state at the section. A perturbed state is
    the saved post-impact MuJoCo state shifted by the walker's ``perturb_section``; one map
    evaluation is one step of the walker's own ``BipedSim.run_to_impact``.
    """

    def __init__(self, scenario, settle_steps: int = 6) -> None:
        from ballwalk_sim.control.semicircular_biped import load_controller_spec
        from ballwalk_sim.theory.semicircular_biped import xi1_impulse
        from ballwalk_sim.walkers import semicircular_biped as wb
        from ballwalk_sim.walkers.semicircular_biped_params import params_from_model

        opts = scenario.options
        self.passive = bool(opts.get("passive", False))
        overrides = dict(scenario.controller_overrides)
        if opts.get("tset") is not None:
            overrides["tset"] = float(opts["tset"])
        if self.passive:
            overrides["passive"] = True
        self.spec = load_controller_spec(scenario.controller, overrides)
        nominal = wb.load(None, opts.get("model"))
        plant = wb.load(scenario.params, opts.get("model")) if scenario.params else nominal
        self.p_nom = params_from_model(nominal.model)
        self.p_true = params_from_model(plant.model)
        self.sim = wb.build_sim(plant, self.spec, self.p_nom.alpha, self.passive)
        if self.passive:
            z0 = wb.passive_start(self.p_true)
            self.sim.start(z0[1], theta=(-z0[0], z0[0]), swing_rate=z0[2])
        else:
            self.sim.start(xi1_impulse(self.p_true) * wb.start_vminus(self.p_nom, self.spec.tset))
        recs = self.sim.run(settle_steps)
        if len(recs) < settle_steps:
            raise NoGaitError(f"biped did not walk {settle_steps} steps: {self.sim.message}")
        self.snap = self.sim.snapshot()
        self.z0 = np.array(recs[-1].section, dtype=float)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        from ballwalk_sim.sim.semicircular_biped import perturb_section

        self.sim.restore(self.snap)
        perturb_section(self.sim, np.asarray(z, dtype=float) - self.z0)
        rec = self.sim.run_to_impact()
        return np.full(3, np.nan) if rec is None else np.array(rec.section, dtype=float)

    def predicted(self) -> dict:
        """Output following: lambda = Q-bar xi1 (eqs. 31-32 with R-bar = xi1) for both inertia
        variants, and two zeros (y follows y_d exactly). Passive: none (see the walker's own
        hybrid compass-gait model)."""
        if self.passive:
            from ballwalk_sim.theory import compass_gait as cg
            from ballwalk_sim.walkers.semicircular_biped import PASSIVE_GUESS

            gait = cg.fixed_point(self.p_true, np.array(PASSIVE_GUESS), settle=4)
            return {
                "model": "hybrid-ODE compass gait (walker's own)",
                "multipliers": linear_map_multipliers(gait.jacobian)
                if getattr(gait, "jacobian", None) is not None
                else gait.eigenvalues,
            }
        from ballwalk_sim.theory import semicircular_biped_reference as ref
        from ballwalk_sim.theory.semicircular_biped import predict

        out: dict = {}
        for variant in ("paper", "linear"):
            a = predict(self.p_nom, self.spec.tset, variant)
            out[f"lambda_{variant}"] = a.multiplier if a.valid else None
        nl = ref.reference(self.p_true, self.spec.tset, "nonlinear")
        out["lambda_nonlinear"] = (
            nl.qbar_fd * nl.xi1
            if nl.valid and nl.qbar_fd is not None and nl.xi1 is not None
            else None
        )
        out["multipliers"] = [out["lambda_linear"], 0.0, 0.0]
        return out


def biped_floquet(
    scenario, delta: Sequence[float] = (1e-3, 5e-3, 5e-3), max_iter: int = 3
) -> FloquetResult:
    """Floquet multipliers of the biped's MuJoCo limit cycle beside the theory's."""
    section = BipedSection(scenario)
    res = floquet(
        section,
        section.z0,
        labels=BIPED_LABELS,
        delta=np.asarray(delta),
        tol=1e-9,
        max_iter=max_iter,
    )
    res.extra.update(
        {
            "tset": None if section.passive else section.spec.tset,
            "passive": section.passive,
            "prediction": section.predicted(),
        }
    )
    return res


# --- the ball walker: MuJoCo's return map at the impact section ------------------------------

BALL_WALKER_LABELS = [
    "theta0",
    "theta1",
    "theta2",
    "l",
    "theta0dot",
    "theta1dot",
    "theta2dot",
    "ldot",
]
# finite-difference steps: rad, rad, rad, m, then rad/s, rad/s, rad/s, m/s
BALL_WALKER_DELTA = (1e-4, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3)


def ball_walker_scenario(
    speed: float = 0.2,
    reset: bool = True,
    params: dict[str, float] | None = None,
    controller: str | None = None,
):
    """The scenario whose limit cycle the ball-walker Floquet analysis linearizes: the MuJoCo
    walker in ``kinematic`` swing mode on the paper-literal (unbounded-qc-) plan, T = 0.5 s,
    no noise, no push, and the paper's reset (no speed correction: its window of past roll
    biases is a state outside the section, so the map would not be a function of x+)."""
    from ballwalk_sim.sim.scenario import Scenario

    return Scenario(
        "ball-walker",
        steps=1,
        params=dict(params or {}),
        controller=controller,
        options={
            "swing": "kinematic",
            "bounded": False,
            "speed": float(speed),
            "step_time": 0.5,
            "reset": bool(reset),
            "speed_correction": False,
        },
    )


class BallWalkerSection:
    """MuJoCo's return map of the ball walker at the impact section (kinematic swing mode).

    Section: the impact, at the walker's clock t = T after the previous one (the step is
    time-based, so the section fixes the phase, not a state coordinate). Section coordinates:
    the new stance leg's post-impact linear state x+ = (theta0, theta1, theta2, l and rates;
    rad, m, rad/s, m/s) as the walker's observer reads it. theta0 is the new foot's own
    coordinate (its contact angle on the cylinder minus theta1), re-zeroed at each step by
    the support exchange, so it is a genuine coordinate and stays in the section; what the
    section drops are the symmetries (the cylinder's horizontal position and rotation angle,
    the torso's absolute angle) and the massless swing leg (its path is re-planned from the
    support exchange every step). One evaluation = the walker's own ``BallWalkerRun.run`` for
    one step from a fresh placement at x (``init_perturbation`` = x - plan x0): single support
    under the LQR law with real contacts, then the collision model (and the Section V reset
    when on) at t = T, and the observer's x+ of the new stance leg.
    """

    def __init__(self, scenario) -> None:
        from dataclasses import replace

        from ballwalk_sim.sim.ball_walker_setup import setup_for

        setup = setup_for(scenario)
        opts = setup.options
        if opts.swing != "kinematic" or opts.speed_correction or opts.noise_sigma > 0:
            raise NoGaitError("the ball-walker section map needs kinematic swing, no noise")
        self.opts = replace(opts, steps=1, push=None, init_perturbation={})
        self.setup = replace(setup, options=self.opts)
        self.plant = setup.plant
        self.theory = setup.theory
        if self.theory.x0 is None:
            raise NoGaitError(getattr(self.theory.plan, "message", "") or "no exact cyclic gait")
        self.x0 = np.asarray(self.theory.x0, dtype=float)
        self.evaluations = 0

    def run_one(self, x: np.ndarray):
        """One MuJoCo step from the post-impact state x (a RolloutResult)."""
        from dataclasses import replace

        from ballwalk_sim.sim.ball_walker import BallWalkerRun
        from ballwalk_sim.sim.ball_walker_options import STATE_NAMES

        pert = {name: float(x[i] - self.x0[i]) for i, name in enumerate(STATE_NAMES)}
        opts = replace(self.opts, init_perturbation=pert)
        self.evaluations += 1
        return BallWalkerRun(self.plant, self.theory, opts).run()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x+ of step k -> x+ of step k + 1 (NaN where the step fails)."""
        res = self.run_one(np.asarray(x, dtype=float))
        if res.status != "ok" or not res.steps or "x_plus" not in res.steps[0]:
            return np.full(8, np.nan)
        return np.asarray(res.steps[0]["x_plus"], dtype=float)


class LinearBallWalkerSection:
    """The same return map on the paper's linear model (``walk_linear`` for one step from x):
    exact ZOH single support under the LQR law (eq. (1)), then the same touchdown (Section V
    reset or the plan's qc-) and the plant's collision map (17)-(29)."""

    def __init__(self, mj: BallWalkerSection) -> None:
        self.mj = mj

    def walk(self, x: np.ndarray):
        from ballwalk_sim.sim.ball_walker_setup import run_linear

        return run_linear(self.mj.setup, x_init=np.asarray(x, dtype=float))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        res = self.walk(x)
        if res.status != "ok" or "x_plus" not in res.steps[0]:
            return np.full(8, np.nan)
        return np.asarray(res.steps[0]["x_plus"], dtype=float)

    def stance_transition(self) -> np.ndarray:
        """Exact single-support map x- = Phi_d x+ of the sampled LQR loop (8x8): the ZOH
        discretization (Ad, Bd) over one control period, (Ad - Bd K)^(T / period)."""
        from ballwalk_sim.theory.ball_walker.dynamics import linear_model
        from ballwalk_sim.theory.ball_walker.linear_walk import zoh

        th = self.mj.theory
        h = th.period
        lm = linear_model(th.p_plant)
        Ad, Bd = zoh(lm.A, lm.B, h)
        n = round(th.plan.step_time / h)
        return np.linalg.matrix_power(Ad - Bd @ th.K, n)

    def chain_rule_jacobian(self, x_star: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """dP/dx at x* by the chain rule: the exact Phi_d times the central-difference
        Jacobian of the touchdown + impact map (x-, x_start) -> x+ (the reset reads x_start's
        rates in (40)): J = D_1 g Phi_d + D_2 g."""
        from ballwalk_sim.theory.ball_walker.linear_walk import touchdown_impact

        th, o = self.mj.theory, self.mj.opts
        phi = self.stance_transition()
        x_minus = phi @ x_star

        def g(z: np.ndarray) -> np.ndarray:
            err, imp = touchdown_impact(
                th.p_plant, th.p_nom, th.plan, th.K, th.cspec, z[:8], z[8:], o.reset, o.bounded
            )
            if err is not None or imp is None:
                return np.full(8, np.nan)
            return np.asarray(imp.x_plus, dtype=float)

        z = np.concatenate([x_minus, x_star])
        D = jacobian_central(_as_many(g, False), z, np.concatenate([delta, delta]))
        return D[:, :8] @ phi + D[:, 8:]


def ball_walker_floquet(
    scenario,
    delta: Sequence[float] = BALL_WALKER_DELTA,
    max_iter: int = 3,
    linear: bool = True,
) -> FloquetResult:
    """Floquet multipliers of the MuJoCo ball walker's limit cycle (kinematic swing mode,
    impact section) beside the linear model's: the same finite-difference multipliers of
    ``walk_linear``'s step map at its own fixed point, and the chain-rule ones (exact Phi_d,
    finite-difference touchdown/impact map). Both fixed points start from the plan's x0."""
    section = BallWalkerSection(scenario)
    d = np.asarray(delta, dtype=float)
    res = floquet(
        section, section.x0, labels=BALL_WALKER_LABELS, delta=d, tol=1e-9, max_iter=max_iter
    )
    o = section.opts
    res.extra.update(
        {
            "variant": o.variant,
            "swing": o.swing,
            "reset": o.reset,
            "speed": o.speed,
            "step_time": o.step_time,
            "bounded_plan": o.bounded,
            "plan_x0": section.x0,
            "fixed_point_minus_plan_x0": res.fixed_point - section.x0,
            "mujoco_evaluations": section.evaluations,
        }
    )
    if linear:
        res.extra["prediction"] = ball_walker_prediction(section, d)
    return res


def ball_walker_prediction(section: BallWalkerSection, delta: np.ndarray) -> dict:
    """The linear model's multipliers of the same return map (finite differences at its own
    fixed point, with the same delta; and the chain-rule Jacobian), and Phi_d's alone."""
    lin = LinearBallWalkerSection(section)
    fd = floquet(lin, section.x0, labels=BALL_WALKER_LABELS, delta=delta, tol=1e-12, max_iter=5)
    J = lin.chain_rule_jacobian(fd.fixed_point, delta)
    chain = linear_map_multipliers(J)
    rs = section.theory.cspec.reset
    return {
        "model": "linear model (1) + collision map (walk_linear, one step)",
        # the reset aims (39)-(40) at (1 - k) times the measured CoM / rate error: with the
        # impact placing the leg where the reset asks, 1 - k_p and 1 - k_s are multipliers
        "reset_gain_multipliers": [1.0 - rs.k_p, 1.0 - rs.k_s] if section.opts.reset else None,
        "multipliers": fd.multipliers,
        "spectral_radius": fd.spectral_radius,
        "fixed_point": fd.fixed_point,
        "residual": fd.residual,
        "fd_error": fd.fd_error,
        "multipliers_fd_change": fd.extra["multipliers_fd_change"],
        "jacobian": fd.jacobian,
        "multipliers_chain_rule": chain,
        "spectral_radius_chain_rule": float(np.max(np.abs(chain))),
        "chain_rule_minus_fd": float(np.max(np.abs(J - fd.jacobian))),
        "stance_multipliers": linear_map_multipliers(lin.stance_transition()),
    }
