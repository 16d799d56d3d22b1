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
def _velocities(m, d, body, out):
    _vel(m, d, native.OBJ_XBODY, body, out[0].ctypes.data, 0)
    _vel(m, d, native.OBJ_BODY, body, out[1].ctypes.data, 0)


_vel = native.mj_objectVelocity


def test_object_velocity_and_the_mjdata_views_alias_the_bindings_own_memory():
    """mj_objectVelocity from a compiled loop equals the bindings' call; the introspected
    layout finds mjData's time, ncon, qpos pointer and contact list where the bindings do."""
    m = mujoco.MjModel.from_xml_path(str(model_path("ball_walker.xml")))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 200)
    mujoco.mj_step1(m, d)
    assert d.ncon > 1
    body = m.body("torso").id
    out, ref = np.zeros((2, 6)), np.zeros((2, 6))
    _velocities(*native.addresses(m, d), body, out)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, body, ref[0], 0)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, ref[1], 0)
    assert np.array_equal(out, ref) and np.abs(ref).max() > 0
    assert native.field_view(d, "ncon", np.int32)[0] == d.ncon
    assert native.field_view(d, "time", np.float64)[0] == d.time
    assert native.field_view(d, "qpos", np.uint64)[0] == d.qpos.ctypes.data
    size, pos, friction, geom = native.contact_offsets()
    base = int(native.field_view(d, "contact", np.uint64)[0])
    arena = native.arena_view(d)
    assert arena.ctypes.data <= base < arena.ctypes.data + arena.size
    assert d.contact.pos.strides[0] == size and d.contact.pos.ctypes.data == base + pos
    assert d.contact.friction.ctypes.data == base + friction
    assert d.contact.geom.ctypes.data == base + geom
    d.time = 1.25  # a write through the bindings is seen through the view
    assert native.field_view(d, "time", np.float64)[0] == 1.25
