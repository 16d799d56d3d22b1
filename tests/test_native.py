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
def _struct_reads(d, out_f, out_i):
    """time, the contact rows' dist and geom pair, their first efc_vel row (via the struct)."""
    out_f[0] = native.load_f64(d, native.DATA_TIME)
    n = native.load_i32(d, native.DATA_NCON)
    out_i[0] = n
    con = native.load_u64(d, native.DATA_CONTACT)
    efc_vel = native.load_u64(d, native.DATA_EFC_VEL)
    for i in range(n):
        c = con + np.uint64(i * native.CONTACT_SIZE)
        out_f[1 + i] = native.load_f64(c, native.CONTACT_DIST)
        out_i[1 + 2 * i] = native.load_i32(c, native.CONTACT_GEOM)
        out_i[2 + 2 * i] = native.load_i32(c, native.CONTACT_GEOM + 4)
        adr = native.load_i32(c, native.CONTACT_EFC_ADDRESS)
        out_f[1 + n + i] = native.load_f64(efc_vel, 8 * adr)


def test_struct_reads_agree_with_the_bindings():
    """The compiled loop's reads of MjData's scalars and arena arrays (time, the contact list,
    constraint velocities) give the bindings' values on a walking biped's state."""
    m = mujoco.MjModel.from_xml_path(str(model_path("semicircular_biped.xml")))
    d = mujoco.MjData(m)
    d.qpos[1] = 0.99 * float(d.qpos[1])  # both feet pressed into the floor
    for _ in range(20):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    f, i = np.zeros(32), np.zeros(32, dtype=np.intc)
    _struct_reads(np.uint64(d._address), f, i)
    n = d.ncon
    assert n >= 1 and i[0] == n and f[0] == d.time > 0
    assert np.array_equal(f[1 : 1 + n], d.contact.dist[:n])
    assert np.array_equal(i[1 : 1 + 2 * n].reshape(n, 2), d.contact.geom[:n])
    assert np.array_equal(f[1 + n : 1 + 2 * n], d.efc_vel[d.contact.efc_address[:n]])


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


_vel = native.mj_objectVelocity


@numba.njit(cache=True)
def _velocities(m, d, body, out):
    _vel(m, d, native.OBJ_XBODY, body, out[0].ctypes.data, 0)
    _vel(m, d, native.OBJ_BODY, body, out[1].ctypes.data, 0)
    base = native.load_u64(d, native.DATA_CONTACT)
    out[2, 0] = native.load_f64(base, native.CONTACT_FRICTION)


def test_object_velocity_and_contact_friction_read_as_the_bindings_do():
    m = mujoco.MjModel.from_xml_path(str(model_path("ball_walker.xml")))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 200)
    mujoco.mj_step1(m, d)
    assert d.ncon > 1
    body = m.body("torso").id
    out, ref = np.zeros((3, 6)), np.zeros((3, 6))
    _velocities(*native.addresses(m, d), body, out)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, body, ref[0], 0)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, ref[1], 0)
    ref[2, 0] = d.contact.friction[0, 0]
    assert np.array_equal(out, ref) and np.abs(ref[:2]).max() > 0 and ref[2, 0] > 0


def test_package_kernels_are_stamped_with_every_package_source():
    """A kernel's cache entry depends on the sources of the compiled functions it calls: the
    rimless wheel's loop (sim/) is stamped with its law's file (control/) too."""
    from ballwalk_sim.sim import rimless_wheel

    impl = rimless_wheel._loop_kernel._cache._impl
    assert isinstance(impl.locator, native._PackageStamped)
    files = {path for path, _, _ in impl.locator.get_source_stamp()}
    assert {"control/rimless_wheel.py", "sim/rimless_wheel.py", "native.py"} <= files
    # kernels outside the package (this file's) keep numba's own per-file stamp
    assert not isinstance(_compiled._cache._impl.locator, native._PackageStamped)
