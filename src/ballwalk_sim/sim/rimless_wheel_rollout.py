"""One rimless-wheel rollout: a scenario's parts (nominal and perturbed plant, the controller
from its TOML spec, the planned start speed), the WheelSim, and the run from a planned
post-impact speed to the rollout JSON."""

from __future__ import annotations

from dataclasses import replace

from ballwalk_sim.control.rimless_wheel import (
    OutputFollowingController,
    OutputFollowingSpec,
    load_controller_spec,
)
from ballwalk_sim.params.rimless_wheel import load, make_plant, wheel_params
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.result import RolloutResult, TraceRecorder
from ballwalk_sim.sim.rimless_wheel import WheelSim
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.theory.rimless_wheel_reference import start_speed


def make_controller(
    plant: Plant,
    spec: OutputFollowingSpec,
    *,
    nominal: Plant | None = None,
    passive: bool = False,
    noise_sigma: float = 0.0,
    seed: int = 0,
) -> OutputFollowingController:
    """The output-following controller (or passive) on ``plant``; with ``nominal`` given (a
    perturbed plant), its probes run on the nominal model compiled from the unmodified MJCF."""
    return OutputFollowingController(
        spec,
        plant.model,
        wheel_params(plant).n_spokes,
        passive=passive,
        noise_sigma=noise_sigma,
        seed=seed,
        nominal=None if nominal is None else nominal.model,
    )


def build_sim(
    plant: Plant,
    spec: OutputFollowingSpec,
    *,
    nominal: Plant | None = None,
    passive: bool = False,
    noise_sigma: float = 0.0,
    seed: int = 0,
) -> WheelSim:
    """A WheelSim on ``plant`` under ``make_controller``'s controller."""
    ctrl = make_controller(
        plant, spec, nominal=nominal, passive=passive, noise_sigma=noise_sigma, seed=seed
    )
    return wheel_sim(plant, ctrl)


def wheel_sim(plant: Plant, controller: OutputFollowingController) -> WheelSim:
    """The WheelSim stepping ``plant`` under ``controller`` (geometry read from the plant)."""
    p = wheel_params(plant)
    return WheelSim(plant.model, controller, p.n_spokes, p.l, p.foot_radius)


def start_params(nominal: Plant, plant: Plant):
    """The geometry the start speed is planned on: the nominal model's, on the plant's ground
    (the slope is the experiment's, not the controller's belief)."""
    return replace(wheel_params(nominal), slope=wheel_params(plant).slope)


def rollout(
    sim: WheelSim,
    vplus_start: float,
    steps: int,
    push: Push | None = None,
    record_trace: bool = False,
    max_physics_steps: int | None = None,
) -> RolloutResult:
    """Run ``steps`` impacts from the post-impact speed ``vplus_start`` (rad/s). The steps are
    ``RimlessImpact`` records, ``{t_impact, vminus, vplus}`` in the JSON; the full records
    (stance angle, ratio, tracking error, slip, penetration, energy) go to the JSON under
    ``summary['details']``. ``max_physics_steps``: stop after that many (benchmarks)."""
    sim.set_post_impact(vplus_start)
    trace = TraceRecorder() if record_trace else None
    res = sim.run(steps, push=push, trace=trace, max_physics_steps=max_physics_steps)
    spec = sim.controller.spec
    res.summary = {
        **res.summary,
        "tset": spec.tset,
        "passive": sim.controller.passive,
        "vplus_start": vplus_start,
        "details": [r.details() for r in res.steps],
    }
    return res


# --- a scenario's parts (walkers.rimless_wheel's protocol members, the batched path's rows) ----


def nominal_plant(scenario: Scenario) -> Plant:
    """The controller's model: the unmodified MJCF (torso welded when passive)."""
    opts = AsanoOptions.of(scenario)
    return load(None, opts.model, opts.passive)


def controller_spec(scenario: Scenario) -> OutputFollowingSpec:
    """The controller spec of a scenario (file, dotted overrides, option ``tset``)."""
    return load_controller_spec(
        scenario.controller, scenario.controller_overrides, AsanoOptions.of(scenario).tset
    )


def scenario_controller(
    scenario: Scenario, nominal: Plant, plant: Plant
) -> OutputFollowingController:
    """The output-following controller of the scenario's controller TOML (T_set from the
    ``tset`` option), probing the nominal model when the plant is perturbed."""
    passive = AsanoOptions.of(scenario).passive
    return make_controller(
        plant,
        controller_spec(scenario),
        nominal=nominal if (scenario.params and not passive) else None,
        passive=passive,
        noise_sigma=scenario.noise_sigma,
        seed=scenario.seed,
    )


def plan(
    scenario: Scenario, nominal: Plant, plant: Plant, controller: OutputFollowingController
) -> float:
    """The post-impact speed to start from (rad/s): the nonlinear reference's fixed point of
    the nominal geometry on the plant's ground, plus ``init_perturbation['dv_plus']``."""
    p = start_params(nominal, plant)
    vplus = start_speed(p, controller.spec.tset, controller.passive)
    return vplus + float(scenario.init_perturbation.get("dv_plus", 0.0))


def scenario_parts(scenario: Scenario) -> tuple[Plant, Plant, OutputFollowingController, float]:
    """Nominal and (perturbed) plant, controller and planned start speed of a scenario."""
    nominal = nominal_plant(scenario)
    plant = make_plant(scenario) if scenario.params else nominal
    controller = scenario_controller(scenario, nominal, plant)
    return nominal, plant, controller, plan(scenario, nominal, plant, controller)
