"""Cache of gait plans, so the optimizer is not rerun per rollout: in memory and on disk.

Disk cache: ``$BALLWALK_CACHE`` (default ``~/.cache/ballwalk-sim``)/plans/<key>.pkl, keyed by
the nominal parameters, the controller spec, speed, step time, bounds, starts and seed (and a
code version); set ``BALLWALK_CACHE=off`` to disable it.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections.abc import Callable
from pathlib import Path

from ballwalk_sim.theory.ball_walker.gait import GaitPlan, plan_gait
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

CACHE_VERSION = "bw-plan-5"  # 5: single-support realizability constraints (gait.realizable)
DEFAULT_STARTS = 100
_MEMORY: dict[str, GaitPlan] = {}


def _cache_dir() -> Path | None:
    root = os.environ.get("BALLWALK_CACHE", "")
    if root.lower() == "off":
        return None
    base = Path(root) if root else Path.home() / ".cache" / "ballwalk-sim"
    return base / "plans"


def plan_key(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    speed: float,
    step_time: float,
    bounded: bool,
    starts: int,
    seed: int,
    box: str = "auto",
) -> str:
    text = repr(
        (
            CACHE_VERSION,
            p.key(),
            repr(spec),
            float(speed),
            float(step_time),
            bool(bounded),
            int(starts),
            int(seed),
            box,
        )
    )
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def get_plan(
    p: BallWalkerParams,
    spec: BallWalkerSpec | None = None,
    speed: float = 0.2,
    step_time: float = 0.5,
    bounded: bool = True,
    starts: int = DEFAULT_STARTS,
    seed: int = 0,
    workers: int | None = None,
    box: str = "auto",
) -> GaitPlan:
    """The plan for these inputs: from memory, from disk, or computed (and stored)."""
    spec = spec or BallWalkerSpec()
    key = plan_key(p, spec, speed, step_time, bounded, starts, seed, box)
    workers = workers or max(1, min(os.cpu_count() or 1, 4))
    return cached(
        key, lambda: plan_gait(p, speed, step_time, starts, seed, workers, bounded, spec, box)
    )


def cached(key: str, compute: Callable[[], GaitPlan]) -> GaitPlan:
    """The plan stored under ``key`` (memory, then disk), else ``compute()``, stored in both
    (the disk file written atomically: temp file + rename; a corrupt file is recomputed)."""
    if key in _MEMORY:
        return _MEMORY[key]
    folder = _cache_dir()
    path = folder / f"{key}.pkl" if folder else None
    if path is not None and path.is_file():
        try:
            with open(path, "rb") as fh:
                plan = pickle.load(fh)
            _MEMORY[key] = plan
            return plan
        except Exception:  # a corrupt or stale cache file is recomputed
            pass
    plan = compute()
    _MEMORY[key] = plan
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            with open(tmp, "wb") as fh:
                pickle.dump(plan, fh)
            os.replace(tmp, path)
        except OSError:
            pass
    return plan
