"""The compiled-loop bindings (``ballwalk_sim.native``) call the same MuJoCo as the Python
bindings: a numba loop of ``mj_step`` / ``mj_step1`` + ``mj_step2`` with a feedback law gives
the bit-identical state of the Python loop, contact forces included."""

from __future__ import annotations

import mujoco
import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.resources import model_path

_step, _step1, _step2 = native.mj_step, native.mj_step1, native.mj_step2
_force = native.mj_contactForce


@numba.njit(cache=True)
def _compiled(m, d, n, qpos, qvel, ctrl, f):
    for _ in range(n):
        _step1(m, d)
        for j in range(ctrl.shape[0]):
            ctrl[j] = -20.0 * qpos[j] - 2.0 * qvel[j]
        _step2(m, d)
        _step(m, d)
    _force(m, d, 0, f.ctypes.data)


def _python(m, d, n):
    for _ in range(n):
        mujoco.mj_step1(m, d)
        for j in range(m.nu):
            d.ctrl[j] = -20.0 * d.qpos[j] - 2.0 * d.qvel[j]
        mujoco.mj_step2(m, d)
        mujoco.mj_step(m, d)


def test_compiled_loop_is_bit_identical_to_the_python_loop():
    m = mujoco.MjModel.from_xml_path(str(model_path("ball_walker.xml")))
    d1, d2 = mujoco.MjData(m), mujoco.MjData(m)
    f = np.zeros(6)
    _compiled(*native.addresses(m, d1), 1500, d1.qpos, d1.qvel, d1.ctrl, f)
    _python(m, d2, 1500)
    assert d1.ncon > 0  # the cylinder is on the floor: contact forces are compared too
    g = np.zeros(6)
    mujoco.mj_contactForce(m, d2, 0, g)
    assert np.array_equal(d1.qpos, d2.qpos) and np.array_equal(d1.qvel, d2.qvel)
    assert np.array_equal(f, g) and abs(f[0]) > 0


@numba.njit(cache=True)
def _steps_read(m, d, n, time, ncon, out):
    for k in range(n):
        _step(m, d)
        out[k, 0] = time[0]
        out[k, 1] = ncon[0]


def test_time_and_ncon_views_alias_the_struct():
    m = mujoco.MjModel.from_xml_path(str(model_path("ball_walker.xml")))
    d = mujoco.MjData(m)
    time, ncon = native.time_ncon(d)
    out = np.zeros((50, 2))
    _steps_read(*native.addresses(m, d), 50, time, ncon, out)
    assert out[-1, 0] == d.time == 50 * m.opt.timestep and out[-1, 1] == d.ncon > 0
    assert np.array_equal(out[:, 0], np.cumsum(np.full(50, m.opt.timestep)))
    time[0] = 0.25  # writable: the bindings see it
    assert d.time == 0.25
