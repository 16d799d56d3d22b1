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

It also keeps proxsuite's OpenMP (GNU libgomp, which is not fork-safe) at one thread unless
the user set ``OMP_NUM_THREADS``: once the parent process has run a parallel region (any
large enough proxqp solve), a worker forked from it (the plan multistart's and the sweeps'
process pools) spins forever in its first QP. Measured: a cold-cache plan (long-sole, 0.05
rad/s, T 0.6 s, 30 starts) finished in 4.8 s alone and hung for 15+ minutes at the first QP
of a start after a 400-variable QP in the parent; with one thread it takes 5.1 s.
"""

from __future__ import annotations

import os
import sys
import types

# before libgomp is loaded (it reads the variable once, at load)
os.environ.setdefault("OMP_NUM_THREADS", "1")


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
