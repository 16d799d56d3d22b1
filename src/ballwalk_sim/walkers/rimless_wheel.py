"""The rimless wheel with torso as a walker plug-in: its rollout parts, CLI and validation.

The model of F. Asano, "Stability Analysis Method Independent of Numerical Integration for
Limit Cycle Walking with Constraint on Impact Posture", sections II-IV. Parameters
(``--param NAME=VALUE``): params/rimless_wheel.py.

Scenario options: ``tset`` (s, default the controller file's), ``passive`` (torso welded,
u = 0; needs a downhill ``slope``), ``model`` (MJCF path). ``init_perturbation``:
``dv_plus`` (rad/s) added to the starting post-impact speed, which is the nonlinear
reference's own fixed point for the nominal geometry (closed form when passive). A rollout's
JSON ``steps`` are ``{t_impact, vminus, vplus}``; the full per-impact records (stance angle,
ratio, tracking error, slip, penetration, energy) are under ``details``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ballwalk_sim.analysis.compare import ValidationSection
from ballwalk_sim.analysis.rimless_wheel_checks import validation
from ballwalk_sim.analysis.rimless_wheel_stability import (
    stability_row,
)
from ballwalk_sim.cli_common import (
    add_stability_parser,
    add_tset_rollout_parser,
    finish_rollout,
    print_json,
    print_stability_table,
    stability_rows,
    tset_rollout_scenario,
)
from ballwalk_sim.control.rimless_wheel import (
    OutputFollowingController,
)
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.params.rimless_wheel import (
    MODEL,
    PARAMETERS,
    load,
    make_plant,
    wheel_params,
)
from ballwalk_sim.plant import Plant
from ballwalk_sim.plots.rimless_wheel import plot_fig4, plot_fig5
from ballwalk_sim.sim import rimless_wheel_rollout as sim_rollout
from ballwalk_sim.sim.asano_options import OPTION_TYPES, AsanoOptions
from ballwalk_sim.sim.prediction import Prediction, output_following_phase
from ballwalk_sim.sim.result import RolloutResult
from ballwalk_sim.sim.rimless_wheel_prediction import wheel_prediction
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory import rimless_wheel as rw
from ballwalk_sim.theory import rimless_wheel_reference as rw_ref

NAME = "rimless-wheel"
TRACK_BODY = "hub"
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


# the setup lives in sim/rimless_wheel_rollout.py, shared with the batched path
nominal_plant = sim_rollout.nominal_plant
controller_spec = sim_rollout.controller_spec
make_controller = sim_rollout.scenario_controller
plan = sim_rollout.plan


def rollout(
    scenario: Scenario,
    plant: Plant,
    controller: OutputFollowingController,
    plan: float,
    record_trace: bool = False,
) -> RolloutResult:
    """MuJoCo from the planned post-impact speed ``plan`` (rad/s) for ``scenario.steps``."""
    sim = sim_rollout.wheel_sim(plant, controller)
    return sim_rollout.rollout(sim, plan, scenario.steps, scenario.push, record_trace)


_parts = sim_rollout.scenario_parts


def run_scenario(scenario: Scenario, record_trace: bool = False) -> RolloutResult:
    """Run a rollout scenario (options: tset (s), passive (bool), model (path)): nominal and
    perturbed plant, controller, plan, rollout."""
    _, plant, controller, start = _parts(scenario)
    return rollout(scenario, plant, controller, start, record_trace)


def prediction(scenario: Scenario, kind: str, times: np.ndarray) -> Prediction:
    """The video's ghost: the ``kind`` ('linear' (12) | 'nonlinear' (1)) model of the same gait
    from the rollout's planned v+, on the nominal geometry, sampled at ``times`` (s)."""
    nominal, plant, controller, start = _parts(scenario)
    return wheel_prediction(
        sim_rollout.start_params(nominal, plant),
        wheel_params(plant),
        controller.spec.tset,
        controller.passive,
        start,
        kind,
        plant.model,
        times,
    )


def video_phase(scenario: Scenario) -> Callable[[int, float], str]:
    """(step, s since the last impact) -> the phase the caption shows."""
    if AsanoOptions.of(scenario).passive:
        return lambda step, t: "passive stance (torso welded, u = 0)"
    return output_following_phase(controller_spec(scenario).tset, "torso")


def video_scenario(quick: bool) -> Scenario | None:
    """`ballwalk validate` films a default rollout."""
    return None


# --- CLI --------------------------------------------------------------------------------------


def _stability_cli(args) -> int:

    rows, extras = stability_rows(args, load, stability_row, "gait")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(args.out / "stability.json", {"rows": rows, "extras": extras})
        plot_fig4(rows, extras, args.out / "fig4_qbar_vs_tset.png")
        plot_fig5(rows, extras, args.out / "fig5_vminus_vs_tset.png")
    if args.json:
        print_json({"rows": rows})
        return 0
    headers = ["tset", "valid", "Q_ana", "Q_lin", "Q_nl", "Q_mj"]
    headers += ["v-_ana", "v-_lin", "v-_nl", "v-_mj", "R_mj"]
    keys = ["tset", "valid", "qbar_analytic", "qbar_linear", "qbar_nonlinear", "qbar_mujoco"]
    keys += ["vminus_eq_analytic", "vminus_eq_linear", "vminus_eq_nonlinear"]
    keys += ["vminus_eq_mujoco", "rbar_mujoco"]
    print(f"R-bar (5) = {rows[0]['rbar']:.6g}")
    print_stability_table(rows, extras, headers, keys)
    return 0


def _rollout_cli(args) -> int:

    scenario = tset_rollout_scenario(NAME, args)
    result = run_scenario(scenario, record_trace=args.out is not None or args.video is not None)
    s = result.summary
    lines = [
        f"status: {result.status}" + (f" ({result.message})" if result.message else ""),
        f"T_set {s.get('tset')} s, passive {s.get('passive')}, start v+ "
        f"{s.get('vplus_start', float('nan')):.6g} rad/s, impacts {s.get('impacts', 0)}",
    ]
    if "vminus_limit" in s:
        lines.append(
            f"limit cycle v- = {s['vminus_limit']:.6g} rad/s, mean v+/v- = {s['ratio_mean']:.6g}"
        )
    return finish_rollout(args, scenario, result, "\n".join(lines), sys.modules[__name__])


def register_cli(commands) -> None:
    """`ballwalk stability rimless-wheel` and `ballwalk rollout rimless-wheel`."""

    add_stability_parser(
        commands,
        NAME,
        "Q-bar and equilibrium speed vs T_set: analytic, linear, nonlinear, MuJoCo",
        "0.3:1.5:25",
        "also measure in MuJoCo (slow)",
        "write JSON and Fig. 4/5 PNGs here",
        _stability_cli,
    )
    add_tset_rollout_parser(
        commands,
        NAME,
        "simulate the rimless wheel with torso",
        30,
        "torso welded, u = 0 (needs --param slope=...)",
        _rollout_cli,
    )


def validate(out_dir: Path, quick: bool = False) -> ValidationSection:
    """This walker's section of `ballwalk validate`: the checks of
    analysis/rimless_wheel_checks.py, Fig. 4 and 5, stability.json and the notes."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    v = validation(quick)
    p, table, extras = v.params, v.table, v.extras
    pp = p.point_foot()
    tdb, tdb_mj, demand = v.deadbeat_tset_analytic, v.deadbeat_tset_mujoco, v.contact_demand
    demand_txt = ", ".join(
        f"{t:g} s: {fr:.2f} (min normal force {fn:.1f} N)" for t, (fn, fr) in demand.items()
    )
    figs = [
        plot_fig4(table, extras, out_dir / "fig4_qbar_vs_tset.png"),
        plot_fig5(table, extras, out_dir / "fig5_vminus_vs_tset.png"),
    ]
    write_json_atomic(
        out_dir / "stability.json",
        {
            "rows": table,
            "extras": extras,
            "deadbeat_tset_analytic": tdb,
            "deadbeat_tset_mujoco": tdb_mj,
            "passive": v.passive,
            "contact_demand": {
                str(t): {"min_normal_force": fn, "friction_ratio": fr}
                for t, (fn, fr) in demand.items()
            },
        },
    )
    notes = (
        f"Paper's model: M = {pp.M:g} kg, l = {pp.l:g} m, I = {pp.I:g} kg m^2, 8 spokes; "
        f"R-bar (5) = {rw.rbar(pp):.6g}. MuJoCo model: sphere feet r = {p.foot_radius:g} m, "
        f"wheel inertia J = {p.wheel_inertia:g} kg m^2 (nonlinear reference includes both; "
        f"its R-bar = {rw_ref.nonlinear_rbar(p):.6g}). "
        + (f"Deadbeat T_set (analytic Q-bar = 0): {tdb:.6f} s" if tdb else "")
        + (f"; MuJoCo: {tdb_mj:.4f} s. " if tdb_mj else ". ")
        + "Q-bar of the numeric models and MuJoCo by finite differences of the stance map at "
        "each model's own fixed point; (34)-(35) estimates are in stability.json and Fig. 4 "
        "(biased by the finite perturbation, 0/0 near deadbeat). Friction demand "
        f"max |F_t/F_n| of the reference gait (MuJoCo friction {v.friction:g}; a larger demand "
        f"ends in status 'slip'): {demand_txt}."
    )
    section = ValidationSection(
        NAME,
        "Rimless wheel with torso (Asano, sections II-IV)",
        list(v.rows),
        figs,
        [],
        notes,
        key_figure=figs[0],  # Q-bar vs T_set: the prediction curves with the MuJoCo points
        data=out_dir / "stability.json",
    )
    section.link(figs[0], lambda r: "Q-bar" in r.quantity)
    section.link(figs[1], lambda r: "v-" in r.quantity)
    return section
