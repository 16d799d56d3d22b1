"""Committed warm starts of the nonlinear plan: one JSON file per variant gait under
``theory/ball_walker/plan_starts/``, written by ``scripts/make_plan_start.py`` (never by hand).

A start holds the x0 of an exact, realizable gait (33) on the rigid nonlinear model found by a
slow route (continuation from the linear optima, then through parameter and option stages,
minutes to tens of minutes on 2 cores) and the inputs it was found for: the nominal parameters
(the variant's), speed, step time, bounds, the plan options (x0 box, rate box, sole margin),
the realizability limits and the impact model. A plan whose inputs match exactly is solved
from that x0 alone, on the nonlinear model, with no continuation (seconds): the start is only
a warm start, the plan is still the optimizer's answer on this code (exactness and
constraints are re-checked).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

STARTS_DIR = Path(__file__).resolve().parent / "plan_starts"


@dataclass(frozen=True)
class PlanInputs:
    """What a nonlinear plan depends on besides the code (units: rad/s, s, rad, N)."""

    params: dict[str, float]
    speed: float
    step_time: float
    bounded: bool
    box: str
    rate_box: float | None
    sole_margin: float
    normal_force_min: float
    friction_use: float
    mu: float
    impact_model: str = "paper"  # collision.impact_model of the plan's problem

    @classmethod
    def of(
        cls,
        p: BallWalkerParams,
        spec: BallWalkerSpec,
        speed: float,
        step_time: float,
        bounded: bool,
        box: str,
        rate_box: float | None,
        sole_margin: float,
    ) -> PlanInputs:
        return cls(
            {k: float(v) for k, v in asdict(p).items()},
            float(speed),
            float(step_time),
            bool(bounded),
            str(box),
            None if rate_box is None else float(rate_box),
            float(sole_margin),
            float(spec.gait.normal_force_min),
            float(spec.gait.friction_use),
            float(spec.collision.mu),
            str(spec.collision.impact_model),
        )

    def matches(self, other: PlanInputs) -> bool:
        """Same inputs (floats to 1e-12 relative)."""
        a, b = asdict(self), asdict(other)
        if set(a["params"]) != set(b["params"]):
            return False
        pairs = [(a["params"][k], b["params"][k]) for k in a["params"]]
        for k in a:
            if k == "params":
                continue
            if isinstance(a[k], float) and isinstance(b[k], float):
                pairs.append((a[k], b[k]))
            elif a[k] != b[k]:
                return False
        return all(math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-15) for x, y in pairs)


def _read(path: Path) -> tuple[PlanInputs, np.ndarray] | None:
    try:
        data = json.loads(path.read_text())
        inputs = PlanInputs(**data["inputs"])
        x0 = np.asarray(data["x0"], float)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if x0.shape != (8,) or not np.all(np.isfinite(x0)):
        return None
    return inputs, x0


def find_start(inputs: PlanInputs, folder: Path = STARTS_DIR) -> np.ndarray | None:
    """The committed x0 for exactly these inputs, or None."""
    if not folder.is_dir():
        return None
    for path in sorted(folder.glob("*.json")):
        entry = _read(path)
        if entry is not None and entry[0].matches(inputs):
            return entry[1]
    return None


def write_start(
    path: Path, name: str, inputs: PlanInputs, x0: np.ndarray, info: dict[str, Any]
) -> None:
    """Write one start file (``info``: how it was found, its E, the command)."""
    data = {
        "name": name,
        "inputs": asdict(inputs),
        "x0": [float(v) for v in x0],
        **info,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")
