"""Scenario: plain, JSON-serialisable, hashable data naming everything a run depends on."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.variants import PAPER, check_variant


@dataclass(frozen=True)
class Push:
    """An impulsive horizontal push on the walker's main body (N s, +x forward) at a step."""

    step: int
    impulse: float


@dataclass(frozen=True)
class Scenario:
    """Everything one rollout depends on.

    walker: registry name ('rimless-wheel', 'biped', 'ball-walker').
    params: plant-only overrides (model error), name -> SI value; the controller keeps the
        nominal model compiled from the unmodified MJCF.
    controller: bundled controller name or TOML path (None: the walker's default).
    controller_overrides: TOML keys overridden (dotted names allowed).
    noise_sigma: Gaussian actuator-torque noise, N m, drawn once per control period.
    push: optional impulsive push.
    init_perturbation: walker-specific perturbation of the initial state (name -> value).
    options: walker-specific run options (e.g. tset, passive, speed, swing, reset).
    variant: named model variant (``models/variants/<name>.toml``), the nominal model of both
        plant and controller; ``paper`` (default) is the unmodified MJCF.
    nominal: parameter values (name -> SI value) on top of the variant that change the
        nominal model of both plant and controller (a design sweep, e.g. the sole length);
        ``params`` then perturbs the plant only, on top of these.
    seed: RNG seed; the same scenario and seed give bit-identical step logs.
    steps: number of impacts (steps) to simulate.
    """

    walker: str
    steps: int = 30
    seed: int = 0
    params: dict[str, float] = field(default_factory=dict)
    controller: str | None = None
    controller_overrides: dict[str, Any] = field(default_factory=dict)
    noise_sigma: float = 0.0
    push: Push | None = None
    init_perturbation: dict[str, float] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    variant: str = PAPER
    nominal: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.variant != PAPER:
            check_variant(self.variant, self.walker)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        data = dict(data)
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise BallwalkError(f"unknown scenario key(s): {', '.join(sorted(unknown))}")
        if "walker" not in data:
            raise BallwalkError("scenario needs a 'walker'")
        push = data.get("push")
        if isinstance(push, dict):
            try:
                data["push"] = Push(int(push["step"]), float(push["impulse"]))
            except (KeyError, TypeError, ValueError):
                raise BallwalkError("push needs integer 'step' and number 'impulse'") from None
        return cls(**data)

    def canonical_json(self) -> str:
        """Sorted compact JSON of the fields; the default variant and an empty ``nominal`` are
        left out, so the keys of scenarios written before they existed stay the same."""
        data = self.to_dict()
        if data["variant"] == PAPER:
            del data["variant"]
        if not data["nominal"]:
            del data["nominal"]
        return json.dumps(data, sort_keys=True, separators=(",", ":"))

    def key(self) -> str:
        """Stable hash naming this scenario's result file (16 hex digits)."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:16]

    def __hash__(self) -> int:
        return hash(self.canonical_json())

    def with_(self, **changes: Any) -> Scenario:
        return replace(self, **changes)


def parse_push(text: str | None) -> Push | None:
    """CLI ``--push STEP:IMPULSE`` (impulse in N s, +x forward)."""
    if not text:
        return None
    step, sep, impulse = text.partition(":")
    try:
        if not sep:
            raise ValueError
        push = Push(int(step), float(impulse))
    except ValueError:
        raise BallwalkError(f"--push expects STEP:IMPULSE (e.g. 5:2.0), got '{text}'") from None
    if not math.isfinite(push.impulse):
        raise BallwalkError(f"--push impulse must be a finite number (N s), got '{impulse}'")
    if push.step < 0:
        raise BallwalkError(f"--push step must be >= 0, got {push.step}")
    return push
