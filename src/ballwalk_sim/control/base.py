"""The small controller protocol every walker's MuJoCo controller follows."""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np


class Controller(Protocol):
    """A feedback law evaluated once per control period inside a MuJoCo loop.

    reset(model, data): precompute everything the hot path needs (no per-step re-derivation).
    act(model, data) -> ctrl: actuator command (N m / N), may also set qfrc_applied.
    on_impact(model, data): called once per detected impact (support exchange, resets).
    """

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None: ...

    def act(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray: ...

    def on_impact(self, model: mujoco.MjModel, data: mujoco.MjData) -> None: ...


def at_measured_state(
    data: mujoco.MjData, nominal: mujoco.MjModel, nominal_data: mujoco.MjData
) -> None:
    """Put the controller's nominal model at the plant's measured state (qpos, qvel, time) and
    run its position and velocity stages, so its probes see the nominal dynamics there."""
    nominal_data.qpos[:] = data.qpos
    nominal_data.qvel[:] = data.qvel
    nominal_data.time = data.time
    mujoco.mj_fwdPosition(nominal, nominal_data)
    mujoco.mj_fwdVelocity(nominal, nominal_data)
