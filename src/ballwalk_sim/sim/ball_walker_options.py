"""The ball walker's scenario options, typed and validated once (linear walk and MuJoCo run).

Option names are the Scenario ``options`` keys (and the CLI flags of `ballwalk rollout
ball-walker`): speed (rad/s), step_time (s), linear, reset, bounded, swing, starts, model,
workers, control_period (s), speed_correction, reset_bounded, plan_model, impact_model,
swing_mass, swing_compensation. Bad input is a one-line ``BallwalkError``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ballwalk_sim.control.ball_walker_swing_reaction import SWING_COMPENSATIONS
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker_mjcf import SWING_MODES
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.collision import IMPACT_MODELS
from ballwalk_sim.theory.ball_walker.nominal import PLAN_MODELS
from ballwalk_sim.theory.ball_walker.nonlinear_gait import SOLE_MARGIN
from ballwalk_sim.theory.ball_walker.params import SWING_MASS_MODELS
from ballwalk_sim.theory.ball_walker.reset import RESET_MODELS
from ballwalk_sim.theory.ball_walker.reset_identified import IDENTIFIED_RESETS
from ballwalk_sim.variants import PAPER

STATE_NAMES = ("theta0", "theta1", "theta2", "l", "theta0dot", "theta1dot", "theta2dot", "ldot")
DEFAULT_SPEED = 0.2  # rad/s
DEFAULT_STEP_TIME = 0.5  # s
OPTION_NAMES = (
    "speed",
    "step_time",
    "linear",
    "reset",
    "bounded",
    "swing",
    "starts",
    "model",
    "workers",
    "control_period",
    "speed_correction",  # MuJoCo: the reset's speed corrected by the measured roll bias
    "reset_bounded",  # MuJoCo: qc-/impulse bounds in the reset and impact (None: as plan)
    "plan_model",  # the model the plan is cyclic on ("linear" | "nonlinear" | "mujoco")
    "reset_model",  # the reset's step model ("linear" Phi | "nonlinear" about the plan's orbit)
    "sole_margin",  # nonlinear plan: centre-of-pressure margin inside both sole limits (rad)
    "plan_box",  # nonlinear plan: x0 box "auto" | "paper" | "sole"
    "plan_rate_box",  # nonlinear plan: |theta0..2 dot| bound of x0 (rad/s; None: the paper's)
    "realizable",  # plan with the single-support realizability constraints (default: MuJoCo)
    "impact_model",  # collision map of plan, reset and kinematic impact: "paper" | "rigid-lump"
    "swing_mass",  # swing leg in the single-support model: "none" (paper) | "lumped" (contact)
    "swing_compensation",  # contact swing: stance feed-forward against the swing foot's reaction
)


def check_positive(v: Any, what: str) -> float:
    """``v`` as a float, or a one-line error unless it is a finite positive number."""
    if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
        raise BallwalkError(f"{what} must be a positive number, got {v}")
    return float(v)


# s: the shortest step a run or plan takes. The contact swing runs the step's last 0.04 s
# (FINE_WINDOW) physics step by physics step and tests the touchdown from T/2 on, the servo's
# quintic path needs the rest, and the paper's steps are 0.5 s; shorter is a typo, not a gait.
MIN_STEP_TIME = 0.1


def check_choice(value: Any, choices: tuple[str, ...], flag: str) -> Any:
    """``value``, or a one-line error naming ``flag`` unless it is one of ``choices``."""
    if value not in choices:
        raise BallwalkError(f"{flag} must be one of {', '.join(choices)}, got '{value}'")
    return value


def check_step_time(v: Any, what: str) -> float:
    """``v`` as a float, or a one-line error unless it is a finite number >= MIN_STEP_TIME."""
    T = check_positive(v, what)
    if T < MIN_STEP_TIME:
        raise BallwalkError(f"{what} must be at least {MIN_STEP_TIME} s, got {v}")
    return T


def check_mujoco_plan(o: dict[str, Any], swing: str, swing_mass: str, swing_comp: str) -> None:
    """One-line errors for options a plan cyclic on MuJoCo's contact step cannot take: it is
    the contact swing's plan (its qc- is the servoed foot's), bounded, on the packaged MJCF with
    the paper's controller (no swing-leg model), made with the reset off."""
    if swing != "contact" and not o.get("linear"):
        raise BallwalkError(
            "--plan-model mujoco is the contact swing's plan (MuJoCo's own impact): use --swing "
            "contact (the kinematic swing's impact is the collision model's)"
        )
    if o.get("bounded") is False:
        raise BallwalkError("--plan-model mujoco is a bounded plan (a servoed swing leg)")
    if swing_mass != "none" or swing_comp != "none":
        raise BallwalkError(
            "--plan-model mujoco plans the paper's controller on MuJoCo (its swing foot is "
            "MuJoCo's): drop --swing-mass / --swing-compensation"
        )
    if o.get("model") is not None:
        raise BallwalkError("--plan-model mujoco plans on the packaged MJCF (no --model)")


def bounded_default(linear: bool, swing: str) -> bool:
    """Which plan a run walks when ``bounded`` is not given: the bounded-qc- plan for the linear
    model and the contact swing (a real swing leg must produce its qc-), the paper-literal plan
    for the kinematic swing, whose impact comes from the collision model (measured: with the
    realizability constraints the paper's walker has no bounded gait; as written every bounded
    gait rolls off the toe in step 0 in MuJoCo)."""
    return bool(linear or swing == "contact")


@dataclass(frozen=True)
class BallWalkerOptions:
    """What one ball-walker rollout (linear model or MuJoCo) needs beyond the plant."""

    swing: str = "kinematic"  # MuJoCo swing-leg mode: "kinematic" | "contact"
    speed: float = DEFAULT_SPEED  # rad/s desired mean rolling speed of the plan
    step_time: float = DEFAULT_STEP_TIME  # s
    reset: bool = True  # Section V reset at every impact
    # bounded-qc- plan; the option's default (None) is bounded_default(linear, swing)
    bounded: bool = True
    linear: bool = False  # walk the paper's linear model instead of MuJoCo
    steps: int = 100
    noise_sigma: float = 0.0  # N m ankle-torque noise per control period
    seed: int = 0
    push: tuple[int, float] | None = None  # (step, impulse N s on the torso, +x)
    # reset's speed constraint (36) corrected by the measured per-step roll bias of the linear
    # prediction (mean over the last steps); False = the paper's reset
    speed_correction: bool = False
    starts: int | None = None  # random starts of the plan (None: the plan cache's default)
    workers: int | None = None  # processes of the plan's multistart (results do not depend)
    # bounds on qc- and the impulses in the reset (41) and the impact: None = as the plan;
    # True with an unbounded plan = the paper-literal x0 reached by bounded swing velocities
    reset_bounded: bool | None = None
    control_period: float | None = None  # s (None: the controller spec's walk.control_period)
    # model the plan (33) is cyclic on, and that predicts the stance end state for the swing
    # leg: "linear" (the paper's Phi(T)) or "nonlinear" (the rigid nonlinear single-support
    # model under the same LQR, theory nonlinear_gait, continued from the linear optima).
    # "mujoco": cyclic on MuJoCo's own contact step (sim.ball_walker_mujoco_plan; contact swing,
    # the reset off while planning), its end state predicted as for "nonlinear".
    # The Section V reset (reset on) predicts with its own reset_model either way.
    plan_model: str = "linear"
    model: str | None = None  # MJCF path (None: models/ball_walker.xml)
    # the Section V reset's prediction: Phi, the nonlinear step, or the nominal MuJoCo contact
    # step identified about the plan's orbit ("mujoco": Section V on it; "mujoco-deadbeat": the
    # step-to-step fallback; contact swing; sim.ball_walker_mujoco_reset)
    reset_model: str = "linear"
    sole_margin: float = SOLE_MARGIN  # rad, nonlinear plan's CoP margin (31)
    plan_box: str = "auto"  # nonlinear plan's x0 box
    plan_rate_box: float | None = None  # rad/s, nonlinear plan's x0 rate bound
    # the plan's single-support realizability constraints (gait.realizable); None: on for a
    # MuJoCo run, the controller spec's (off: problem (33) as written) for the linear model
    realizable: bool | None = None
    variant: str = PAPER  # the Scenario's named model variant (nominal of plant and controller)
    # the collision map (controller spec collision.impact_model) of the plan (33), the reset (41)
    # and the kinematic swing's impact: "paper" (17b) as written | "rigid-lump"; None: the spec's
    # (setup_for stores the one in effect)
    impact_model: str | None = None
    # the swing leg in the controller's single-support model (plan, K, Phi(T), nonlinear step,
    # reset; ``params.with_swing_mass``): "none" = the paper's massless swing leg; "lumped" =
    # the real swing leg (its mass and inertia read from the MjModel) rigid with the lump,
    # hanging along the stance leg. Contact swing (or the linear model) only: the kinematic
    # swing leg is massless in MuJoCo
    swing_mass: str = "none"
    # contact swing: "none" (the paper's law) | "actuated": a stance feed-forward against the
    # real swing foot's reaction, predicted on the nominal model along the servo's path
    # (control.ball_walker_swing_reaction)
    swing_compensation: str = "none"
    init_perturbation: dict[str, float] = field(default_factory=dict)

    @classmethod
    def from_scenario(cls, s: Scenario) -> BallWalkerOptions:
        """Parse and validate ``s.options`` and the run fields of ``s`` (one-line errors)."""
        o = dict(s.options)
        unknown = set(o) - set(OPTION_NAMES)
        if unknown:
            raise BallwalkError(f"unknown ball-walker option(s): {', '.join(sorted(unknown))}")
        swing = check_choice(str(o.get("swing") or "kinematic"), SWING_MODES, "--swing")
        for k in s.init_perturbation:
            if k not in STATE_NAMES:
                raise BallwalkError(
                    f"unknown init perturbation '{k}' (known: {', '.join(STATE_NAMES)})"
                )
        if s.steps < 1:
            raise BallwalkError(f"--steps must be >= 1, got {s.steps}")
        if not (s.noise_sigma >= 0 and math.isfinite(s.noise_sigma)):
            raise BallwalkError(f"--noise must be >= 0, got {s.noise_sigma}")
        plan_model = check_choice(str(o.get("plan_model") or "linear"), PLAN_MODELS, "--plan-model")
        reset_model = check_choice(
            str(o.get("reset_model") or "linear"), RESET_MODELS, "--reset-model"
        )
        if reset_model in IDENTIFIED_RESETS and swing != "contact" and not o.get("linear"):
            raise BallwalkError(
                f"--reset-model {reset_model} needs --swing contact (it is identified on "
                "MuJoCo's contact step)"
            )
        plan_box = str(o.get("plan_box") or "auto")
        if plan_box not in ("auto", "paper", "sole"):
            raise BallwalkError(f"--plan-box must be auto, paper or sole, got '{plan_box}'")
        sole_margin = o.get("sole_margin", SOLE_MARGIN)
        if isinstance(sole_margin, bool) or not (
            isinstance(sole_margin, int | float) and 0 <= sole_margin < 0.5
        ):
            raise BallwalkError(f"--sole-margin must be in [0, 0.5) rad, got {sole_margin}")
        impact_model = o.get("impact_model")
        if impact_model is not None:
            check_choice(impact_model, IMPACT_MODELS, "--impact-model")
        swing_comp = check_choice(
            str(o.get("swing_compensation") or "none"), SWING_COMPENSATIONS, "--swing-compensation"
        )
        if swing_comp != "none" and (swing != "contact" or o.get("linear")):
            raise BallwalkError("--swing-compensation needs --swing contact (a real swing foot)")
        if swing_comp != "none" and o.get("swing_mass") not in (None, "none"):
            raise BallwalkError(
                "--swing-compensation and --swing-mass both model the swing leg: choose one"
            )
        swing_mass = check_choice(
            str(o.get("swing_mass") or "none"), SWING_MASS_MODELS, "--swing-mass"
        )
        if swing_mass != "none" and swing == "kinematic" and not o.get("linear"):
            raise BallwalkError(
                f"--swing-mass {swing_mass} needs --swing contact (the kinematic swing leg is "
                "massless in MuJoCo)"
            )
        if plan_model == "mujoco":
            check_mujoco_plan(o, swing, swing_mass, swing_comp)
        rate_box = o.get("plan_rate_box")
        speed = check_positive(o.get("speed", DEFAULT_SPEED), "speed")
        step_time = check_step_time(o.get("step_time", DEFAULT_STEP_TIME), "step time")
        return cls(
            swing=swing,
            speed=speed,
            step_time=step_time,
            reset=bool(o.get("reset", True)),
            bounded=bounded_default(bool(o.get("linear", False)), swing)
            if o.get("bounded") is None
            else bool(o["bounded"]),
            linear=bool(o.get("linear", False)),
            speed_correction=bool(o.get("speed_correction", False)),
            reset_bounded=None if o.get("reset_bounded") is None else bool(o["reset_bounded"]),
            starts=None if o.get("starts") is None else int(o["starts"]),
            workers=None if o.get("workers") is None else int(o["workers"]),
            control_period=None if o.get("control_period") is None else float(o["control_period"]),
            plan_model=plan_model,
            model=None if o.get("model") is None else str(o["model"]),
            reset_model=reset_model,
            sole_margin=float(sole_margin),
            plan_box=plan_box,
            plan_rate_box=None if rate_box is None else check_positive(rate_box, "plan rate box"),
            realizable=None if o.get("realizable") is None else bool(o["realizable"]),
            steps=int(s.steps),
            noise_sigma=float(s.noise_sigma),
            seed=int(s.seed),
            push=None if s.push is None else (int(s.push.step), float(s.push.impulse)),
            init_perturbation={k: float(v) for k, v in s.init_perturbation.items()},
            variant=s.variant,
            impact_model=None if impact_model is None else str(impact_model),
            swing_mass=swing_mass,
            swing_compensation=swing_comp,
        )
