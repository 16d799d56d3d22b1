"""MuJoCo's C API callable from numba-compiled loops (``numba.njit``, nopython mode).

The Python bindings' ``MjModel``/``MjData`` wrap C structs whose addresses are
``model._address`` / ``data._address``; the functions below are the same ``libmujoco`` the
bindings loaded (the wheel's ``libmujoco.so.<version>``), declared as numba external
functions with pointer-sized integer arguments, so a compiled loop calls ``mj_step(m, d)`` on
the bindings' own structs without leaving machine code. The bindings' NumPy views (``data.qpos``,
``data.ctrl``, ...) alias the same memory, so a compiled loop reads and writes them as arrays.

A compiled loop gives the same floating-point results as the Python loop it replaces when it
performs the same operations in the same order (numba does not contract to FMA or reorder
without ``fastmath``, which this project never sets).
"""

from __future__ import annotations

import ctypes
import glob
import os

import llvmlite.binding
import mujoco
import numpy as np
from numba import types

_u64, _int, _void = types.uint64, types.intc, types.void


def _libmujoco_path() -> str:
    """The ``libmujoco`` shared object shipped with the installed ``mujoco`` package."""
    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
    if not found:  # pragma: no cover - every Linux wheel ships it
        raise ImportError(f"libmujoco not found beside {mujoco.__file__}")
    return found[-1]


# the symbols resolve in the library the bindings already loaded (same path, same handle);
# external functions bound by name keep the compiled loops cacheable (numba's cache=True)
llvmlite.binding.load_library_permanently(_libmujoco_path())
# (m, d): the model's and the data's ``_address``
mj_step = types.ExternalFunction("mj_step", _void(_u64, _u64))
mj_step1 = types.ExternalFunction("mj_step1", _void(_u64, _u64))
mj_step2 = types.ExternalFunction("mj_step2", _void(_u64, _u64))
mj_forward = types.ExternalFunction("mj_forward", _void(_u64, _u64))
# the position and velocity stages alone (kinematics and collision; velocity-dependent forces)
mj_fwdPosition = types.ExternalFunction("mj_fwdPosition", _void(_u64, _u64))
mj_fwdVelocity = types.ExternalFunction("mj_fwdVelocity", _void(_u64, _u64))
# (m, d, skipstage mjtStage, skipsensor): forward from a stage on (positions or velocities
# unchanged since the last forward)
mj_forwardSkip = types.ExternalFunction("mj_forwardSkip", _void(_u64, _u64, _int, _int))
# (m, d, contact id, result mjtNum[6] address): contact force in the contact frame
mj_contactForce = types.ExternalFunction("mj_contactForce", _void(_u64, _u64, _int, _u64))

STAGE_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
STAGE_POS = int(mujoco.mjtStage.mjSTAGE_POS)
STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """(model, data) C addresses for the compiled loops; valid while both objects live."""
    return int(model._address), int(data._address)


def _header_offsets() -> tuple[int, int]:
    """Byte offsets of ``time`` (mjtNum) and ``ncon`` (int) inside the mjData struct, found
    (not assumed from a header) by writing distinct sentinels through the bindings on a scratch
    MjData and locating them in the struct's memory before ``energy``."""
    d = mujoco.MjData(mujoco.MjModel.from_xml_string("<mujoco/>"))
    base = int(d._address)
    size = int(d.energy.ctypes.data) - base  # the info header: everything before energy
    raw = np.ctypeslib.as_array((ctypes.c_ubyte * size).from_address(base))
    found = []
    for t, n in ((1.2345678901234567e-3, 0x1234567), (7.654321e5, 0x7654321)):
        d.time, d.ncon = t, n
        times = np.flatnonzero(raw[: size // 8 * 8].view(np.float64) == t) * 8
        ncons = np.flatnonzero(raw[: size // 4 * 4].view(np.int32) == n) * 4
        found.append((tuple(times), tuple(ncons)))
    if found[0] != found[1] or len(found[0][0]) != 1 or len(found[0][1]) != 1:
        raise ImportError("mjData.time / mjData.ncon not found in the struct's header")
    return int(found[0][0][0]), int(found[0][1][0])


_TIME_OFFSET, _NCON_OFFSET = _header_offsets()


def time_ncon(data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(time, ncon): one-element arrays aliasing ``data.time`` (float64, s) and ``data.ncon``
    (int32) inside the C struct, for compiled loops (the bindings give these two as Python
    scalars only). Writable; valid while ``data`` lives."""
    base = int(data._address)
    t = np.ctypeslib.as_array((ctypes.c_double * 1).from_address(base + _TIME_OFFSET))
    n = np.ctypeslib.as_array((ctypes.c_int * 1).from_address(base + _NCON_OFFSET))
    return t, n
