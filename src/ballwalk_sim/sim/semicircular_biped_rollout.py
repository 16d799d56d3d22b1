"""One biped rollout: the controller from its TOML spec, the BipedSim, and the run from a
planned start (pre-impact speed, or the passive gait's section state) to the rollout JSON
(no theory is built here)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ballwalk_sim.control.semicircular_biped import (
    BipedOutputFollowing,
    OutputFollowingSpec,
    load_controller_spec,
)
from ballwalk_sim.params.semicircular_biped import load, make_plant, params_from_model
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.result import RolloutResult, TraceRecorder
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.sim.semicircular_biped import BipedSim
from ballwalk_sim.sim.semicircular_biped_record import ImpactRecord

WALKER = "biped"


@dataclass(frozen=True)
class BipedStart:
    """Where a rollout starts, just after an impact: the stance rate (rad/s) and, for the
    passive gait, the leg angles (rad, from the floor normal) and the swing rate (rad/s)."""

    stance_rate: float
    theta: tuple[float, float] | None = None
    swing_rate: float | None = None


def make_controller(
    plant: Plant, spec: OutputFollowingSpec, *, nominal: Plant | None = None
) -> BipedOutputFollowing:
    """The output-following controller; it uses the nominal model's impact posture alpha and,
    when ``nominal`` is a model other than the (perturbed) plant, probes the nominal model."""
    probe = nominal.model if nominal is not None and nominal is not plant else None
    if spec.passive:
        probe = None
    return BipedOutputFollowing(spec, params_from_model((nominal or plant).model).alpha, probe)


# --- a scenario's parts (the walker plug-in's members; also the lockstep batch's setup) ---------


def nominal_plant(scenario: Scenario) -> Plant:
    """The controller's model: the unmodified MJCF."""
    return load(None, AsanoOptions.of(scenario).model)


def controller_spec(scenario: Scenario) -> OutputFollowingSpec:
    """The scenario's controller TOML with its ``tset`` and ``passive`` options applied."""
    opts = AsanoOptions.of(scenario)
    overrides = dict(scenario.controller_overrides)
    if opts.tset is not None:
        overrides["tset"] = opts.tset
    if opts.passive:
        overrides["passive"] = True
    return load_controller_spec(scenario.controller, overrides)


def scenario_controller(scenario: Scenario, nominal: Plant, plant: Plant) -> BipedOutputFollowing:
    """The output-following controller of the scenario's TOML, with the nominal alpha."""
    return make_controller(plant, controller_spec(scenario), nominal=nominal)


def plan(
    scenario: Scenario, nominal: Plant, plant: Plant, controller: BipedOutputFollowing
) -> BipedStart:
    """Where the rollout starts just after an impact: the nonlinear reference's limit cycle
    of the nominal model (xi1 of the plant), or the passive compass gait of the plant;
    ``init_perturbation['dv_plus']`` (rad/s) is added to the stance rate. NoGaitError
    without a gait."""
    from ballwalk_sim.theory.compass_gait import passive_start
    from ballwalk_sim.theory.semicircular_biped import xi1_impulse
    from ballwalk_sim.theory.semicircular_biped_reference import start_vminus

    dv = float(scenario.init_perturbation.get("dv_plus", 0.0))
    p_true = params_from_model(plant.model)
    if AsanoOptions.of(scenario).passive:
        z0 = passive_start(p_true)
        return BipedStart(z0[1] + dv, (-z0[0], z0[0]), z0[2])
    v0 = start_vminus(params_from_model(nominal.model), controller.spec.tset)
    return BipedStart(xi1_impulse(p_true) * v0 + dv)


def scenario_parts(scenario: Scenario) -> tuple[Plant, Plant, BipedOutputFollowing, BipedStart]:
    """Nominal and (perturbed) plant, controller and planned start (NoGaitError: none)."""
    nominal = nominal_plant(scenario)
    plant = make_plant(scenario) if scenario.params else nominal
    controller = scenario_controller(scenario, nominal, plant)
    return nominal, plant, controller, plan(scenario, nominal, plant, controller)


# --- the run -------------------------------------------------------------------------------


def build_sim(
    plant: Plant,
    spec: OutputFollowingSpec,
    *,
    nominal: Plant | None = None,
    passive: bool = False,
    noise_sigma: float = 0.0,
    seed: int = 0,
    push: Push | None = None,
    recorder: TraceRecorder | None = None,
) -> BipedSim:
    """A BipedSim on ``plant`` under ``make_controller``'s controller (the controller keeps
    the ``nominal`` model's alpha; default: the plant's)."""
    controller = make_controller(plant, spec, nominal=nominal)
    return biped_sim(plant, controller, passive, noise_sigma, seed, push, recorder)


def biped_sim(
    plant: Plant,
    controller: BipedOutputFollowing,
    passive: bool = False,
    noise_sigma: float = 0.0,
    seed: int = 0,
    push: Push | None = None,
    recorder: TraceRecorder | None = None,
) -> BipedSim:
    """The BipedSim stepping ``plant`` under ``controller``."""
    return BipedSim(
        plant.model,
        params_from_model(plant.model),
        controller,
        passive=passive,
        noise_sigma=noise_sigma,
        seed=seed,
        push=push,
        recorder=recorder,
    )


def start_sim(sim: BipedSim, start: BipedStart) -> None:
    """Put ``sim`` at the planned start, just after an impact."""
    if start.theta is None:
        sim.start(start.stance_rate)
    else:
        sim.start(start.stance_rate, theta=start.theta, swing_rate=start.swing_rate)


def rollout_result(
    sim: BipedSim,
    recs: list[ImpactRecord],
    plant: Plant,
    controller: BipedOutputFollowing,
    passive: bool,
    trace: TraceRecorder | None = None,
) -> RolloutResult:
    """The rollout JSON of a finished run (``sim``'s status and physics steps, the records
    ``recs``, each with the plant's slope); shared by ``rollout`` and the lockstep batch."""
    half = recs[len(recs) // 2 :]
    summary = {
        "period": float(np.mean([r.step_time for r in half])) if half else None,
        "tset": None if passive else controller.spec.tset,
        "passive": passive,
        "impacts": len(recs),
        "physics_steps": sim.k,
    }
    if half:
        summary["vminus_limit"] = float(np.mean([r.vminus for r in half[-4:]]))
        summary["ratio_mean"] = float(np.mean([r.ratio for r in half]))
    slope = params_from_model(plant.model).slope
    return RolloutResult(
        WALKER,
        sim.status,
        sim.message,
        [replace(r, slope=slope) for r in recs],
        summary,
        trace.trace() if trace else None,
    )


def rollout(
    plant: Plant,
    controller: BipedOutputFollowing,
    start: BipedStart,
    steps: int,
    *,
    passive: bool = False,
    noise_sigma: float = 0.0,
    seed: int = 0,
    push: Push | None = None,
    record_trace: bool = False,
    max_physics_steps: int | None = None,
) -> RolloutResult:
    """Run ``steps`` impacts from ``start`` (``max_physics_steps``: or that many physics
    steps, a benchmark's fixed length). JSON steps ``{t_impact, theta_plus,
    thetadot_plus}`` (angles from the true vertical): the steps are the ImpactRecords, each
    with the plant's slope."""
    trace = TraceRecorder() if record_trace else None
    sim = biped_sim(plant, controller, passive, noise_sigma, seed, push, trace)
    start_sim(sim, start)
    recs = sim.run(steps, max_physics_steps)
    return rollout_result(sim, recs, plant, controller, passive, trace)


def scenario_rollout(
    scenario: Scenario,
    plant: Plant,
    controller: BipedOutputFollowing,
    plan: BipedStart,
    record_trace: bool = False,
    max_physics_steps: int | None = None,
) -> RolloutResult:
    """MuJoCo from ``plan`` for ``scenario.steps`` impacts (noise and push of the scenario;
    ``max_physics_steps``: at most that many physics steps)."""
    return rollout(
        plant,
        controller,
        plan,
        scenario.steps,
        passive=AsanoOptions.of(scenario).passive,
        noise_sigma=scenario.noise_sigma,
        seed=scenario.seed,
        push=scenario.push,
        record_trace=record_trace,
        max_physics_steps=max_physics_steps,
    )
