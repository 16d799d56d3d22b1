"""What a ball-walker rollout receives, assembled from its scenario: the plant, the controller's
nominal theory and the plan (theory -> plan -> run); and the two rollouts that take it.

The run modules (``sim.ball_walker``, ``theory.ball_walker.linear_walk``) never build a model
or a plan themselves; every caller (the walker plug-in, the comparisons in ``analysis``, the
benchmarks) goes through ``setup_for`` here, so the MuJoCo run and the linear prediction of one
scenario walk the same optimum of the same nominal model.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from ballwalk_sim.errors import BallwalkError, NoGaitError
from ballwalk_sim.plant import Plant, load_plant
from ballwalk_sim.sim.ball_walker import WALKER, BallWalkerRun
from ballwalk_sim.sim.ball_walker_mujoco_plan import mujoco_gait_plan
from ballwalk_sim.sim.ball_walker_mujoco_reset import identified_step
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.result import ERROR, NO_GAIT, RolloutResult
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.collision import IMPACT_MODELS
from ballwalk_sim.theory.ball_walker.gait import GaitPlan
from ballwalk_sim.theory.ball_walker.linear_walk import walk_linear
from ballwalk_sim.theory.ball_walker.nominal import Theory, build_theory
from ballwalk_sim.theory.ball_walker.nonlinear_gait import (
    committed_start_plan,
    get_nonlinear_plan,
    get_widened_nonlinear_plan,
)
from ballwalk_sim.theory.ball_walker.params import (
    MODEL,
    PARAMETERS,
    BallWalkerParams,
    with_swing_mass,
)
from ballwalk_sim.theory.ball_walker.plan_cache import DEFAULT_STARTS, cached, get_plan
from ballwalk_sim.theory.ball_walker.reset_identified import IDENTIFIED_RESETS
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec, load_controller_spec


@dataclass(frozen=True)
class Setup:
    """One scenario's plant, its parsed options and the controller's theory (with the plan)."""

    scenario: Scenario
    options: BallWalkerOptions
    plant: Plant
    theory: Theory


def plant_for(scenario: Scenario) -> Plant:
    """The (possibly perturbed) plant the scenario runs on: the MJCF with the scenario's
    variant and nominal values applied, then the plant-only ``--param`` overrides."""
    model = scenario.options.get("model") or MODEL
    return load_plant(model, PARAMETERS, scenario.params, scenario.variant, scenario.nominal)


def nominal_plant(scenario: Scenario) -> Plant:
    """The controller's nominal model: the same MJCF, variant and nominal values without the
    plant-only overrides."""
    model = scenario.options.get("model") or MODEL
    return load_plant(model, PARAMETERS, {}, scenario.variant, scenario.nominal)


def nominal_params(scenario: Scenario) -> BallWalkerParams:
    """The controller's nominal parameters (see ``nominal_plant``)."""
    return BallWalkerParams.from_model(nominal_plant(scenario).model)


def controller_spec(scenario: Scenario) -> BallWalkerSpec:
    """The scenario's controller spec (controllers/ball_walker_lqr.toml and its overrides),
    with the plan's realizability constraints on for a MuJoCo run (scenario option
    ``realizable``: default true there; the linear model keeps the spec's, problem (33)) and the
    scenario option ``impact_model`` (if given) as the collision model's impact model."""
    spec = load_controller_spec(scenario.controller, scenario.controller_overrides)
    o = scenario.options
    realizable = o.get("realizable")
    if realizable is None:  # an explicit controller override gait.realizable is kept
        overridden = "gait.realizable" in (scenario.controller_overrides or {})
        realizable = spec.gait.realizable if overridden or o.get("linear") else True
    spec = dataclasses.replace(
        spec, gait=dataclasses.replace(spec.gait, realizable=bool(realizable))
    )
    impact_model = o.get("impact_model") or spec.collision.impact_model
    if impact_model not in IMPACT_MODELS:
        raise BallwalkError(
            f"impact model must be one of {', '.join(IMPACT_MODELS)}, got '{impact_model}'"
        )
    return dataclasses.replace(
        spec, collision=dataclasses.replace(spec.collision, impact_model=str(impact_model))
    )


def setup_for(scenario: Scenario) -> Setup:
    """Parse the options, build the plant, the nominal model, K, Phi(T) and the plan."""
    o = BallWalkerOptions.from_scenario(scenario)
    plant = plant_for(scenario)
    p_nom = nominal_params(scenario)
    if o.swing_mass != "none":  # the real swing leg in the single-support model of both
        p_nom = with_swing_mass(p_nom, nominal_plant(scenario).model, o.swing_mass)
    cspec = controller_spec(scenario)
    o = dataclasses.replace(o, impact_model=cspec.collision.impact_model)
    plan = None
    inputs = (p_nom, cspec, o.speed, o.step_time, o.bounded, o.plan_box, o.plan_rate_box)
    if o.plan_model == "nonlinear":  # a committed warm start for these inputs (seconds)
        plan = committed_start_plan(*inputs, o.sole_margin)
    # a rate box or x0 box given: the nonlinear plan continues from its own widened linear
    # starts (no multistart linear plan needed)
    widened = o.plan_rate_box is not None or o.plan_box != "auto"
    if plan is None and o.plan_model == "nonlinear" and widened:
        plan = get_widened_nonlinear_plan(*inputs, o.sole_margin)
    if o.plan_model == "mujoco":  # seeded from the bounded realizable linear plan
        plan = mujoco_plan_for(scenario, o, p_nom, cspec)
    if plan is None:
        starts = o.starts or DEFAULT_STARTS
        plan = get_plan(p_nom, cspec, o.speed, o.step_time, o.bounded, starts, 0, o.workers)
        # the nonlinear plan continues from the linear optima
        if o.plan_model == "nonlinear" and plan.best is not None:
            plan = get_nonlinear_plan(
                p_nom, cspec, plan, o.plan_box, o.plan_rate_box, sole_margin=o.sole_margin
            )
    p_plant = with_swing_mass(BallWalkerParams.from_model(plant.model), plant.model, o.swing_mass)
    theory = build_theory(
        p_nom,
        p_plant,
        cspec,
        plan,
        step_time=o.step_time,
        control_period=float(o.control_period or cspec.walk.control_period),
        plan_model=o.plan_model,
        reset_model=o.reset_model,
    )
    return Setup(scenario, o, plant, identify_reset(scenario, o, theory))


def identify_reset(scenario: Scenario, o: BallWalkerOptions, theory: Theory) -> Theory:
    """The theory with the MuJoCo-identified reset pieces (``reset_model`` mujoco or
    mujoco-deadbeat, contact swing, a plan): identified on the NOMINAL plant about the plan's orbit
    (``sim.ball_walker_mujoco_reset``); otherwise ``theory`` unchanged."""
    identified = o.reset_model in IDENTIFIED_RESETS
    if not identified or o.swing != "contact" or o.linear or theory.x0 is None:
        return theory
    step = identified_step(nominal_plant(scenario), theory, o)
    return dataclasses.replace(theory, identified=step)


def mujoco_plan_for(
    scenario: Scenario, o: BallWalkerOptions, p_nom: BallWalkerParams, cspec: BallWalkerSpec
) -> GaitPlan:
    """The plan cyclic on MuJoCo's contact step for the scenario (``get_mujoco_plan``), seeded
    from the bounded realizable linear plan. MuJoCo's impact is its own, so the plan does not
    depend on the collision model: the seed is planned with the paper's map whatever the
    scenario's ``impact_model`` (which still sets the records' collision-model comparison),
    and with the realizability constraints unless the scenario turns them off."""
    realizable = True if o.realizable is None else o.realizable  # --no-realizability kept
    cspec = dataclasses.replace(
        cspec,
        collision=dataclasses.replace(cspec.collision, impact_model="paper"),
        gait=dataclasses.replace(cspec.gait, realizable=realizable),
    )
    starts = o.starts or DEFAULT_STARTS
    seed = get_plan(p_nom, cspec, o.speed, o.step_time, True, starts, 0, o.workers)
    return get_mujoco_plan(nominal_plant(scenario), p_nom, cspec, seed, scenario)


MUJOCO_PLAN_CACHE = "mujoco-4"  # the MuJoCo plan problem version (4: rigid steps per map)


def get_mujoco_plan(
    nominal: Plant, p_nom: BallWalkerParams, cspec: BallWalkerSpec, seed: GaitPlan, scenario
) -> GaitPlan:
    """The plan cyclic on the nominal MuJoCo contact step (``mujoco_gait_plan``) from the rigid
    plan ``seed``, from the plan cache (keyed also by MuJoCo's version, the compiled nominal
    model's numbers and the planner's settings) or computed."""
    from ballwalk_sim.sim import ball_walker_mujoco_plan as mp

    m = nominal.model
    model_bytes = b"".join(
        np.ascontiguousarray(a).tobytes()
        for a in (
            m.opt.timestep,
            m.geom_size,
            m.geom_friction,
            m.geom_solref,
            m.geom_solimp,
            m.body_mass,
            m.body_inertia,
            m.dof_damping,
            m.actuator_gainprm,
            m.actuator_biasprm,
            m.actuator_ctrlrange,
        )
    )
    best = seed.best
    text = repr(
        (
            MUJOCO_PLAN_CACHE,
            mujoco.__version__,
            hashlib.sha256(model_bytes).hexdigest(),
            p_nom.key(),
            repr(cspec),
            scenario.variant,
            sorted(scenario.nominal.items()),
            float(seed.speed),
            float(seed.step_time),
            (mp.WALK_STEPS, mp.SPEED_STEP, mp.SPEED_STEP_MIN, mp.MAX_ITER),
            (mp.FIX_TOL, mp.SPEED_TOL),
            None if best is None else tuple(np.round(best.x0, 12)),
            None if best is None else tuple(np.round(best.qc_minus, 12)),
        )
    )
    key = "mj-" + hashlib.sha256(text.encode()).hexdigest()[:20]
    return cached(
        key, lambda: mujoco_gait_plan(p_nom, cspec, seed, scenario.variant, scenario.nominal)
    )


def mujoco_plan(
    variant: str, speed: float, step_time: float, **options
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The plan cyclic on the nominal MuJoCo contact step for (variant, speed rad/s, step time
    s; ``options``: further Scenario options, e.g. starts): (x0 (8,), qc- (5,), the report
    dict). NoGaitError (one line) when there is none."""
    opts = {"swing": "contact", "plan_model": "mujoco", "reset": False, **options}
    opts.update(speed=float(speed), step_time=float(step_time))
    th = setup_for(Scenario("ball-walker", steps=1, variant=variant, options=opts)).theory
    if th.x0 is None or th.qc_minus is None:
        raise NoGaitError(getattr(th.plan, "message", "") or "no MuJoCo cyclic gait")
    return np.asarray(th.x0, float), np.asarray(th.qc_minus, float), dict(th.plan.stats)


def run_linear(
    setup: Setup,
    x_init: np.ndarray | None = None,
    trajectory: list[tuple[int, np.ndarray]] | None = None,
) -> RolloutResult:
    """The paper's linear model walking the setup's plan (plant/controller split, ZOH at the
    control period, noise, Section V on or off): the linear prediction of a MuJoCo run.
    ``x_init``: the first step's initial state instead of the plan's x0; ``trajectory``: gets
    (step, state) at every control instant (``walk_linear``)."""
    th, o = setup.theory, setup.options
    result = walk_linear(
        th.p_plant,
        th.p_nom,
        th.plan,
        th.K,
        steps=o.steps,
        noise_sigma=o.noise_sigma,
        seed=o.seed,
        reset_on=o.reset,
        control_period=th.period,
        spec=th.cspec,
        bounded=o.bounded,
        x_init=x_init,
        trajectory=trajectory,
    )
    result.summary["variant"] = o.variant
    result.summary["impact_model"] = o.impact_model
    result.summary["swing_mass"] = o.swing_mass
    result.summary["swing_compensation"] = o.swing_compensation
    return result


def linear_prediction(scenario: Scenario) -> RolloutResult:
    """``run_linear`` of the scenario's setup (same plan, plant, noise, seed and reset)."""
    return run_linear(setup_for(scenario))


def no_gait_result(setup: Setup) -> RolloutResult | None:
    """The MuJoCo rollout's result when the plan has no cyclic gait to start from, else None."""
    opts, theory = setup.options, setup.theory
    if theory.x0 is not None:
        return None
    msg = getattr(theory.plan, "message", "") or "no exact cyclic gait"
    summary = {
        "sim": "mujoco",
        "variant": opts.variant,
        "swing": opts.swing,
        "plan_model": opts.plan_model,
        "impact_model": opts.impact_model,
        "swing_mass": opts.swing_mass,
        "swing_compensation": opts.swing_compensation,
    }
    return RolloutResult(WALKER, NO_GAIT, msg, [], summary)


def mujoco_rollout(setup: Setup, record_trace: bool = False) -> RolloutResult:
    """The setup's MuJoCo rollout. Physical failures are statuses; bad input raises
    BallwalkError."""
    opts, theory = setup.options, setup.theory
    no_gait = no_gait_result(setup)
    if no_gait is not None:
        return no_gait
    if opts.swing == "contact" and not opts.bounded and not opts.reset_bounded:
        raise BallwalkError(
            "--swing contact needs the bounded plan (the unbounded optimum's swing velocity "
            "cannot be produced by a servoed leg); use --swing kinematic with --unbounded"
        )
    try:
        return BallWalkerRun(setup.plant, theory, opts, record_trace).run()
    except mujoco.FatalError as exc:  # pragma: no cover - MuJoCo aborts are statuses
        summary = {
            "sim": "mujoco",
            "variant": opts.variant,
            "impact_model": opts.impact_model,
            "swing_mass": opts.swing_mass,
            "swing_compensation": opts.swing_compensation,
        }
        return RolloutResult(WALKER, ERROR, f"MuJoCo: {exc}", [], summary)


def run_mujoco(scenario: Scenario, record_trace: bool = False) -> RolloutResult:
    """``mujoco_rollout`` of the scenario's setup."""
    return mujoco_rollout(setup_for(scenario), record_trace)
