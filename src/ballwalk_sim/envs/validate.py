"""`ballwalk validate --walker WALKER --policy MODULE:CALLABLE`: a user's controller measured
the way the testbed measures its own, beside the papers' controller and prediction.

Both controllers run through the same environment (``ballwalk_sim.envs``; the papers'
controller is ``policies.native_policy``, whose step log equals the native rollout's). Rows:

- steps survived of a walk, forward speed (m/s), mean impact ratio v+/v- (Asano's R-bar;
  eq. (5) for the rimless wheel), the pre-impact speed v- of the last step (rad/s; eq. (22));
- lambda = e_2 / e_1, the step-to-step multiplier of the v- error after a push (e_k: v- at
  the k-th impact after the push minus the unpushed walk's), and Q-bar = lambda / R-bar
  (eqs. (31)-(33));
- Q-bar by a central difference of one stance from the fixed point (post-impact speed
  +-FD_DELTA, the testbed's own MuJoCo method);
- the MuJoCo Floquet multiplier of the pre-impact speed map v-_k -> v-_(k+1) through the
  environment (two-step walks from v+ +- FLOQUET_DELTA; lambda = R-bar Q-bar);
- the largest push (N s, at step 1) and torque-noise sigma (N m) of a small built-in sweep
  that the walker survives for ``SWEEP_STEPS`` steps.

Ball walker (``BALL_WALKER_ROWS``): steps survived, mean rolling speed (rad/s), the largest
post-impact error against the plan's x0, the MuJoCo Floquet multipliers at the impact section
through the environment (``envs.floquet``: the policy's own fixed point, 8 coordinates; the
two largest moduli) beside the linear model's (``analysis.floquet_ball_walker``), and the push
and torque-noise sweep.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ballwalk_sim import envs, policies
from ballwalk_sim.analysis.floquet_ball_walker import (
    BALL_WALKER_DELTA,
    BallWalkerSection,
    ball_walker_prediction,
    ball_walker_scenario,
)
from ballwalk_sim.envs.common import TaskConfig
from ballwalk_sim.envs.floquet import policy_floquet
from ballwalk_sim.envs.runs import load_policy, rollout_cli, run_episode
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.sim.ball_walker_setup import run_linear, setup_for
from ballwalk_sim.sim.result import OK, RolloutResult
from ballwalk_sim.sim.scenario import Push

WALK_STEPS = 5
PUSH_STEP = 1
SWEEP_STEPS = 3
PUSH_SWEEP = {"rimless-wheel": (0.5, 2.0), "biped": (0.3, 1.5), "ball-walker": (1.0, 3.0)}  # N s
NOISE_SWEEP = (0.5, 5.0)  # N m
FD_DELTA = 5e-3  # rad/s, as sim.rimless_wheel.measure_stability
FLOQUET_DELTA = 5e-2  # rad/s, the speed multiplier's step (see speed_multiplier)


@dataclass(frozen=True)
class Measured:
    """One controller's figures (None: not measured because an earlier run failed)."""

    steps_survived: int
    status: str
    speed: float | None
    ratio_mean: float | None
    vminus_last: float | None
    multiplier: float | None
    qbar: float | None
    qbar_fd: float | None
    floquet: float | None
    push_survived: float | None
    noise_survived: float | None


def _vminus(result: RolloutResult) -> list[float]:
    return [float(r.record.vminus) for r in result.steps]


def _episode(
    walker: str, factory, config: TaskConfig, seed: int, dv_plus: float = 0.0
) -> RolloutResult:
    env = envs.load(
        walker,
        seed=seed,
        steps=config.steps,
        config=config,
        init_perturbation={"dv_plus": dv_plus} if dv_plus else None,
    )
    return run_episode(env, factory())


def qbar_fd(walker: str, factory, seed: int = 0) -> float | None:
    """Q-bar = d v-_1 / d v+_0 by a central difference of one stance from the fixed point's
    post-impact speed changed by +-FD_DELTA (rad/s), the testbed's own MuJoCo method."""
    vm = []
    for sign in (1.0, -1.0):
        res = _episode(walker, factory, TaskConfig(steps=1), seed, sign * FD_DELTA)
        if not (res.ok and res.steps):
            return None
        vm.append(float(res.steps[0].record.vminus))
    return (vm[0] - vm[1]) / (2 * FD_DELTA)


def speed_multiplier(walker: str, factory, seed: int = 0) -> float | None:
    """The MuJoCo Floquet multiplier in the speed direction: the pre-impact section's return
    map v-_1 -> v-_2 differenced over two walks from the start's post-impact speed changed by
    +-FLOQUET_DELTA (rad/s). v- is the crossing-corrected measurement; the step is ten times
    FD_DELTA because the second step's difference is ~lambda Q-bar smaller than the first's
    and at FD_DELTA it sinks into the impact-detection noise (measured: the papers'
    controller 0.066, the v+ map 0.072, against MuJoCo's 0.079 from `ballwalk floquet`)."""
    vm1, vm2 = [], []
    for sign in (1.0, -1.0):
        res = _episode(walker, factory, TaskConfig(steps=2), seed, sign * FLOQUET_DELTA)
        if not (res.ok and len(res.steps) == 2):
            return None
        vm1.append(float(res.steps[0].record.vminus))
        vm2.append(float(res.steps[1].record.vminus))
    d1 = vm1[0] - vm1[1]
    return (vm2[0] - vm2[1]) / d1 if d1 else None


def _sweeps(walker: str, factory, seed: int) -> tuple[float | None, float | None]:
    """The largest push (N s at step PUSH_STEP) and torque noise (N m) of the built-in sweep
    that the policy survives for SWEEP_STEPS steps."""
    push_ok = [
        imp
        for imp in PUSH_SWEEP[walker]
        if _episode(
            walker, factory, TaskConfig(steps=SWEEP_STEPS, push=Push(PUSH_STEP, imp)), seed
        ).ok
    ]
    noise_ok = [
        s
        for s in NOISE_SWEEP
        if _episode(walker, factory, TaskConfig(steps=SWEEP_STEPS, noise_sigma=s), seed).ok
    ]
    return (max(push_ok) if push_ok else None), (max(noise_ok) if noise_ok else None)


def measure(walker: str, factory, seed: int = 0) -> Measured:
    """All rows for the policy ``factory()`` builds (a fresh policy per episode)."""
    walk = _episode(walker, factory, TaskConfig(steps=WALK_STEPS), seed)
    push_impulse = envs.KITS[walker].PUSH.impulse
    pushed = _episode(
        walker, factory, TaskConfig(steps=WALK_STEPS, push=Push(PUSH_STEP, push_impulse)), seed
    )
    multiplier = qbar = None
    if walk.ok and pushed.ok:
        # e: v- of the pushed walk minus the unpushed walk's, from the first impact after the
        # push; one step-to-step ratio (later errors are at the impact-detection noise)
        e = (np.array(_vminus(pushed)) - np.array(_vminus(walk)))[PUSH_STEP:]
        if len(e) >= 2 and abs(e[0]) > 1e-9:
            multiplier = float(e[1] / e[0])
            rbar = walk.summary["ratio_mean"]
            qbar = multiplier / rbar if rbar else None
    push_survived, noise_survived = _sweeps(walker, factory, seed)
    vm = _vminus(walk)
    return Measured(
        len(walk.steps),
        walk.status,
        walk.summary["speed"],
        walk.summary["ratio_mean"],
        vm[-1] if vm else None,
        multiplier,
        qbar,
        qbar_fd(walker, factory, seed),
        speed_multiplier(walker, factory, seed),
        push_survived,
        noise_survived,
    )


def measure_ball_walker(factory, seed: int = 0) -> dict[str, Any]:
    """The ball walker's rows for the policy ``factory()`` builds (see the module doc)."""
    walk = _episode("ball-walker", factory, TaskConfig(steps=WALK_STEPS), seed)
    fl = policy_floquet(factory, seed)
    moduli = np.abs(fl.multipliers) if fl is not None else None
    push_survived, noise_survived = _sweeps("ball-walker", factory, seed)
    return {
        "status": walk.status,
        "steps_survived": len(walk.steps),
        "mean_speed": walk.summary.get("mean_speed"),
        "post_impact_error_max": walk.summary.get("post_impact_error_max"),
        "floquet_radius": float(moduli[0]) if moduli is not None else None,
        "floquet_second": float(moduli[1]) if moduli is not None else None,
        "push_survived": push_survived,
        "noise_survived": noise_survived,
        "floquet": None if fl is None else fl.to_dict(),
    }


def ball_walker_predicted() -> dict[str, float | None]:
    """The paper's linear model on the same plan: its walk's mean speed and post-impact
    error, and its Floquet multipliers at the same section (linear model (1) + collision
    map, Section V reset)."""
    scenario = ball_walker_scenario()
    walk = run_linear(setup_for(scenario.with_(steps=WALK_STEPS)))
    moduli = np.abs(
        ball_walker_prediction(BallWalkerSection(scenario), np.asarray(BALL_WALKER_DELTA))[
            "multipliers"
        ]
    )
    return {
        "mean_speed": walk.summary.get("mean_speed"),
        "post_impact_error_max": walk.summary.get("post_impact_error_max"),
        "floquet_radius": float(moduli[0]),
        "floquet_second": float(moduli[1]),
    }


def prediction(walker: str) -> dict[str, float | None]:
    """The paper's analytic R-bar, v-_eq and Q-bar for the nominal model at its T_set."""
    if walker == "rimless-wheel":
        from ballwalk_sim.control.rimless_wheel import load_controller_spec
        from ballwalk_sim.params.rimless_wheel import load, wheel_params
        from ballwalk_sim.theory.rimless_wheel import analytic

        a = analytic(wheel_params(load()), load_controller_spec(None).tset)
    else:
        from ballwalk_sim.control.semicircular_biped import load_controller_spec
        from ballwalk_sim.params.semicircular_biped import load, params_from_model
        from ballwalk_sim.theory.semicircular_biped_energy import predict

        a = predict(params_from_model(load().model), load_controller_spec(None).tset, "paper")
    return {
        "ratio_mean": a.rbar,
        "vminus_last": a.vminus_eq,
        "multiplier": a.multiplier,
        "qbar": a.qbar,
        "qbar_fd": a.qbar,
        "floquet": a.multiplier,
    }


ROWS = (
    ("steps_survived", f"steps survived of {WALK_STEPS}"),
    ("speed", "forward speed (m/s)"),
    ("ratio_mean", "impact ratio v+/v- (R-bar)"),
    ("vminus_last", "pre-impact speed v- (rad/s)"),
    ("multiplier", "v- error multiplier after a push (lambda)"),
    ("qbar", "Q-bar = lambda / R-bar"),
    ("qbar_fd", f"Q-bar, central difference dv+ = +-{FD_DELTA:g} rad/s"),
    ("floquet", f"MuJoCo Floquet multiplier v- -> v-, dv+ = +-{FLOQUET_DELTA:g} rad/s"),
    ("push_survived", f"largest push survived (N s, {SWEEP_STEPS} steps)"),
    ("noise_survived", f"largest torque noise survived (N m, {SWEEP_STEPS} steps)"),
)


BALL_WALKER_ROWS = (
    ("steps_survived", f"steps survived of {WALK_STEPS}"),
    ("mean_speed", "mean rolling speed (rad/s)"),
    ("post_impact_error_max", "largest post-impact error against the plan's x0"),
    ("floquet_radius", "Floquet multipliers at the impact section: largest modulus"),
    ("floquet_second", "Floquet multipliers: second modulus"),
    ("push_survived", f"largest push survived (N s, {SWEEP_STEPS} steps)"),
    ("noise_survived", f"largest ankle-torque noise survived (N m, {SWEEP_STEPS} steps)"),
)


def validate(walker: str, policy_text: str, seed: int = 0) -> dict[str, Any]:
    """The rows for the user's policy, the papers' controller and the paper's prediction."""
    if walker not in envs.KITS:
        raise BallwalkError(f"--policy: no environment for walker '{walker}' yet")
    load_policy(policy_text)  # one-line errors before any simulation
    user_factory = lambda: load_policy(policy_text)  # noqa: E731
    papers_factory = lambda: policies.native_policy(walker)  # noqa: E731
    if walker == "ball-walker":
        user = measure_ball_walker(user_factory, seed)
        papers = measure_ball_walker(papers_factory, seed)
        predicted, table = ball_walker_predicted(), BALL_WALKER_ROWS
    else:
        user = dataclasses.asdict(measure(walker, user_factory, seed))
        papers = dataclasses.asdict(measure(walker, papers_factory, seed))
        predicted, table = prediction(walker), ROWS
    rows = [
        {
            "quantity": label,
            "key": key,
            "policy": user[key],
            "papers_controller": papers[key],
            "paper_prediction": predicted.get(key),
        }
        for key, label in table
    ]
    report = {
        "walker": walker,
        "policy": policy_text,
        "policy_status": user["status"],
        "papers_controller_status": papers["status"],
        "rows": rows,
    }
    if walker == "ball-walker":
        report["floquet"] = {"policy": user["floquet"], "papers_controller": papers["floquet"]}
    return report


def markdown(report: dict[str, Any]) -> str:
    lines = [
        f"`{report['policy']}` on {report['walker']} (walk status: {report['policy_status']}; "
        f"papers' controller: {report['papers_controller_status']})",
        "",
        "| quantity | policy | papers' controller | paper's prediction |",
        "|---|---|---|---|",
    ]
    for r in report["rows"]:
        cells = [_cell(r[k]) for k in ("policy", "papers_controller", "paper_prediction")]
        lines.append(f"| {r['quantity']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.5g}" if isinstance(value, float) else str(value)


def validate_cli(args: argparse.Namespace) -> int:
    """`ballwalk validate --walker WALKER --policy MODULE:CALLABLE [--out DIR] [--json]`."""
    if len(args.walker) != 1:
        raise BallwalkError("--policy needs exactly one --walker")
    report = validate(args.walker[0], args.policy)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "policy_validation.json", report)
    text = markdown(report)
    (out / "policy_validation.md").write_text(text)
    if args.json:
        sys.stdout.write(json.dumps(report) + "\n")
    else:
        print(text, end="")
    return 0 if report["policy_status"] == OK else 1


def main_hook(args: argparse.Namespace) -> Callable[[argparse.Namespace], int] | None:
    """The handler for a command line that names ``--policy`` (None: the usual one)."""
    if getattr(args, "policy", None) is None:
        return None
    if args.command == "rollout":
        return rollout_cli
    if args.command == "validate":
        return validate_cli
    return None
