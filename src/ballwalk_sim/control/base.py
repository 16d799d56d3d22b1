"""The small controller protocol every walker's MuJoCo controller follows."""

from __future__ import annotations

from typing import Protocol

import mujoco
import numba
import numpy as np

from ballwalk_sim import native


class Controller(Protocol):
    """A feedback law evaluated once per control period inside a MuJoCo loop.

    reset(model, data): precompute everything the hot path needs (no per-step re-derivation).
    act(model, data) -> ctrl: actuator command (N m / N), may also set qfrc_applied.
    on_impact(model, data): called once per detected impact (support exchange, resets).
    """

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None: ...

    def act(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray: ...

    def on_impact(self, model: mujoco.MjModel, data: mujoco.MjData) -> None: ...


@numba.njit(cache=True)
def at_measured_state(nm, nd, qpos, qvel, time, nqpos, nqvel, ntime):
    """Put the controller's nominal model (addresses ``nm``, ``nd``) at the plant's measured
    state (``qpos``, ``qvel``, ``time``: the plant data's arrays and time view; ``nqpos``,
    ``nqvel``, ``ntime``: the nominal data's) and run its position and velocity stages, so its
    probes see the nominal dynamics there (compiled: called from the controllers' kernels)."""
    nqpos[:] = qpos
    nqvel[:] = qvel
    ntime[0] = time[0]
    native.mj_fwdPosition(nm, nd)
    native.mj_fwdVelocity(nm, nd)
