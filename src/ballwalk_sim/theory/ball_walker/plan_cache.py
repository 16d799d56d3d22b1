"""Cache of gait plans, so the optimizer is not rerun per rollout: in memory and on disk.

Disk cache: ``$BALLWALK_CACHE`` (default ``~/.cache/ballwalk-sim``)/plans/<key>.npz, keyed by
the nominal parameters, the controller spec, speed, step time, bounds, starts and seed (and a
code version); set ``BALLWALK_CACHE=off`` to disable it.

An entry is an npz file read with ``allow_pickle=False`` (loading it cannot run code): the
plan's dataclass tree as JSON (``__type__`` names one of the plan's own dataclasses, arrays
refer to the npz members ``a0``, ``a1``, ...) plus the format version. An entry of another
version, another type, or that does not decode is recomputed and overwritten.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ballwalk_sim.resources import cache_dir
from ballwalk_sim.theory.ball_walker.gait import GaitPlan, plan_gait
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec, load_controller_spec

# 8: the fit QP with a flat direction (rigid-lump) regularized and checked in its own units;
# 7: collision.impact_model ("paper" | "rigid-lump"); 6: realizability constraints; 5: npz + JSON
CACHE_VERSION = "bw-plan-8"
DEFAULT_STARTS = 100
_MEMORY: dict[str, GaitPlan] = {}


def _cache_dir() -> Path | None:
    return cache_dir("plans")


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
    spec = spec or load_controller_spec()
    key = plan_key(p, spec, speed, step_time, bounded, starts, seed, box)
    workers = workers or max(1, min(os.cpu_count() or 1, 4))
    return cached(
        key, lambda: plan_gait(p, speed, step_time, starts, seed, workers, bounded, spec, box)
    )


def cached(key: str, compute: Callable[[], GaitPlan]) -> GaitPlan:
    """The plan stored under ``key`` (memory, then disk), else ``compute()``, stored in both
    (the disk file written atomically: temp file + rename; an unreadable, stale or wrongly
    typed entry is recomputed)."""
    if key in _MEMORY:
        return _MEMORY[key]
    folder = _cache_dir()
    path = folder / f"{key}.npz" if folder else None
    if path is not None and path.is_file():
        plan = read_entry(path)
        if plan is not None:
            _MEMORY[key] = plan
            return plan
    plan = compute()
    _MEMORY[key] = plan
    if path is not None:
        try:
            from ballwalk_sim.jsonio import write_atomic

            data = entry_bytes(plan)
            write_atomic(path, lambda fh: fh.write(data))
        except OSError:
            pass
    return plan


# --- the entry format -----------------------------------------------------------------------


def _dataclass_types(root: type) -> dict[str, type]:
    """The dataclasses a plan is built of (found from the type hints of ``root``)."""
    found: dict[str, type] = {}

    def visit(hint: Any) -> None:
        if dataclasses.is_dataclass(hint) and isinstance(hint, type):
            name = f"{hint.__module__}.{hint.__qualname__}"
            if name in found:
                return
            found[name] = hint
            for h in typing.get_type_hints(hint).values():
                visit(h)
        for arg in typing.get_args(hint):
            visit(arg)

    visit(root)
    return found


def _types() -> dict[str, type]:
    return _dataclass_types(GaitPlan)


def _encode(obj: Any, arrays: list[np.ndarray]) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        return {
            "__type__": f"{cls.__module__}.{cls.__qualname__}",
            "fields": {
                f.name: _encode(getattr(obj, f.name), arrays) for f in dataclasses.fields(obj)
            },
        }
    if isinstance(obj, np.ndarray | np.generic):
        arrays.append(np.asarray(obj))
        return {"__array__": len(arrays) - 1, "scalar": isinstance(obj, np.generic)}
    if isinstance(obj, dict):
        if not all(isinstance(k, str) for k in obj):
            raise TypeError("plan dict keys must be strings")
        return {"__dict__": {k: _encode(v, arrays) for k, v in obj.items()}}
    if isinstance(obj, tuple):
        return {"__tuple__": [_encode(v, arrays) for v in obj]}
    if isinstance(obj, list):
        return [_encode(v, arrays) for v in obj]
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    raise TypeError(f"cannot store a {type(obj).__name__} in a plan entry")


def _decode(node: Any, arrays: dict[str, np.ndarray], types: dict[str, type]) -> Any:
    if isinstance(node, list):
        return [_decode(v, arrays, types) for v in node]
    if not isinstance(node, dict):
        return node
    if "__type__" in node:
        cls = types[node["__type__"]]  # KeyError: not one of the plan's dataclasses
        values = {k: _decode(v, arrays, types) for k, v in node["fields"].items()}
        init = {f.name for f in dataclasses.fields(cls) if f.init}
        obj = cls(**{k: v for k, v in values.items() if k in init})
        for k, v in values.items():
            if k not in init:
                object.__setattr__(obj, k, v)
        return obj
    if "__array__" in node:
        a = arrays[f"a{int(node['__array__'])}"]
        return a[()] if node.get("scalar") else a
    if "__dict__" in node:
        return {k: _decode(v, arrays, types) for k, v in node["__dict__"].items()}
    if "__tuple__" in node:
        return tuple(_decode(v, arrays, types) for v in node["__tuple__"])
    raise ValueError("unknown node in a plan entry")


def entry_bytes(plan: GaitPlan) -> bytes:
    """A plan as an npz entry (bytes)."""
    arrays: list[np.ndarray] = []
    tree = _encode(plan, arrays)
    header = json.dumps({"version": CACHE_VERSION, "plan": tree})
    buf = io.BytesIO()
    np.savez(buf, header=np.array(header), **{f"a{i}": a for i, a in enumerate(arrays)})
    return buf.getvalue()


def read_entry(path: Path) -> GaitPlan | None:
    """The plan stored in ``path``, or None where the file is not a readable entry of this
    version holding a GaitPlan (it is then recomputed)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        header = json.loads(str(arrays.pop("header")))
        if header.get("version") != CACHE_VERSION:
            return None
        plan = _decode(header["plan"], arrays, _types())
    except Exception:  # any unreadable entry (truncated, foreign, stale) is recomputed
        return None
    return plan if isinstance(plan, GaitPlan) else None
