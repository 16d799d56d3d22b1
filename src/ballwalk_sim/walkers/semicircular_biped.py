"""The semicircular-foot biped as a walker plug-in: its rollout parts, CLI and validation.

The model of F. Asano, "Stability Analysis Method Independent of Numerical Integration for
Limit Cycle Walking with Constraint on Impact Posture", section V. Parameters
(``--param NAME=VALUE``, SI units), all read back from the compiled MJCF
(params/semicircular_biped.py): leg_mass (kg), hip_mass (kg), a (m, leg CoM above the foot
end), b (m, below the hip), foot_radius (m), alpha (rad, impact posture), slope (rad,
downhill towards +x), leg_inertia (kg m^2), friction (-), timestep (s), solref_timeconst (s).

Sources compared (``stability biped``): analytic (22)/(33) with the paper's I' = 1^T M(alpha) 1
and with the linear inertia 1^T M0 1; the "LTI plus switching rule" numeric model (40) with
xi1; the nonlinear model (36) under exact output following; MuJoCo. Numeric Q-bar: the
derivative of each model's own stance map v+ -> v-_next at its own fixed point.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ballwalk_sim.analysis.biped_checks import validation
from ballwalk_sim.analysis.biped_stability import ROW_KEYS, stability_row
from ballwalk_sim.analysis.compare import ValidationSection
from ballwalk_sim.cli_common import (
    add_stability_parser,
    add_tset_rollout_parser,
    finish_rollout,
    print_json,
    print_stability_table,
    stability_rows,
    tset_rollout_scenario,
)
from ballwalk_sim.errors import BallwalkError, NoGaitError
from ballwalk_sim.formatting import MISSING
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.params.semicircular_biped import (
    MODEL,
    PARAMETERS,
    load,
    make_plant,
    params_from_model,
)
from ballwalk_sim.plots.biped import plot_fig7, plot_fig8
from ballwalk_sim.sim import semicircular_biped_rollout as sim_rollout
from ballwalk_sim.sim.asano_options import OPTION_TYPES, AsanoOptions
from ballwalk_sim.sim.prediction import Prediction, output_following_phase
from ballwalk_sim.sim.result import NO_GAIT, RolloutResult
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.sim.semicircular_biped_prediction import biped_prediction
from ballwalk_sim.theory import semicircular_biped as sb

NAME = "biped"
TRACK_BODY = "leg1"  # its frame is the hip

__all__ = [  # the walker's members (walkers.protocol.ComposedWalker)
    "MODEL",
    "NAME",
    "PARAMETERS",
    "TRACK_BODY",
    "make_controller",
    "make_plant",
    "plan",
    "prediction",
    "register_cli",
    "rollout",
    "run_scenario",
    "validate",
    "video_phase",
    "video_scenario",
]


# Scenario options, init_perturbation names (checked by ballwalk_sim.scenario_check)
OPTIONS = OPTION_TYPES
INIT_PERTURBATION = ("dv_plus",)


# --- the parts of a rollout (walkers.protocol.ComposedWalker) ----------------------------------


# the setup lives in sim/semicircular_biped_rollout.py, shared with the lockstep batch
nominal_plant = sim_rollout.nominal_plant
controller_spec = sim_rollout.controller_spec
make_controller = sim_rollout.scenario_controller
plan = sim_rollout.plan


rollout = sim_rollout.scenario_rollout


_parts = sim_rollout.scenario_parts


def run_scenario(scenario: Scenario, record_trace: bool = False) -> RolloutResult:
    """Run a rollout (options: tset (s), passive (bool), model (path)); no gait is a
    recorded ``no_gait`` status."""
    try:
        _, plant, controller, start = _parts(scenario)
    except NoGaitError as exc:
        return RolloutResult(NAME, NO_GAIT, str(exc))
    return rollout(scenario, plant, controller, start, record_trace)


def prediction(scenario: Scenario, kind: str, times: np.ndarray) -> Prediction:
    """The video's ghost: the ``kind`` ('linear' (40) | 'nonlinear' (36)) model of the same
    gait from the rollout's planned v+, on the nominal parameters, sampled at ``times`` (s)."""
    if AsanoOptions.of(scenario).passive:
        raise BallwalkError("no ghost for the passive biped: the theory models the controlled gait")
    nominal, plant, controller, start = _parts(scenario)
    return biped_prediction(
        params_from_model(nominal.model),
        params_from_model(plant.model),
        controller.spec.tset,
        start.stance_rate,
        kind,
        plant.model,
        times,
    )


def video_phase(scenario: Scenario) -> Callable[[int, float], str]:
    """(step, s since the last impact) -> the phase the caption shows."""
    if AsanoOptions.of(scenario).passive:
        return lambda step, t: f"passive stance on leg {1 + step % 2}"
    return output_following_phase(controller_spec(scenario).tset, "hip", legs=2)


def video_scenario(quick: bool) -> Scenario | None:
    """`ballwalk validate` films a default rollout."""
    return None


# --- CLI --------------------------------------------------------------------------------------


def _stability_cli(args) -> int:

    rows, extras = stability_rows(args, load, stability_row, "biped gait")
    if args.out is not None:
        p = params_from_model(load(None, args.model).model)
        args.out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(args.out / "stability.json", {"rows": rows, "extras": extras})
        plot_fig8(rows, extras, args.out / "fig8_qbar_vs_tset.png")
        plot_fig7(p, 0.7, args.out / "fig7_energy.png")
    if args.json:
        print_json({"rows": rows})
        return 0
    headers = ["tset", "valid", "R", "v-_ana", "Q_ana", "Q_ana_lin", "v-_lin", "Q_lin"]
    headers += ["v-_nl", "Q_nl", "v-_mj", "Q_mj", "R_mj"]
    print_stability_table(rows, extras, headers, list(ROW_KEYS))
    return 0


def _rollout_cli(args) -> int:

    scenario = tset_rollout_scenario(NAME, args)
    result = run_scenario(scenario, record_trace=args.out is not None or args.video is not None)
    if result.status == NO_GAIT:
        raise NoGaitError(result.message)
    s = result.summary
    lines = [
        f"status: {result.status}" + (f" ({result.message})" if result.message else ""),
        f"T_set {s.get('tset')} s, passive {s.get('passive')}, impacts {s.get('impacts', 0)}",
    ]
    if s.get("period") is not None:
        lines.append(
            f"mean step period (last half) {s['period']:.6g} s, limit-cycle v- "
            f"{s['vminus_limit']:.6g} rad/s, mean v+/v- {s['ratio_mean']:.6g}"
        )
    return finish_rollout(args, scenario, result, "\n".join(lines), sys.modules[__name__])


def register_cli(commands) -> None:
    """`ballwalk stability biped` and `ballwalk rollout biped`."""

    add_stability_parser(
        commands,
        NAME,
        "biped Q-bar and equilibrium speed vs T_set: analytic, LTI, nonlinear, MuJoCo",
        "0.3:1.1:17",
        "also measure in MuJoCo (~2 s each)",
        "write JSON and Fig. 7/8 PNGs here",
        _stability_cli,
    )
    add_tset_rollout_parser(
        commands,
        NAME,
        "simulate the semicircular-foot biped",
        20,
        "u = 0, passive walking (needs --param slope=...; e.g. foot_radius=0.005)",
        _rollout_cli,
    )


# --- validation ---------------------------------------------------------------------------------


def validate(out_dir: Path, quick: bool = False) -> ValidationSection:
    """This walker's section of `ballwalk validate`: the checks of analysis/biped_checks.py,
    Fig. 7 and 8, stability.json and the notes."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    v = validation(quick, run_scenario)
    p, table, extras, summary, pas = v.params, v.table, v.extras, v.summary, v.passive
    me, ce = pas["model_eigenvalues"], pas["mujoco_eigenvalues"]
    figs = [
        plot_fig8(table, extras, out_dir / "fig8_qbar_vs_tset.png"),
        plot_fig7(p, 0.7, out_dir / "fig7_energy.png"),
    ]
    write_json_atomic(
        out_dir / "stability.json",
        {"rows": table, "extras": extras, "gait_summary": summary, "passive": pas},
    )
    db = summary["analytic"]["deadbeat_tset"]
    notes = (
        f"Model (the paper's section V values, in the MJCF): m = {p.m:g} kg, mH = {p.mH:g} kg, "
        f"a = {p.a:g} m, b = {p.b:g} m, r = {p.r:g} m, alpha = {p.alpha:g} rad, leg inertia "
        f"{p.J:g} kg m^2 (included everywhere). xi1 = {sb.xi1_impulse(p):.9f}; "
        f"I' = 1^T M(alpha) 1 = {sb.inertia_impact(p):.6g}, 1^T M0 1 = "
        f"{sb.inertia_linear(p):.6g} kg m^2. "
        + (f"Analytic deadbeat T_set {db:.6g} s. " if db else "")
        + "Numeric Q-bar: derivative of each model's own stance map at its own fixed point "
        "((34)-(35) in stability.json). Passive: slope "
        f"{pas['slope']:g} rad, feet r = {pas['foot_radius']:g} m, MuJoCo timestep "
        f"{pas['timestep']:g} s; MuJoCo eigenvalues {_fmt_eigs(ce)} vs hybrid model "
        f"{_fmt_eigs(me)} (MuJoCo's soft impact spreads the impulse over a fraction of a "
        "millisecond while the hip is free, which moves the post-impact swing rate by ~0.3 %, "
        "and its return map jitters with the up-to-one-step-late impact). Friction-limited "
        "lower T_set: the nonlinear model's ground reaction needs more than the MJCF friction "
        "below it, and MuJoCo's stance foot slips there."
    )
    section = ValidationSection(
        NAME,
        "Semicircular-foot biped (Asano, section V)",
        list(v.rows),
        figs,
        [],
        notes,
        key_figure=figs[0],  # Q-bar vs T_set: the prediction curves with the MuJoCo points
        data=out_dir / "stability.json",
    )
    section.link(figs[0], lambda r: "Q-bar" in r.quantity or "T_set (Q-bar = 0)" in r.quantity)
    return section


def _fmt_eigs(e) -> str:
    if e is None:
        return MISSING
    return "[" + ", ".join(f"{re:.4f}{im:+.4f}j" for re, im in e) + "]"
