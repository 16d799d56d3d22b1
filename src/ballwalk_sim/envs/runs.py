"""A user's controller through the environments: ``--policy module:callable`` loaded with
one-line errors, one episode as a ``RolloutResult`` (the rollouts' status words), and the
``ballwalk rollout WALKER --policy`` command.

A policy is ``policy(time_step) -> action`` (``dm_env.TimeStep`` in, array of the action
spec's shape out); a class named by ``--policy`` is instantiated with no arguments first (so
``ballwalk_sim.policies:RimlessOutputFollowing`` is the testbed's own controller).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import dm_env
import numpy as np

from ballwalk_sim import envs, walkers
from ballwalk_sim.envs.ball_walker import PlantStep
from ballwalk_sim.envs.common import TaskConfig
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.result import ERROR, OK, RolloutResult, TraceRecorder
from ballwalk_sim.sim.rimless_wheel_record import RimlessImpact
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.sim.semicircular_biped_record import ImpactRecord

Policy = Callable[[dm_env.TimeStep], Any]


def load_policy(text: str) -> Policy:
    """``module:callable`` or ``path/to/file.py:callable`` -> the policy (one-line errors)."""
    module_name, sep, attr = text.rpartition(":")
    if not sep or not module_name or not attr:
        raise BallwalkError(f"--policy expects MODULE:CALLABLE, got '{text}'")
    if module_name.endswith(".py"):
        path = Path(module_name)
        if not path.is_file():
            raise BallwalkError(f"--policy: no file {path}")
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            raise BallwalkError(f"--policy: {path} failed to load: {_one_line(exc)}") from None
    else:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            raise BallwalkError(f"--policy: cannot import '{module_name}' ({exc})") from None
        except Exception as exc:
            raise BallwalkError(f"--policy: '{module_name}' failed: {_one_line(exc)}") from None
    if not hasattr(module, attr):
        raise BallwalkError(f"--policy: '{module_name}' has no attribute '{attr}'")
    target = getattr(module, attr)
    if isinstance(target, type):
        try:
            target = target()
        except Exception as exc:
            raise BallwalkError(f"--policy: {attr}() failed: {_one_line(exc)}") from None
    if not callable(target):
        raise BallwalkError(f"--policy: '{text}' is not callable ({type(target).__name__})")
    return target


def _one_line(exc: BaseException) -> str:
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def run_episode(
    env: dm_env.Environment, policy: Policy, record_trace: bool = False
) -> RolloutResult:
    """One episode of ``policy`` on ``env``: status (the rollouts' words; 'error' when the
    policy raises or returns a non-finite action), the step log and a summary (steps
    survived, mean forward speed of the main body in m/s, mean impact ratio)."""
    physics, task = env.physics, env.task
    nu = env.action_spec().shape
    trace = TraceRecorder() if record_trace else None
    ts = env.reset()
    x0, t0 = float(physics.data.qpos[0]), float(physics.data.time)
    control_steps = 0
    status, message = OK, ""
    while not ts.last():
        try:
            action = np.asarray(policy(ts), dtype=float)
        except Exception as exc:  # the user's code: a recorded failure, not a traceback
            status, message = ERROR, f"policy raised {_one_line(exc)}"
            break
        if action.shape != nu:
            raise BallwalkError(f"--policy: returned an action of shape {action.shape}, need {nu}")
        ts = env.step(action)
        control_steps += 1
        if trace is not None:
            trace.maybe_record(float(physics.data.time), physics.data.qpos, ts_step(ts))
    if status == OK:
        status, message = task.status, task.message
    records = [EpisodeStep(r) for r in physics.monitor.records]
    elapsed = float(physics.data.time) - t0
    ratios = [r.record.ratio for r in records[1:] if math.isfinite(r.record.ratio)]
    summary = {
        "walker_env": True,
        "steps_survived": len(records),
        "control_steps": control_steps,
        "time_s": elapsed,
        "speed": (float(physics.data.qpos[0]) - x0) / elapsed if elapsed > 0 else None,
        "ratio_mean": float(np.mean(ratios)) if ratios else None,
    }
    extra = getattr(task.kit, "episode_summary", None)  # the walker's own figures
    if extra is not None:
        summary.update(extra(physics.monitor.records))
    return RolloutResult(
        task.kit.NAME, status, message, records, summary, trace.trace() if trace else None
    )


def ts_step(ts: dm_env.TimeStep) -> int:
    return int(ts.observation["step_index"][0])


@dataclass(frozen=True)
class EpisodeStep:
    """One step of an environment episode's step log: the walker's own record (its monitor's),
    every field of it in the JSON (``details``)."""

    record: RimlessImpact | ImpactRecord | PlantStep

    def to_json(self) -> dict[str, Any]:
        return _json_ready(self.record.details())


def _json_ready(record: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in record.items():
        if isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, np.floating | np.integer):
            value = value.item()
        out[key] = value
    return out


# --- ballwalk rollout WALKER --policy -------------------------------------------------------


def env_for(scenario: Scenario, control_timestep: float | None = None) -> dm_env.Environment:
    """The environment a rollout scenario describes (steps, seed, noise, push, params,
    options such as tset and model)."""
    config = TaskConfig(steps=scenario.steps, push=scenario.push, noise_sigma=scenario.noise_sigma)
    return envs.load(
        scenario.walker,
        params=scenario.params,
        seed=scenario.seed,
        steps=scenario.steps,
        options=scenario.options,
        config=config,
        control_timestep=control_timestep,
        init_perturbation=scenario.init_perturbation,
    )


def rollout_cli(args: argparse.Namespace) -> int:
    """`ballwalk rollout WALKER --policy MODULE:CALLABLE ...` through the environment; the
    command line is checked as the walker's own rollout checks it, before anything runs."""
    from ballwalk_sim.cli_common import finish_rollout, tset_rollout_scenario

    walker = args.walker
    if walker not in envs.KITS:
        raise BallwalkError(f"--policy: no environment for walker '{walker}' yet")
    if getattr(args, "passive", False):
        raise BallwalkError("--policy drives the actuated walker: drop --passive")
    own = getattr(walkers.get(walker), "rollout_scenario", None)  # the ball walker's options
    scenario = tset_rollout_scenario(walker, args) if own is None else own(args)
    policy = load_policy(args.policy)
    env = env_for(scenario)
    result = run_episode(env, policy, record_trace=args.out is not None or args.video is not None)
    result.summary["policy"] = args.policy
    s = result.summary
    human = "\n".join(
        [
            f"status: {result.status}" + (f" ({result.message})" if result.message else ""),
            f"policy {args.policy}: {s['steps_survived']} steps in {s['time_s']:.4g} s, "
            f"speed {_fmt(s['speed'])} m/s, mean impact ratio {_fmt(s['ratio_mean'])}",
        ]
        + (
            [f"mean rolling speed {_fmt(s['mean_speed'])} rad/s"]
            if s.get("mean_speed") is not None
            else []
        )
    )
    return finish_rollout(args, scenario, result, human, walkers.get(scenario.walker))


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.6g}"
