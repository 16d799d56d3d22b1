"""The ball walker plugged into the spine: CLI, rollout dispatch (linear model or MuJoCo)
and the `ballwalk validate` section.

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball". Theory (``ballwalk_sim.theory.ball_walker``): linear model (1)-(2), LQR,
collision QP (27)-(29), cyclic-gait optimizer (33), swing-leg reset (Section V), linear-model
walking. MuJoCo (``ballwalk_sim.sim.ball_walker``): the same gait with real contacts; its
inputs (plant, nominal theory, plan) come from ``ballwalk_sim.sim.ball_walker_setup``.

Parameters (``--param NAME=VALUE``, SI units), read back from models/ball_walker.xml:
r0, m0, I0, m1, I1, m2, I2, L0, l_heel, l_toe, timestep, friction, gravity. A ``--param``
perturbs the plant only; the controller (K, plan, reset) keeps the nominal model.

Scenario options (``sim.ball_walker_options.BallWalkerOptions``): speed (rad/s, default 0.2),
step_time (s, 0.5), linear (bool: the paper's linear model instead of MuJoCo), reset (Section V
on, default true), bounded (bounded qc- plan, default true; false = paper-literal), swing
('kinematic' | 'contact', MuJoCo only), starts (random starts of the plan, default 100), model
(MJCF path), workers, control_period, speed_correction, reset_bounded, plan_model,
impact_model, swing_mass ('none' | 'lumped': the swing leg in the controller's single-support
model, contact swing only), swing_compensation ('none' | 'actuated': a stance feed-forward
against the real swing foot's reaction, contact swing only).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, get_type_hints

import numpy as np

from ballwalk_sim.analysis.ball_walker_validation import validate_mujoco
from ballwalk_sim.analysis.compare import THEORY_VS_THEORY, ComparisonRow
from ballwalk_sim.cli_common import (
    add_plant_options,
    add_rollout_options,
    add_variant_option,
    finish_rollout,
    format_table,
    print_json,
    scenario_from_args,
)
from ballwalk_sim.control.ball_walker import LEGS
from ballwalk_sim.control.ball_walker_swing_reaction import SWING_COMPENSATIONS
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.formatting import cell
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.plant import Plant, load_plant, parse_param_overrides
from ballwalk_sim.plots.ball_walker import fig4_cost, fig5_energy, walk_figure
from ballwalk_sim.sim.ball_walker_mjcf import SWING_MODES
from ballwalk_sim.sim.ball_walker_options import (
    DEFAULT_SPEED,
    DEFAULT_STEP_TIME,
    OPTION_NAMES,
    STATE_NAMES,
    BallWalkerOptions,
    bounded_default,
    check_positive,
    check_step_time,
)
from ballwalk_sim.sim.ball_walker_prediction import ball_walker_prediction
from ballwalk_sim.sim.ball_walker_setup import (
    controller_spec,
    mujoco_rollout,
    plant_for,
    run_linear,
    setup_for,
)
from ballwalk_sim.sim.prediction import Prediction
from ballwalk_sim.sim.result import RolloutResult
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.collision import IMPACT_MODELS
from ballwalk_sim.theory.ball_walker.gait import GaitPlan, plan_gait
from ballwalk_sim.theory.ball_walker.nominal import PLAN_MODELS
from ballwalk_sim.theory.ball_walker.params import (
    MODEL,
    PARAMETERS,
    SWING_MASS_MODELS,
    BallWalkerParams,
    with_swing_mass,
)
from ballwalk_sim.theory.ball_walker.plan_cache import get_plan
from ballwalk_sim.theory.ball_walker.reset import RESET_MODELS
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec, load_controller_spec
from ballwalk_sim.variants import PAPER, check_variant

NAME = "ball-walker"
TRACK_BODY = "cylinder"

__all__ = ["MODEL", "NAME", "OPTIONS", "PARAMETERS", "TRACK_BODY", "controller_spec"]

# Scenario options and their types, checked by ballwalk_sim.scenario_check before a run: the
# BallWalkerOptions fields of those names, the swing and plan models as their allowed values
_HINTS = get_type_hints(BallWalkerOptions)
OPTIONS: dict[str, Any] = {
    **{name: _HINTS[name] for name in OPTION_NAMES},
    "swing": tuple(SWING_MODES),
    "plan_model": tuple(PLAN_MODELS),
    "impact_model": tuple(IMPACT_MODELS),
    "swing_mass": tuple(SWING_MASS_MODELS),
    "swing_compensation": tuple(SWING_COMPENSATIONS),
}
INIT_PERTURBATION = STATE_NAMES  # added to the plan's initial state (MuJoCo runs)
NOMINAL_PARAMETERS = True  # Scenario.nominal sets plant and controller (sim.ball_walker_setup)


def check_options(scenario: Scenario) -> None:
    """What OPTIONS cannot say (called by scenario_check): the linear walk starts on the plan,
    so an init_perturbation there would be silently ignored."""
    if scenario.options.get("linear") and scenario.init_perturbation:
        raise BallwalkError("init_perturbation applies to MuJoCo runs only, not linear = true")


# --- runs -------------------------------------------------------------------------------------


def make_plant(scenario: Scenario) -> Plant:
    """The walker contract's plant: the scenario's (possibly perturbed) MJCF."""
    return plant_for(scenario)


def run_scenario(scenario: Scenario, record_trace: bool = False) -> RolloutResult:
    """Linear model (option linear) or full MuJoCo, on the scenario's one setup."""
    setup = setup_for(scenario)
    if not setup.options.linear:
        return mujoco_rollout(setup, record_trace=record_trace)
    result = run_linear(setup)
    result.summary["plan_fraction_exact"] = setup.theory.plan.fraction_exact
    if scenario.push is not None:
        result.summary["note"] = "push is not modelled by the linear walk"
    return result


def prediction(scenario: Scenario, kind: str, times: np.ndarray) -> Prediction:
    """The video's ghost: the ``kind`` ('linear' (1)-(2) | 'nonlinear') model walking the
    rollout's own setup (plan, K, reset, noise draws) from its start state, sampled at
    ``times`` (s)."""
    return ball_walker_prediction(setup_for(scenario), kind, plant_for(scenario).model, times)


def video_phase(scenario: Scenario) -> Callable[[int, float], str]:
    """(step, s since the step began) -> the phase the caption shows."""
    T = BallWalkerOptions.from_scenario(scenario).step_time

    def phase(step: int, t: float) -> str:
        return f"single support on leg {LEGS[step % 2]} ({min(t, T):.2f} s of T = {T:g} s)"

    return phase


def video_scenario(quick: bool) -> Scenario:
    """The run `ballwalk validate` films: the configuration that walks in MuJoCo (kinematic
    swing, paper-literal plan, Section V reset with the speed correction); 22 steps of 0.5 s
    in the full run (at least 10 s of motion)."""
    options: dict[str, Any] = {"swing": "kinematic", "bounded": False, "speed_correction": True}
    return Scenario(NAME, steps=4 if quick else 22, options=options)


# --- CLI ----------------------------------------------------------------------------------------


def emit_plan(plan: GaitPlan, args: argparse.Namespace, write: Callable[..., Any]) -> bool:
    """`plan`'s --out (``write(plan, out, variant)``) and --json; True when the JSON was
    printed (the table is not)."""
    if args.out is not None:
        write(plan, Path(args.out), args.variant)
    if args.json:
        print_json(plan_json(plan, args.variant))
        return True
    return False


def _rigid_step(stats: dict[str, Any], model: str) -> tuple:
    """(max |G(x0) - x0| with the paper's and the rigid-lump map, single-support speed) of the
    MuJoCo plan's report for rigid ``model``."""
    e = stats[f"{model}_model"]
    return e["residual_max"], e["residual_max_rigid_lump"], e["speed"]


def _mujoco_plan_cli(args: argparse.Namespace) -> int:
    """`plan ball-walker --plan-model mujoco`: the plan cyclic on the nominal MuJoCo contact
    step (``sim.ball_walker_mujoco_plan``), its report as the plan JSON or a table."""
    from ballwalk_sim.errors import NoGaitError

    if args.unbounded or args.swing_mass != "none" or args.model:
        raise BallwalkError(
            "--plan-model mujoco is the bounded contact-swing plan on the packaged MJCF: drop "
            "--unbounded / --swing-mass / --model"
        )
    check_variant(args.variant, NAME)
    options: dict[str, Any] = {
        "swing": "contact",
        "plan_model": "mujoco",
        "reset": False,
        "speed": args.speed,
        "step_time": args.step_time,
        "starts": args.starts,
        "workers": args.workers,
    }
    if args.impact_model is not None:
        options["impact_model"] = args.impact_model
    nominal = parse_param_overrides(args.param)
    scenario = Scenario(
        NAME,
        steps=1,
        variant=args.variant,
        nominal=nominal,
        controller=args.controller,
        options=options,
    )
    plan = setup_for(scenario).theory.plan
    if plan is None or plan.best is None:
        raise NoGaitError(getattr(plan, "message", "") or "no MuJoCo cyclic gait")
    if emit_plan(plan, args, write_plan_json):
        return 0
    st = plan.stats
    rows = [
        ["variant", args.variant],
        ["plan model", "mujoco (cyclic on the nominal MuJoCo contact step, reset off)"],
        ["speed target / walk (rad/s)", (st["speed_target"], st["walk_speed"])],
        ["max |x+ - x0| of the walk's cycle", st["cycle_residual_max"]],
        ["max |F(x0) - x0|, one step from rest", st["step_from_rest_residual_max"]],
        ["max |x0 - rigid seed x0|", st["x0_minus_seed_max"]],
        ["min stance normal force (N)", st["stance_normal_force_min"]],
        [
            "worst friction ratio sole, floor",
            (st["friction_ratio_sole_max"], st["friction_ratio_floor_max"]),
        ],
        ["theta1 range / sole limits (rad)", (st["theta1_range"], st["sole_limits"])],
        ["sole margin (rad)", st["sole_margin_achieved"]],
        ["realizable (force, friction, sole)", st["realizable"]],
        *(
            [f"{m} model: max |G(x0) - x0| paper / rigid-lump map, speed", _rigid_step(st, m)]
            for m in ("nonlinear", "linear")
        ),
        ["MuJoCo walks / start", (st["mujoco_evaluations"], st.get("start"))],
        ["wall time (s)", plan.wall_s],
    ]
    print(format_table(["quantity", "value"], rows))
    b = plan.best
    print(f"x0 = {np.array2string(b.x0, precision=5)}")
    print(f"qc- = {np.array2string(b.qc_minus, precision=4)}")
    return 0


def _plan_cli(args: argparse.Namespace) -> int:
    if args.plan_model == "mujoco":
        return _mujoco_plan_cli(args)
    if args.starts < 1:
        raise BallwalkError(f"--starts must be >= 1, got {args.starts}")
    if args.workers < 1:
        raise BallwalkError(f"--workers must be >= 1, got {args.workers}")
    overrides = parse_param_overrides(args.param)
    model = args.model or MODEL
    check_variant(args.variant, NAME)
    plant = load_plant(model, PARAMETERS, overrides, args.variant)
    p = with_swing_mass(BallWalkerParams.from_model(plant.model), plant.model, args.swing_mass)
    cspec = with_impact_model(load_controller_spec(args.controller), args.impact_model)
    if args.realizable:
        cspec = dataclasses.replace(cspec, gait=dataclasses.replace(cspec.gait, realizable=True))
    check_positive(args.speed, "--speed")
    check_step_time(args.step_time, "--step-time")
    plan = plan_gait(
        p,
        args.speed,
        args.step_time,
        args.starts,
        args.seed,
        args.workers,
        not args.unbounded,
        cspec,
    )
    if plan.best is None:  # infeasible: a one-line error (exit 2), nothing written
        from ballwalk_sim.errors import NoGaitError

        raise NoGaitError(plan.message or f"no exact cyclic gait among {args.starts} starts")
    if emit_plan(plan, args, write_plan_outputs):
        return 0
    st = plan.stats
    rows = [
        ["variant", args.variant],
        ["impact model", cspec.collision.impact_model],
        ["swing mass", args.swing_mass],
        ["mode", "bounded" if plan.bounded else "unbounded (paper-literal)"],
        ["starts", st["starts"]],
        ["fraction E < 1e-8", st["fraction_below_1e-8"]],
        ["fraction E < 1e-10 (exact)", plan.fraction_exact],
        ["fraction E < 1e-12", st["fraction_below_1e-12"]],
        ["distinct minima", st["distinct_minima"]],
        ["distinct exact minima", st["distinct_exact"]],
        ["rank corr |theta0+theta1| ~ energy", st["spearman_abs_theta01_energy"]],
        ["wall time (s)", plan.wall_s],
    ]
    real = st.get("realizability")
    if real is not None:
        rows += [
            ["realizability constraints", real["constraints"]],
            ["min stance normal force (N)", real["min_normal_force_sole"]],
            ["min floor normal force (N)", real["min_normal_force_floor"]],
            [
                "worst friction ratio sole, floor",
                (real["worst_friction_ratio_sole"], real["worst_friction_ratio_floor"]),
            ],
        ]
    print(format_table(["quantity", "value"], rows))
    if plan.best is not None:
        b = plan.best
        print(f"best (lowest-energy exact): x0 = {np.array2string(b.x0, precision=5)}")
        print(
            f"  energy {b.energy:.6g} N^2 m^2 s, cost {b.cost:.3g}, "
            f"qc- = {np.array2string(b.qc_minus, precision=4)}"
        )
    if plan.message:
        print(plan.message, file=sys.stderr)
    return 0


def plan_json(plan: GaitPlan, variant: str) -> dict[str, Any]:
    """The plan's JSON object, naming the model variant and the impact model it was planned
    with; no wall-clock timing (the same seed gives byte-identical JSON; the time goes to
    timing.json)."""
    body = plan.to_json()
    body.pop("wall_s", None)
    impact_model = plan.spec.collision.impact_model if plan.spec is not None else None
    swing_mass = "lumped" if plan.params is not None and plan.params.m_swing else "none"
    return {"variant": variant, "impact_model": impact_model, "swing_mass": swing_mass, **body}


def with_impact_model(cspec: BallWalkerSpec, impact_model: str | None) -> BallWalkerSpec:
    """``cspec`` with collision.impact_model set (None: unchanged)."""
    if impact_model is None:
        return cspec
    coll = dataclasses.replace(cspec.collision, impact_model=impact_model)
    return dataclasses.replace(cspec, collision=coll)


def add_swing_mass_option(parser: argparse.ArgumentParser) -> None:
    """``--swing-mass none|lumped``: the swing leg in the controller's single-support model."""
    parser.add_argument(
        "--swing-mass",
        choices=SWING_MASS_MODELS,
        default="none",
        help="swing leg in the single-support model of plan, LQR, Phi(T), nonlinear step and "
        "reset: none (the paper's massless swing leg, the default) or lumped (the MJCF's swing "
        "leg rigid with the lump, hanging along the stance leg; contact swing only)",
    )


def add_impact_model_option(parser: argparse.ArgumentParser) -> None:
    """``--impact-model paper|rigid-lump``: the collision map of plan, reset and impact."""
    parser.add_argument(
        "--impact-model",
        choices=IMPACT_MODELS,
        default=None,
        help="collision map (17)-(29) of the plan, the reset and the kinematic swing's impact: "
        "paper (17b as written, the default) or rigid-lump (the swing leg's lump share turns "
        "with the stance leg before the impact, as MuJoCo's rigid lump does)",
    )


def write_plan_json(plan: GaitPlan, out: Path, variant: str = PAPER) -> None:
    """plan.json and timing.json (wall time, s) in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "plan.json", plan_json(plan, variant))
    write_json_atomic(out / "timing.json", {"wall_s": plan.wall_s})


def write_plan_outputs(plan: GaitPlan, out: Path, variant: str = PAPER) -> list[Path]:
    """plan.json, timing.json (wall time, s) and the paper's Fig. 4 / Fig. 5 PNGs in ``out``."""
    write_plan_json(plan, out, variant)
    return [fig4_cost(plan, out / "fig4_cost.png"), fig5_energy(plan, out / "fig5_energy.png")]


def _rollout_bounded(args: argparse.Namespace) -> bool:
    """Which plan `rollout ball-walker` walks: --unbounded / --bounded if given, otherwise the
    options' default (``bounded_default``: paper-literal for the kinematic swing)."""
    if args.unbounded and args.bounded:
        raise BallwalkError("--bounded and --unbounded exclude each other")
    if args.unbounded or args.bounded:
        return bool(args.bounded)
    return bounded_default(bool(args.linear), args.swing)


def rollout_scenario(args: argparse.Namespace) -> Scenario:
    """The Scenario a `ballwalk rollout ball-walker` command line describes."""
    return scenario_from_args(
        NAME,
        args,
        speed=args.speed,
        step_time=args.step_time,
        linear=bool(args.linear),
        reset=not args.no_reset,
        bounded=_rollout_bounded(args),
        swing=None if args.linear else args.swing,
        plan_model=None if args.plan_model == "linear" else args.plan_model,
        starts=args.starts,
        reset_model=None if args.reset_model == "linear" else args.reset_model,
        sole_margin=args.sole_margin,
        plan_box=None if args.plan_box == "auto" else args.plan_box,
        plan_rate_box=args.plan_rate_box,
        realizable=False if args.no_realizability else None,
        impact_model=args.impact_model,
        swing_mass=None if args.swing_mass == "none" else args.swing_mass,
        swing_compensation=None if args.swing_compensation == "none" else args.swing_compensation,
    )


def _rollout_cli(args: argparse.Namespace) -> int:
    scenario = rollout_scenario(args)
    t0 = time.perf_counter()
    result = run_scenario(scenario, record_trace=args.video is not None or args.out is not None)
    wall = time.perf_counter() - t0
    s = result.summary
    human = (
        f"{NAME} ({'linear model' if args.linear else 'MuJoCo ' + str(args.swing)}, "
        f"variant {args.variant}, plan model {args.plan_model}, reset "
        f"{'off' if args.no_reset else args.reset_model}): "
        f"{result.status} after {len(result.steps)} steps; mean speed "
        f"{cell(s.get('mean_speed'), '.6g')} rad/s (target {args.speed}); theta1 in "
        f"[{cell(s.get('theta1_min'), '.4g')}, {cell(s.get('theta1_max'), '.4g')}] "
        f"rad; {wall:.1f} s" + (f"\n{result.message}" if result.message else "")
    )
    return finish_rollout(args, scenario, result, human, sys.modules[__name__])


def register_cli(commands) -> None:
    """`ballwalk plan ball-walker` and `ballwalk rollout ball-walker`."""
    pl = commands["plan"].add_parser(NAME, help="cyclic-gait optimization (33), many starts")
    pl.add_argument("--speed", type=float, default=DEFAULT_SPEED, help="mean roll rate, rad/s")
    pl.add_argument("--step-time", type=float, default=DEFAULT_STEP_TIME, help="step time T, s")
    pl.add_argument("--starts", type=int, default=100, help="random starts")
    pl.add_argument("--seed", type=int, default=0, help="RNG seed of the starts")
    pl.add_argument("--workers", type=int, default=1, help="parallel processes")
    pl.add_argument(
        "--unbounded", action="store_true", help="paper-literal fit: no bounds on qc- and impulses"
    )
    pl.add_argument(
        "--realizable",
        action="store_true",
        help="single-support realizability constraints (stance normal force >= margin, "
        "friction cones) at every control instant; default: problem (33) as written",
    )
    add_variant_option(pl, NAME)
    add_impact_model_option(pl)
    add_swing_mass_option(pl)
    pl.add_argument(
        "--plan-model",
        choices=("linear", "mujoco"),
        default="linear",
        help="linear: problem (33) on the paper's linear model (the default); mujoco: the "
        "contact swing's plan cyclic on the nominal MuJoCo contact step (reset off), seeded "
        "from the bounded realizable linear plan (--starts of it)",
    )
    pl.add_argument("--json", action="store_true", help="one JSON object on stdout")
    pl.add_argument("--out", type=Path, default=None, help="write plan.json, Fig. 4 and 5 here")
    add_plant_options(pl)
    pl.set_defaults(handler=_plan_cli)

    ro = commands["rollout"].add_parser(NAME, help="walk the ball walker (MuJoCo or --linear)")
    add_rollout_options(ro, steps=100)
    add_variant_option(ro, NAME)
    add_impact_model_option(ro)
    add_swing_mass_option(ro)
    ro.add_argument(
        "--swing-compensation",
        choices=SWING_COMPENSATIONS,
        default="none",
        help="contact swing: a stance feed-forward against the real swing foot's reaction, "
        "predicted on the nominal model along the servo's path: none (the paper's law), "
        "actuated (its force on theta2 and l cancelled) or endstate (its effect on the "
        "pre-impact state cancelled, least energy)",
    )
    ro.add_argument("--linear", action="store_true", help="the paper's linear model")
    ro.add_argument("--speed", type=float, default=DEFAULT_SPEED, help="mean roll rate, rad/s")
    ro.add_argument("--step-time", type=float, default=DEFAULT_STEP_TIME, help="step time T, s")
    ro.add_argument("--no-reset", action="store_true", help="Section V off")
    ro.add_argument(
        "--unbounded",
        action="store_true",
        help="walk the paper-literal (unbounded qc-) plan, unbounded (41) too",
    )
    ro.add_argument(
        "--bounded",
        action="store_true",
        help="walk the bounded-qc- plan (default for --linear and --swing contact)",
    )
    ro.add_argument(
        "--swing",
        choices=("kinematic", "contact"),
        default="kinematic",
        help="MuJoCo swing-leg mode: kinematic (massless leg, impact from the collision model; "
        "the default, the paper's configuration) or contact (real swing foot and MuJoCo's "
        "impact; at its plan's speed only with --plan-model mujoco --no-reset, on long-sole "
        "up to 0.09 rad/s; README)",
    )
    ro.add_argument(
        "--plan-model",
        choices=PLAN_MODELS,
        default="linear",
        help="MuJoCo: gait (33) on the linear model (the paper), on the rigid nonlinear "
        "single-support model (measured: exact realizable gaits at 0.05-0.1 rad/s with "
        "--plan-box sole --plan-rate-box 6, none at 0.2; README) or on the nominal MuJoCo "
        "contact step itself (mujoco: --swing contact, seeded from the bounded linear plan, "
        "made with the reset off; README)",
    )
    ro.add_argument("--starts", type=int, default=None, help="random starts of the plan (100)")
    ro.add_argument(
        "--reset-model",
        choices=RESET_MODELS,
        default="linear",
        help="Section V's prediction: Phi(T) (the paper), the rigid nonlinear step "
        "linearized about the planned orbit, or mujoco (contact swing: the nominal MuJoCo "
        "contact step's x- = c + A x identified about the plan's orbit, and the collision "
        "model corrected by its measured offset there)",
    )
    ro.add_argument(
        "--sole-margin",
        type=float,
        default=None,
        help="nonlinear plan: theta1 kept this far inside both sole limits, rad (0.03)",
    )
    ro.add_argument(
        "--plan-box",
        choices=("auto", "paper", "sole"),
        default="auto",
        help="nonlinear plan: x0 box (sole: theta1 over the whole sole)",
    )
    ro.add_argument(
        "--plan-rate-box",
        type=float,
        default=None,
        help="nonlinear plan: |theta0..2 dot| bound of x0, rad/s (default: the paper's pi/2)",
    )
    ro.add_argument(
        "--no-realizability",
        action="store_true",
        help="MuJoCo: walk the plan of problem (33) as written (default: realizability "
        "constraints on, the contact forces a one-sided contact can carry)",
    )
    ro.set_defaults(handler=_rollout_cli)


# --- validation ---------------------------------------------------------------------------------


def linear_cases(quick: bool) -> list[dict[str, Any]]:
    """The linear-model walks the report and README show."""
    steps = 30 if quick else 100
    a = {"m2": 70.0, "I2": 15.0}
    b = {"m2": 80.0, "I2": 20.0}
    cases = []
    for bounded in (False, True):
        mode = "bounded" if bounded else "unbounded"
        cases.append(
            {
                "name": f"nominal 0.2 rad/s {mode}",
                "speed": 0.2,
                "params": {},
                "noise": 0.0,
                "reset": True,
                "bounded": bounded,
                "steps": steps,
            }
        )
        for reset in (True, False):
            tag = "reset" if reset else "no reset"
            cases.append(
                {
                    "name": f"case (a) {mode} {tag}",
                    "speed": 0.2,
                    "params": a,
                    "noise": 0.2,
                    "reset": reset,
                    "bounded": bounded,
                    "steps": steps,
                }
            )
            if not quick:
                cases.append(
                    {
                        "name": f"case (b) {mode} {tag}",
                        "speed": 0.4,
                        "params": b,
                        "noise": 0.5,
                        "reset": reset,
                        "bounded": bounded,
                        "steps": steps,
                    }
                )
    return cases


def validate(out_dir: Path, quick: bool = False, variant: str = PAPER, swing_mass: str = "none"):
    """Linear-model rows (plan statistics, 100-step walks, disturbance cases) plus the MuJoCo
    rows of ``analysis.ball_walker_validation.validate_mujoco``, all on the model ``variant``
    (every row names it unless it is the paper's); ``swing_mass`` (``--swing-mass``): the
    controller's model of the contact-mode runs."""
    from ballwalk_sim.walkers import ValidationSection  # the registry imports this module

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    starts = 100  # also in quick mode: the MuJoCo runs walk the 100-start plans
    rows: list[ComparisonRow] = []
    figures: list[Path] = []
    notes: list[str] = []
    setup = setup_for(Scenario(NAME, options={"starts": starts}, variant=variant))
    p, cspec = setup.theory.p_nom, setup.theory.cspec
    for bounded in (False, True):
        mode = "bounded" if bounded else "unbounded"
        plan = get_plan(p, cspec, DEFAULT_SPEED, DEFAULT_STEP_TIME, bounded, starts)
        st = plan.stats
        for key, label in (
            ("fraction_below_1e-8", "fraction of starts E < 1e-8"),
            ("fraction_below_1e-12", "fraction of starts E < 1e-12"),
        ):
            rows.append(
                ComparisonRow(
                    walker=NAME,
                    quantity=f"{label} ({mode}, {starts} starts)",
                    predicted=None,
                    measured=st[key],
                    tolerance=None,
                    source="gait optimizer (33)",
                )
            )
        rows.append(
            ComparisonRow(
                walker=NAME,
                quantity=f"distinct exact minima ({mode})",
                predicted=None,
                measured=float(st["distinct_exact"]),
                tolerance=None,
                source="gait optimizer",
            )
        )
        if st["spearman_abs_theta01_energy"] is not None:
            rows.append(
                ComparisonRow(
                    walker=NAME,
                    quantity=f"rank corr |theta0+theta1| ~ energy ({mode})",
                    predicted=None,
                    measured=st["spearman_abs_theta01_energy"],
                    tolerance=None,
                    source="gait optimizer",
                    note="paper: smaller |theta0+theta1| has lower energy",
                )
            )
        try:
            plan_figures = write_plan_outputs(plan, out_dir / f"plan_{mode}", variant)
            figures += plan_figures
            for row in rows:  # the plan statistics of this mode: Fig. 4 (optima by cost)
                if f"({mode}" in row.quantity and plan_figures and not row.figure:
                    row.figure = str(plan_figures[0])
        except Exception as exc:  # a figure problem must not sink the report
            notes.append(f"plan figures ({mode}) failed: {exc}")
    for case in linear_cases(quick):
        sc = Scenario(
            NAME,
            steps=case["steps"],
            seed=0,
            params=case["params"],
            noise_sigma=case["noise"],
            options={
                "linear": True,
                "speed": case["speed"],
                "reset": case["reset"],
                "bounded": case["bounded"],
                "starts": starts,
            },
            variant=variant,
        )
        res = run_scenario(sc)
        s = res.summary
        n_ok = s.get("steps_completed", 0)
        tol = 0.02 if case["name"].startswith("case (a) unbounded reset") else None
        if case["name"].startswith("nominal"):
            rolls = [r.roll for r in res.steps]
            rows.append(
                ComparisonRow(
                    walker=NAME,
                    quantity=f"roll per step, {case['name']}",
                    predicted=0.1 * case["speed"] / 0.2,
                    measured=float(np.mean(rolls)) if rolls else None,
                    tolerance=1e-3,
                    tolerance_kind="abs",
                    unit="rad",
                    source="linear model walk",
                    kind=THEORY_VS_THEORY,  # the plan against the linear model's own walk
                )
            )
        rows.append(
            ComparisonRow(
                walker=NAME,
                quantity=f"mean speed, {case['name']}",
                predicted=case["speed"],
                measured=s.get("mean_speed"),
                tolerance=tol,
                tolerance_kind="rel",
                unit="rad/s",
                source="linear model walk",
                kind=THEORY_VS_THEORY,
                note=f"{res.status}, {n_ok}/{case['steps']} steps, theta1 "
                f"[{s.get('theta1_min', np.nan):.3f}, "
                f"{s.get('theta1_max', np.nan):.3f}]",
            )
        )
        rows.append(
            ComparisonRow(
                walker=NAME,
                quantity=f"steps survived, {case['name']}",
                predicted=float(case["steps"]),
                measured=float(n_ok),
                tolerance=None,
                source="linear model walk",
            )
        )
        if res.steps:
            slug = (
                case["name"].replace(" ", "_").replace("(", "").replace(")", "").replace("/", "_")
            )
            try:
                figures.append(walk_figure(res, out_dir / f"walk_{slug}.png", case["name"]))
                for row in rows[-3:]:  # this case's rows (roll, speed, steps survived)
                    if case["name"] in row.quantity:
                        row.figure = str(figures[-1])
            except Exception as exc:
                notes.append(f"walk figure failed: {exc}")
    mj_rows, mj_figs = validate_mujoco(out_dir / "mujoco", quick, variant, swing_mass)
    rows += list(mj_rows)
    figures += list(mj_figs)
    side = out_dir / "mujoco" / "mujoco_side_by_side.md"
    if side.is_file():  # the paper's walker beside the variant, the MuJoCo runs in one table
        notes.append("**MuJoCo: the paper's walker and the variant side by side**\n")
        notes.append(side.read_text())
    title = "Ball walker (Zheng & Yamane): linear model, collision QP, gait, reset and MuJoCo"
    if variant != PAPER:
        title += f", variant {variant}"
        for row in rows:
            row.quantity = f"{row.quantity} [variant {variant}]"
    key = next((f for f in figures if f.name == "mujoco_roll_kinematic.png"), None)
    return ValidationSection(
        NAME,
        title,
        rows,
        figures,
        [],
        "\n".join(notes),
        key_figure=key,  # roll per step, MuJoCo against the linear model (its rows' verdict)
        data=out_dir / "mujoco" / "mujoco_runs.json",
    )
