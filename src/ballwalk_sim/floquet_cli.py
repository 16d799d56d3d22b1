"""`ballwalk floquet WALKER`: Floquet multipliers of a MuJoCo limit cycle beside the theory's."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ballwalk_sim.analysis.ball_walker_validation import OperatingPoint
from ballwalk_sim.analysis.floquet_ball_walker import ball_walker_floquet, ball_walker_scenario
from ballwalk_sim.analysis.floquet_ball_walker_contact import contact_floquet
from ballwalk_sim.analysis.floquet_ball_walker_reset import reset_floquet
from ballwalk_sim.analysis.floquet_biped import biped_floquet
from ballwalk_sim.analysis.floquet_rimless_wheel import rimless_wheel_floquet
from ballwalk_sim.cli_common import format_table, print_json
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import parse_param_overrides
from ballwalk_sim.sim.ball_walker_options import DEFAULT_STEP_TIME, check_step_time
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker.reset import RESET_MODELS
from ballwalk_sim.theory.ball_walker.reset_identified import IDENTIFIED_RESETS
from ballwalk_sim.variants import PAPER, known_variants
from ballwalk_sim.walkers.ball_walker import add_impact_model_option


def register_cli(top: argparse._SubParsersAction) -> None:
    """Add ``ballwalk floquet``."""
    f = top.add_parser("floquet", help="Floquet multipliers of a MuJoCo limit cycle (Poincare)")
    f.add_argument("walker", choices=("rimless-wheel", "biped", "ball-walker"), help="walker")
    f.add_argument("--tset", type=float, default=0.7, help="T_set of the quintic (s)")
    f.add_argument("--passive", action="store_true", help="biped: passive walking (u = 0)")
    f.add_argument(
        "--speed",
        type=float,
        default=0.2,
        help="ball walker: the plan's mean roll rate (rad/s; kinematic swing: paper-literal "
        "plan; contact: the bounded-qc- plan)",
    )
    f.add_argument(
        "--step-time", type=float, default=DEFAULT_STEP_TIME, help="ball walker: step time T, s"
    )
    f.add_argument(
        "--starts", type=int, default=None, help="ball walker: random starts of the plan (100)"
    )
    f.add_argument(
        "--swing",
        choices=("kinematic", "contact"),
        default="kinematic",
        help="ball walker: kinematic (the impact section of the massless swing leg, the "
        "default) or contact (the MuJoCo step map of the servoed real swing foot, reset off: "
        "needs --no-reset; multipliers beside the rigid nonlinear and linear models' same step)",
    )
    f.add_argument(
        "--no-reset", action="store_true", help="ball walker: Section V reset off (plan's qc-)"
    )
    f.add_argument(
        "--reset-model",
        choices=RESET_MODELS,
        default="linear",
        help="ball walker, --swing contact with the reset on: mujoco or mujoco-deadbeat (the "
        "reset identified on the MuJoCo step; its feedback is in the map) on the plan cyclic on "
        "the MuJoCo step at --speed (--plan-model mujoco)",
    )
    f.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="plant parameter override (model error; the controller keeps nominal)",
    )
    f.add_argument(
        "--variant",
        choices=known_variants(),
        default=PAPER,
        help="named model variant (models/variants/; default: paper)",
    )
    add_impact_model_option(f)
    f.add_argument("--json", action="store_true", help="one JSON object on stdout")
    f.set_defaults(handler=_cmd_floquet)


def _cmd_floquet(args: argparse.Namespace) -> int:
    options: dict[str, Any] = {"tset": args.tset}
    if args.passive:
        if args.walker != "biped":
            raise BallwalkError("--passive applies to the biped only")
        options = {"passive": True}
    ball_walker_only = (
        args.no_reset
        or args.speed != 0.2
        or args.impact_model is not None
        or args.step_time != DEFAULT_STEP_TIME
        or args.starts is not None
        or args.swing != "kinematic"
        or args.reset_model != "linear"
    )
    if args.walker != "ball-walker" and ball_walker_only:
        raise BallwalkError(
            "--speed, --step-time, --starts, --swing, --no-reset, --reset-model and "
            "--impact-model apply to the ball walker only"
        )
    if args.walker == "ball-walker" and not args.speed > 0:
        raise BallwalkError(f"--speed must be positive, got {args.speed}")
    if args.walker == "ball-walker":
        check_step_time(args.step_time, "--step-time")
    if args.walker == "ball-walker" and args.swing == "contact":
        return _cmd_contact_floquet(args)
    if args.reset_model != "linear":
        raise BallwalkError("--reset-model applies to --swing contact (with the reset on)")
    scenario = Scenario(
        args.walker,
        params=parse_param_overrides(args.param),
        options=options,
        variant=args.variant,
    )
    if args.walker == "ball-walker":
        scenario = ball_walker_scenario(
            args.speed, not args.no_reset, scenario.params, step_time=args.step_time
        )
        if args.starts is not None:
            scenario = scenario.with_(options={**scenario.options, "starts": args.starts})
        scenario = scenario.with_(variant=args.variant)
        if args.impact_model is not None:
            options = {**scenario.options, "impact_model": args.impact_model}
            scenario = scenario.with_(options=options)
        res = ball_walker_floquet(scenario)
    elif args.walker == "biped":
        delta = (0.01, 0.02, 0.02) if args.passive else (1e-3, 5e-3, 5e-3)
        res = biped_floquet(scenario, delta=delta)
    else:
        res = rimless_wheel_floquet(scenario)
    if args.json:
        print_json(res.to_dict())
        return 0
    pred = res.extra["prediction"]
    theory = pred.get("multipliers")
    rows = []
    for i, m in enumerate(res.multipliers):
        th = None if theory is None or i >= len(theory) else complex(theory[i])
        rows.append(
            [
                i,
                float(m.real),
                float(m.imag),
                float(abs(m)),
                None if th is None else f"{th.real:.6g}{th.imag:+.3g}j",
            ]
        )
    print(
        f"{args.walker}: MuJoCo return map ({', '.join(res.labels)}); fixed-point residual "
        f"{res.residual:.2g}; multipliers change by {res.extra['multipliers_fd_change']:.2g} "
        "with half the finite-difference step"
    )
    print(format_table(["#", "real", "imag", "abs", "theory"], rows))
    extra = {k: v for k, v in pred.items() if k.startswith("lambda")}
    if extra:
        print("theory: " + ", ".join(f"{k} = {v:.6g}" for k, v in extra.items() if v is not None))
    if args.walker == "ball-walker":
        _print_ball_walker_floquet(res)
    return 0


def _print_ball_walker_floquet(res: Any) -> None:
    """The ball walker's extra lines: spectral radii, FD error, chain-rule multipliers."""
    pred, x = res.extra["prediction"], res.extra
    print(
        f"swing {x['swing']}, reset {'on' if x['reset'] else 'off'}, speed {x['speed']} rad/s; "
        f"{x['mujoco_evaluations']} MuJoCo steps; FD error max|J(d) - J(d/2)| {res.fd_error:.2g}"
    )
    print(
        f"spectral radius: MuJoCo {res.spectral_radius:.6g}, linear model (FD) "
        f"{pred['spectral_radius']:.6g}, linear model (chain rule) "
        f"{pred['spectral_radius_chain_rule']:.6g}"
    )
    if pred.get("reset_gain_multipliers"):
        k = ", ".join(f"{v:.3g}" for v in pred["reset_gain_multipliers"])
        print(f"reset (39)-(40): 1 - k_p, 1 - k_s = {k}")
    chain = ", ".join(f"{abs(m):.3g}" for m in pred["multipliers_chain_rule"])
    print(f"linear model |multipliers|, chain rule (exact Phi_d x FD impact): {chain}")
    stance = ", ".join(f"{abs(m):.3g}" for m in pred["stance_multipliers"])
    print(f"single support alone |eig Phi_d|: {stance}")


def _cmd_contact_floquet(args: argparse.Namespace) -> int:
    """``ballwalk floquet ball-walker --swing contact --no-reset``: the contact-swing gait's
    MuJoCo multipliers beside the rigid nonlinear and linear models' (reset off)."""
    if not args.no_reset and args.reset_model not in IDENTIFIED_RESETS:
        raise BallwalkError(
            "--swing contact maps the reset-off step (--no-reset) or the reset identified on "
            f"the MuJoCo step (--reset-model {' or '.join(IDENTIFIED_RESETS)})"
        )
    if args.no_reset and args.reset_model != "linear":
        raise BallwalkError("--no-reset and --reset-model exclude each other")
    if args.param:
        raise BallwalkError(
            "--swing contact takes the nominal plant only (the rigid models of the same step "
            "are nominal): drop --param"
        )
    if args.impact_model not in (None, "paper"):
        raise BallwalkError(
            "--swing contact compares with the paper's collision model only: drop "
            f"--impact-model {args.impact_model}"
        )
    if not args.no_reset:
        return _cmd_reset_floquet(args)
    res = contact_floquet(args.variant, args.speed, args.step_time, starts=args.starts)
    if args.json:
        print_json(res.to_dict())
        return 0
    x, nl, lin = res.extra, res.extra["prediction"], res.extra["linear_model"]
    residuals = ", ".join(f"{r:.2g}" for r in x["newton_residuals"])
    print(
        f"ball-walker: MuJoCo step map (swing contact, reset off, variant {x['variant']}, "
        f"impact model {x['impact_model']}, {x['speed']} rad/s, T {x['step_time']} s); "
        f"Newton max|F(x) - x| {residuals}; {x['mujoco_evaluations']} MuJoCo steps"
    )
    beside = {"nonlinear abs": nl["multipliers"], "linear abs": lin["multipliers"]}
    print(_multiplier_table(res.multipliers, beside))
    print(
        f"spectral radius: MuJoCo {res.spectral_radius:.6g}, rigid nonlinear model "
        f"{_fmt(nl['spectral_radius'])}, linear model {_fmt(lin['spectral_radius'])} (the "
        f"models' same step at the MuJoCo fixed point; their max|G(x*) - x*| "
        f"{nl['residual_max']:.2g}, {lin['residual_max']:.2g})"
    )
    print(
        f"FD error max|J(d) - J(d/2)| {res.fd_error:.2g}; multipliers change by "
        f"{x['multipliers_fd_change']:.2g} with half the step"
    )
    return 0


def _cmd_reset_floquet(args: argparse.Namespace) -> int:
    """``ballwalk floquet ball-walker --swing contact --reset-model mujoco|mujoco-deadbeat``:
    the contact gait's MuJoCo multipliers with the identified reset on, beside the reset-off
    map's and the identified model's predicted closed loop."""
    point = OperatingPoint(args.variant, args.speed, args.step_time, args.starts or 30)
    res = reset_floquet(args.reset_model, point)
    if args.json:
        print_json(res.to_dict())
        return 0
    x, off, pred = res.extra, res.extra["reset_off"], res.extra["prediction"]
    residuals = ", ".join(f"{r:.2g}" for r in x["iteration_residuals"])
    print(
        f"ball-walker: MuJoCo step map (swing contact, reset {x['reset_model']} on, variant "
        f"{x['variant']}, MuJoCo plan {x['speed']:.4g} rad/s, T {x['step_time']} s); "
        f"x <- F(x): max|F(x) - x| {residuals}; {x['mujoco_evaluations']} MuJoCo steps"
    )
    beside = {"reset off abs": off["multipliers"], "predicted abs": pred["multipliers"]}
    print(_multiplier_table(res.multipliers, beside))
    print(
        f"period {x['period']} (fixed point: 1; 2: a 2-cycle, multipliers of F o F); spectral "
        f"radius: reset on {res.spectral_radius:.4g} (half step "
        f"{float(np.max(np.abs(x['multipliers_half_delta']))):.4g}), reset off "
        f"{off['spectral_radius']:.4g}, identified model {pred['spectral_radius']:.4g}; per "
        f"step: {x['per_step_radius']:.4g}, {off['per_step_radius']:.4g}, "
        f"{pred['per_step_radius']:.4g}"
    )
    return 0


def _multiplier_table(multipliers: np.ndarray, beside: dict[str, np.ndarray | None]) -> str:
    """The MuJoCo multipliers (real, imag, |mu|) with the moduli of other maps' multipliers
    beside them, one column per ``beside`` entry ("-" where that map has none)."""
    rows = []
    for i, m in enumerate(multipliers):
        row = [i, float(m.real), float(m.imag), float(abs(m))]
        row += [None if mm is None else float(abs(mm[i])) for mm in beside.values()]
        rows.append(row)
    return format_table(["#", "real", "imag", "abs", *beside], rows)


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.6g}"
