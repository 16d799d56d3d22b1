"""Rollout results: status, per-step records, summary, optional qpos trace."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Statuses a rollout can end with. Anything but OK is a recorded failure, never an exception.
OK = "ok"
FALL = "fall"
DIVERGED = "diverged"
SLIP = "slip"
NO_GAIT = "no_gait"
ERROR = "error"
STATUSES = (OK, FALL, DIVERGED, SLIP, NO_GAIT, ERROR)


@dataclass
class Trace:
    """Recorded trajectory for rendering: time (s) and qpos rows, at display or physics rate."""

    time: np.ndarray
    qpos: np.ndarray
    step_index: np.ndarray  # number of impacts so far at each sample

    def save(self, path) -> None:
        np.savez_compressed(path, time=self.time, qpos=self.qpos, step_index=self.step_index)

    @classmethod
    def load(cls, path) -> Trace:
        with np.load(path) as data:
            return cls(data["time"], data["qpos"], data["step_index"])


class TraceRecorder:
    """Collect qpos samples at a fixed rate (Hz) from inside a physics loop."""

    def __init__(self, fps: float = 60.0) -> None:
        self.period = 1.0 / fps
        self.next_t = 0.0
        self.times: list[float] = []
        self.rows: list[np.ndarray] = []
        self.steps: list[int] = []

    def maybe_record(self, t: float, qpos: np.ndarray, step: int) -> None:
        if t + 1e-12 >= self.next_t:
            self.times.append(t)
            self.rows.append(np.array(qpos, dtype=float))
            self.steps.append(step)
            self.next_t += self.period

    def trace(self) -> Trace:
        qpos = np.array(self.rows) if self.rows else np.zeros((0, 0))
        return Trace(np.array(self.times), qpos, np.array(self.steps, dtype=int))


@dataclass
class RolloutResult:
    """Outcome of one scenario. ``steps`` holds one JSON-ready dict per impact."""

    walker: str
    status: str
    message: str = ""
    steps: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    trace: Trace | None = None

    @property
    def ok(self) -> bool:
        return self.status == OK

    def to_json(self) -> dict[str, Any]:
        """The CLI's ``--json`` object: status, message, summary keys, steps."""
        out: dict[str, Any] = {"status": self.status}
        if self.message:
            out["message"] = self.message
        out.update(self.summary)
        out["steps"] = self.steps
        return out
