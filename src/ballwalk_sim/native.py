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
import functools
import glob
import os

import llvmlite.binding
import mujoco
import numpy as np
from mujoco.introspect import structs as _structs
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
# (m, d, skipstage mjtStage, skipsensor): forward from a stage on (positions or velocities
# unchanged since the last forward)
mj_forwardSkip = types.ExternalFunction("mj_forwardSkip", _void(_u64, _u64, _int, _int))
# (m, d, contact id, result mjtNum[6] address): contact force in the contact frame
mj_contactForce = types.ExternalFunction("mj_contactForce", _void(_u64, _u64, _int, _u64))

# (m, d, objtype mjtObj, object id, result mjtNum[6] address, flg_local): [rot, lin] velocity
# of the object's frame (world orientation when flg_local is 0)
mj_objectVelocity = types.ExternalFunction(
    "mj_objectVelocity", _void(_u64, _u64, _int, _int, _u64, _int)
)

OBJ_BODY = int(mujoco.mjtObj.mjOBJ_BODY)
OBJ_XBODY = int(mujoco.mjtObj.mjOBJ_XBODY)
STAGE_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
STAGE_POS = int(mujoco.mjtStage.mjSTAGE_POS)
STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """(model, data) C addresses for the compiled loops; valid while both objects live."""
    return int(model._address), int(data._address)


# --- mjData's scalar fields and contact list as NumPy views (mujoco.introspect's layout) -------

_CTYPES = {
    "mjtNum": ctypes.c_double,
    "float": ctypes.c_float,
    "int": ctypes.c_int,
    "mjtSize": ctypes.c_int64,
    "uint64_t": ctypes.c_uint64,
    "size_t": ctypes.c_size_t,
    "uintptr_t": ctypes.c_size_t,
    "mjtBool": ctypes.c_bool,
    "mjtByte": ctypes.c_ubyte,
}


def _ctype(t) -> type:
    """The ctypes type of an introspected field type (pointers as void*)."""
    kind = type(t).__name__
    if kind == "PointerType":
        return ctypes.c_void_p
    if kind == "ArrayType":
        n = 1
        for e in t.extents:
            n *= int(e)
        return _ctype(t.inner_type) * n
    if t.name in _CTYPES:
        return _CTYPES[t.name]
    return struct_type(t.name)


@functools.cache
def struct_type(name: str) -> type[ctypes.Structure]:
    """A ctypes mirror of MuJoCo's C struct ``name`` from ``mujoco.introspect`` (field order
    and types of this MuJoCo version; the C compiler's layout rules, which ctypes follows)."""
    fields = [(f.name, _ctype(f.type)) for f in _structs.STRUCTS[name].fields]
    return type(name, (ctypes.Structure,), {"_fields_": fields})


def field_view(data: mujoco.MjData, name: str, dtype: type) -> np.ndarray:
    """A one-element array aliasing the scalar field ``name`` of the C ``mjData`` (``time``,
    ``ncon``, the ``contact`` pointer, ...): compiled loops read it as it changes."""
    offset = getattr(struct_type("mjData"), name).offset
    ct = np.ctypeslib.as_ctypes_type(np.dtype(dtype))
    return np.ctypeslib.as_array((ct * 1).from_address(int(data._address) + offset))


@functools.cache
def contact_offsets() -> tuple[int, int, int, int]:
    """(sizeof mjContact, byte offsets of its ``pos``, ``friction`` and ``geom`` fields)."""
    c = struct_type("mjContact")
    return ctypes.sizeof(c), c.pos.offset, c.friction.offset, c.geom.offset


def arena_view(data: mujoco.MjData) -> np.ndarray:
    """The data's arena (bytes) as an array; the contact list lives in it (``d->contact``)."""
    start = int(field_view(data, "arena", np.uint64)[0])
    size = int(field_view(data, "narena", np.int64)[0])
    return np.ctypeslib.as_array((ctypes.c_ubyte * size).from_address(start))
