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
from pathlib import Path

import llvmlite.binding
import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import caching
from numba.extending import intrinsic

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


# --- raw reads of MjData's scalar fields and arena arrays ------------------------------------
# The bindings' NumPy views have a fixed shape, so a compiled loop reads the fields that change
# size (the contact list, the constraint rows) and the scalars (time, ncon: ``_header_offsets``)
# through the struct. The offsets are measured on the bindings' own objects at import (the
# layout of the installed MuJoCo, not a header copy) and checked against the bindings' values.


def _load(llty):
    @intrinsic
    def load(typingctx, base, offset):
        """The value at address ``base + offset`` (bytes; integers of any width)."""
        if not isinstance(base, types.Integer) or not isinstance(offset, types.Integer):
            return None
        nbty = {"double": types.float64, "i32": types.int32, "i64": types.uint64}[str(llty)]

        def codegen(context, builder, signature, args):
            b = context.cast(builder, args[0], signature.args[0], types.uint64)
            o = context.cast(builder, args[1], signature.args[1], types.uint64)
            ptr = builder.inttoptr(builder.add(b, o), llty.as_pointer())
            return builder.load(ptr)

        return nbty(base, offset), codegen

    return load


load_f64 = _load(ir.DoubleType())
load_i32 = _load(ir.IntType(32))
load_u64 = _load(ir.IntType(64))


def _measure_layout() -> dict[str, int]:
    """Byte offsets in mjData (``DATA_*``) and mjContact (``CONTACT_*``, ``CONTACT_SIZE``),
    from the bindings' views of a small model's data with contacts and constraint rows."""
    xml = """<mujoco><worldbody><geom type="plane" size="5 5 .1"/>
      <body pos="0 0 .09"><freejoint/><geom type="sphere" size=".1" pos=".3 0 0"/>
      <geom type="sphere" size=".1" pos="-.3 0 0"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    base = int(d._address)
    header = d.energy.ctypes.data - base  # the info header, then the pointer block
    nwords = header // 8 + 4096
    words = np.frombuffer(ctypes.string_at(base, 8 * nwords), dtype=np.uint64)

    def pointer_field(value: int, then: int) -> int:
        """The offset of the pointer field holding ``value`` followed by one holding ``then``
        (an empty array shares its neighbour's address: the pair is unique)."""
        hits = np.flatnonzero((words[:-1] == np.uint64(value)) & (words[1:] == np.uint64(then)))
        if hits.size != 1:
            raise ImportError(f"native: mjData pointer at {value:#x} found {hits.size} times")
        return 8 * int(hits[0])

    con = d.contact
    names = ("dist", "pos", "frame", "friction", "dim")
    fields = {name: getattr(con, name).ctypes.data for name in names}
    fields["geom"] = con.geom.ctypes.data
    fields["efc_address"] = con.efc_address.ctypes.data
    start = min(fields.values())
    out = {
        "DATA_TIME": _TIME_OFFSET,
        "DATA_NCON": _NCON_OFFSET,
        "DATA_CONTACT": pointer_field(d.cfrc_ext.ctypes.data, start) + 8,
        "DATA_EFC_VEL": pointer_field(d.efc_vel.ctypes.data, d.efc_aref.ctypes.data),
        "CONTACT_SIZE": int(con.geom.strides[0]),
    }
    out.update({f"CONTACT_{k.upper()}": v - start for k, v in fields.items()})
    # the reads agree with the bindings' values
    c1 = start + out["CONTACT_SIZE"]
    checks = (
        (_read(base + out["DATA_TIME"], ctypes.c_double), d.time),
        (_read(base + out["DATA_NCON"], ctypes.c_int), d.ncon),
        (_read(base + out["DATA_CONTACT"], ctypes.c_uint64), start),
        (_read(base + out["DATA_EFC_VEL"], ctypes.c_uint64), d.efc_vel.ctypes.data),
        (_read(c1 + out["CONTACT_DIST"], ctypes.c_double), con.dist[1]),
        (_read(c1 + out["CONTACT_FRICTION"], ctypes.c_double), con.friction[1, 0]),
        (_read(c1 + out["CONTACT_GEOM"] + 4, ctypes.c_int), con.geom[1, 1]),
        (_read(c1 + out["CONTACT_EFC_ADDRESS"], ctypes.c_int), con.efc_address[1]),
    )
    if d.ncon != 2 or d.time != 0.0 or any(a != b for a, b in checks):
        raise ImportError(f"native: mjData layout not understood ({checks})")
    return out


def _read(address: int, ctype) -> float | int:
    return ctype.from_address(address).value


LAYOUT = _measure_layout()
DATA_TIME, DATA_NCON = LAYOUT["DATA_TIME"], LAYOUT["DATA_NCON"]
DATA_CONTACT, DATA_EFC_VEL = LAYOUT["DATA_CONTACT"], LAYOUT["DATA_EFC_VEL"]
CONTACT_SIZE, CONTACT_DIST = LAYOUT["CONTACT_SIZE"], LAYOUT["CONTACT_DIST"]
CONTACT_POS, CONTACT_FRAME = LAYOUT["CONTACT_POS"], LAYOUT["CONTACT_FRAME"]
CONTACT_DIM, CONTACT_GEOM = LAYOUT["CONTACT_DIM"], LAYOUT["CONTACT_GEOM"]
CONTACT_FRICTION = LAYOUT["CONTACT_FRICTION"]
CONTACT_EFC_ADDRESS = LAYOUT["CONTACT_EFC_ADDRESS"]


# --- the compiled kernels' cache: valid only for the sources they were compiled from ------------

_PACKAGE = Path(__file__).resolve().parent


@functools.cache
def package_stamp() -> tuple:
    """(path, mtime, size) of every source file of the package, read once per process.

    numba's cache (``cache=True``) stamps a kernel's entry with its own file only, so a kernel
    that calls a compiled function of another file (the rimless wheel's loop calls its law in
    control/) would keep running the old callee after that file changed (checked: it does).
    The locators below stamp the package's kernels with every package source instead: any
    change recompiles them on their next use.
    """
    return tuple(
        (str(p.relative_to(_PACKAGE)), st.st_mtime_ns, st.st_size)
        for p in sorted(_PACKAGE.rglob("*.py"))
        for st in (p.stat(),)
    )


class _PackageStamped:
    """Mixin of a numba cache locator: the package stamp, for the package's files only."""

    def get_source_stamp(self):
        return package_stamp()

    @classmethod
    def from_function(cls, py_func, py_file):
        if not Path(py_file).resolve().is_relative_to(_PACKAGE):
            return None
        return super().from_function(py_func, py_file)


class _PackageUserProvidedLocator(_PackageStamped, caching.UserProvidedCacheLocator):
    """$NUMBA_CACHE_DIR, stamped with the package."""


class _PackageInTreeLocator(_PackageStamped, caching.InTreeCacheLocator):
    """__pycache__ beside the source, stamped with the package."""


class _PackageUserWideLocator(_PackageStamped, caching.UserWideCacheLocator):
    """The user-wide cache (a read-only install), stamped with the package."""


caching.CacheImpl._locator_classes[:0] = [
    _PackageUserProvidedLocator,
    _PackageInTreeLocator,
    _PackageUserWideLocator,
]
