"""Rollout results: status, per-step records, summary, optional qpos trace."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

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
        """Write ``path`` (npz) atomically: temp file in the same folder, then a rename."""
        from ballwalk_sim.jsonio import write_atomic

        write_atomic(
            path,
            lambda fh: np.savez_compressed(
                fh, time=self.time, qpos=self.qpos, step_index=self.step_index
            ),
        )

    @classmethod
    def load(cls, path) -> Trace:
        """Read a saved trace; a file that is not one is a one-line BallwalkError."""
        import zipfile

        from ballwalk_sim.errors import BallwalkError

        try:
            with np.load(path, allow_pickle=False) as data:
                trace = cls(data["time"], data["qpos"], data["step_index"])
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, AttributeError) as exc:
            raise BallwalkError(f"{path}: not a readable trace ({type(exc).__name__})") from None
        n = len(trace.time)
        if trace.qpos.ndim != 2 or trace.qpos.shape[0] != n or trace.step_index.shape != (n,):
            raise BallwalkError(f"{path}: trace arrays of inconsistent shapes")
        return trace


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


class StepRecord(Protocol):
    """One step of a rollout's step log: each walker has its own record dataclass
    (``sim.rimless_wheel_record.RimlessImpact``, ``sim.semicircular_biped_record.ImpactRecord``,
    ``sim.ball_walker_record.StepRecord``); ``to_json`` is its step in the rollout JSON."""

    def to_json(self) -> dict[str, Any]: ...


StepLog = list[StepRecord]  # the step log of a rollout: one typed record per step


class FieldsRecord:
    """Base of a step-record dataclass whose JSON step is all its fields, in order."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)  # type: ignore[call-overload]  # subclasses are dataclasses


@dataclass
class RolloutResult:
    """Outcome of one scenario. ``steps`` is its step log: one typed record per impact."""

    walker: str
    status: str
    message: str = ""
    steps: StepLog = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    trace: Trace | None = None

    @property
    def ok(self) -> bool:
        return self.status == OK

    def to_json(self) -> dict[str, Any]:
        """The CLI's ``--json`` object: status, message, summary keys, steps; no timings (see
        ``timing_json``), so the same scenario and seed give byte-identical JSON."""
        out: dict[str, Any] = {"status": self.status}
        if self.message:
            out["message"] = self.message
        out.update(without_timings(self.summary))
        out["steps"] = [without_timings(s.to_json()) for s in self.steps]
        return out

    def timing_json(self) -> dict[str, Any]:
        """The wall-clock measurements of the run (summary and per-step), kept out of
        ``to_json``: ``{summary: {...}, steps: [{...}, ...]}``."""
        return {
            "summary": timings_of(self.summary),
            "steps": [timings_of(s.to_json()) for s in self.steps],
        }


def is_timing_key(key: str) -> bool:
    """Wall-clock measurements by name: ``wall_s``, ``*_wall_s``, ``*_per_s``."""
    return key == "wall_s" or key.endswith("_wall_s") or key.endswith("_per_s")


def without_timings(record: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in record.items() if not is_timing_key(k)}


def timings_of(record: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in record.items() if is_timing_key(k)}
