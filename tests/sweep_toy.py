"""A test-only walker for the sweep infrastructure: a PD-held pendulum on the lockstep path.

Not a walker of the testbed (it lives in tests/ and is registered only by the tests). A "step"
is logged every ``options.period`` s; the pendulum "falls" when |q| > ``options.fall_angle``.
``options.raise_in = "factory"`` makes the case raise; a negative ``options.kp`` diverges.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ballwalk_sim import plant as plant_mod
from ballwalk_sim.sim import batch as batch_mod
from ballwalk_sim.sim.result import DIVERGED, ERROR, FALL, OK, FieldsRecord, RolloutResult
from ballwalk_sim.sim.scenario import Scenario

NAME = "toy-pendulum"
XML = """
<mujoco model="toy">
  <option timestep="0.001"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="1"/>
    </body>
  </worldbody>
  <actuator><motor name="tau" joint="hinge"/></actuator>
</mujoco>
"""
MODEL = str(Path(tempfile.gettempdir()) / "ballwalk_sweep_toy.xml")
Path(MODEL).write_text(XML)
TRACK_BODY = "arm"
PARAMETERS = {
    "arm_mass": plant_mod.parameter("arm_mass", "kg", "arm mass", plant_mod.body_mass("arm", "")),
}
CONTROL = {"kp": 20.0, "kd": 2.0}


@dataclass(frozen=True)
class ToyStep(FieldsRecord):
    """One logged instant: time (s), angle (rad), rate (rad/s)."""

    t: float
    q: float
    qd: float


def make_plant(scenario: Scenario) -> plant_mod.Plant:
    params = {k: v for k, v in scenario.params.items() if k in PARAMETERS}
    return plant_mod.load_plant(MODEL, PARAMETERS, params)


class ToyVector:
    """VectorWalker of the toy (see sim/batch.py)."""

    def __init__(self, scenarios) -> None:
        for s in scenarios:
            if s.options.get("raise_in") == "factory":
                raise RuntimeError("toy failure requested")
            if s.options.get("exit_in") == "factory":  # kill the worker process itself
                import os

                os._exit(3)
        self.scenarios = list(scenarios)
        self.models = [make_plant(s).model for s in scenarios]
        self.noise_mask = np.ones(1)
        self.push_body = self.models[0].body("arm").id
        self.control_every = 1
        n = len(scenarios)
        self.kp = np.array([float(s.options.get("kp", CONTROL["kp"])) for s in scenarios])
        self.kd = np.array([CONTROL["kd"]] * n)
        self.period = np.array([float(s.options.get("period", 0.05)) for s in scenarios])
        self.fall = np.array([float(s.options.get("fall_angle", 1.0)) for s in scenarios])
        self.nsteps = np.array([s.steps for s in scenarios])
        self.count = np.zeros(n, dtype=int)
        self.steps: list[list[ToyStep]] = [[] for _ in range(n)]
        self.status = [OK] * n
        self.message = [""] * n

    def initialize(self, batch) -> None:
        qpos = batch.bind("qpos")
        for i, s in enumerate(self.scenarios):
            qpos[i, 0] = s.init_perturbation.get("q0", 0.2)
        batch.forward()

    def control(self, batch, ids):
        q = batch.bind("qpos")[ids, 0]
        qd = batch.bind("qvel")[ids, 0]
        return (-self.kp[ids] * q - self.kd[ids] * qd)[:, None]

    def after_step(self, batch, ids):
        t = batch.bind("time")[ids]
        q = batch.bind("qpos")[ids, 0]
        qd = batch.bind("qvel")[ids, 0]
        done = np.zeros(len(ids), dtype=bool)
        for j, i in enumerate(ids):
            if not (np.isfinite(q[j]) and np.isfinite(qd[j])) or abs(qd[j]) > 1e3:
                self.status[i], self.message[i] = DIVERGED, f"diverged at t = {t[j]:.3f} s"
                done[j] = True
            elif abs(q[j]) > self.fall[i]:
                self.status[i], self.message[i] = FALL, f"fell at t = {t[j]:.3f} s"
                done[j] = True
            elif t[j] + 1e-9 >= (self.count[i] + 1) * self.period[i]:
                self.steps[i].append(ToyStep(float(t[j]), float(q[j]), float(qd[j])))
                self.count[i] += 1
                done[j] = self.count[i] >= self.nsteps[i]
        return done

    def step_count(self, ids):
        return self.count[ids]

    def abort(self, ids, message: str) -> None:
        for i in ids:
            self.status[i], self.message[i] = ERROR, message

    def results(self):
        return [
            RolloutResult(NAME, st, msg, steps, {"final_q": steps[-1].q if steps else None})
            for st, msg, steps in zip(self.status, self.message, self.steps)
        ]


def vector_walker(scenarios) -> ToyVector:
    return ToyVector(scenarios)


def run_scenario(scenario: Scenario, record_trace: bool = False) -> RolloutResult:
    return batch_mod.run_lockstep([scenario], vector_walker)[0]


def video_scenario(quick: bool) -> Scenario | None:
    return None  # the report films a default rollout


def register_cli(commands) -> None:
    return None


def validate(out_dir, quick):
    raise NotImplementedError("test-only walker")


def register() -> None:
    """Put the toy into the walker registry (this process and the forked workers)."""
    import sys

    from ballwalk_sim import walkers

    module = sys.modules.setdefault("sweep_toy", sys.modules[__name__])
    walkers.register(module)
    batch_mod.register(NAME, vector_walker)


def unregister() -> None:
    """Take the toy out of the registry again (other test modules must not see it)."""
    from ballwalk_sim import walkers

    walkers.unregister(NAME)
    batch_mod.BATCH_WALKERS.pop(NAME, None)
