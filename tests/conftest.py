"""Test-wide settings: single-threaded BLAS (tiny matrices; threads only contend on 2 cores)."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
