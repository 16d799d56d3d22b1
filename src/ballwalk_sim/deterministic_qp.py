"""Make proxsuite (and qpsolvers' proxqp backend) bit-reproducible: load its plain build.

proxsuite ships three builds of the same solver and picks the widest SIMD one the CPU has
(AVX-512, AVX2, plain). Measured on this project's gait and collision QPs (mujoco 4.0.1,
proxsuite 0.7/0.8 wheels, x86-64): the AVX2 build returns different iterates for identical
inputs depending on the heap addresses of its internal work arrays (the vectorized
reductions' peeling depends on 32-byte alignment, which malloc does not guarantee), so the
same seed gave different gait optima from one process to the next (e.g. 0.14 vs 0.15 of 100
bounded starts exact). The plain build (SSE2, 16-byte alignment, which malloc does
guarantee) gave bit-identical results in every process at the same speed on these small
dense problems. Importing this module before proxsuite selects the plain build.
"""

from __future__ import annotations

import sys
import types


def select_plain_proxsuite() -> bool:
    """Before proxsuite is imported: make its loader see no AVX2/AVX-512, so it loads the
    plain build. Returns False (and changes nothing) when proxsuite is already loaded."""
    if "proxsuite" in sys.modules:
        return False
    probe = types.ModuleType("proxsuite.instructionset")
    probe.has_AVX512F = lambda: False  # type: ignore[attr-defined]
    probe.has_AVX2 = lambda: False  # type: ignore[attr-defined]
    sys.modules["proxsuite.instructionset"] = probe
    return True


select_plain_proxsuite()
