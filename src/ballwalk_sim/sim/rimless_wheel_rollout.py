"""One rimless-wheel rollout: the controller from its TOML spec, the WheelSim, and the run
from a planned post-impact speed to the rollout JSON (no theory is built here)."""

from __future__ import annotations

from dataclasses import replace

from ballwalk_sim.control.rimless_wheel import OutputFollowingController, OutputFollowingSpec
from ballwalk_sim.params.rimless_wheel import wheel_params
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.result import RolloutResult, TraceRecorder
from ballwalk_sim.sim.rimless_wheel import WheelSim
from ballwalk_sim.sim.scenario import Push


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
) -> RolloutResult:
    """Run ``steps`` impacts from the post-impact speed ``vplus_start`` (rad/s). The steps are
    ``RimlessImpact`` records, ``{t_impact, vminus, vplus}`` in the JSON; the full records
    (stance angle, ratio, tracking error, slip, penetration, energy) go to the JSON under
    ``summary['details']``."""
    sim.set_post_impact(vplus_start)
    trace = TraceRecorder() if record_trace else None
    res = sim.run(steps, push=push, trace=trace)
    spec = sim.controller.spec
    res.summary = {
        **res.summary,
        "tset": spec.tset,
        "passive": sim.controller.passive,
        "vplus_start": vplus_start,
        "details": [r.details() for r in res.steps],
    }
    return res
