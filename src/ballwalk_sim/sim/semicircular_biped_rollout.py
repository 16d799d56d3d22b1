"""One biped rollout: the controller from its TOML spec, the BipedSim, and the run from a
planned start (pre-impact speed, or the passive gait's section state) to the rollout JSON
(no theory is built here)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ballwalk_sim.control.semicircular_biped import BipedOutputFollowing, OutputFollowingSpec
from ballwalk_sim.params.semicircular_biped import params_from_model
from ballwalk_sim.plant import Plant
from ballwalk_sim.sim.result import RolloutResult, TraceRecorder
from ballwalk_sim.sim.scenario import Push
from ballwalk_sim.sim.semicircular_biped import BipedSim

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
) -> RolloutResult:
    """Run ``steps`` impacts from ``start``. JSON steps ``{t_impact, theta_plus,
    thetadot_plus}`` (angles from the true vertical): the steps are the ImpactRecords, each
    with the plant's slope."""
    trace = TraceRecorder() if record_trace else None
    sim = biped_sim(plant, controller, passive, noise_sigma, seed, push, trace)
    if start.theta is None:
        sim.start(start.stance_rate)
    else:
        sim.start(start.stance_rate, theta=start.theta, swing_rate=start.swing_rate)
    recs = sim.run(steps)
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
