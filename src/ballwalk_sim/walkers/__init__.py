"""Walker registry: each walker module plugs its model, parameters, runs and CLI into the spine.

A walker module provides:
    NAME: str                          registry / CLI name
    MODEL: str                         bundled MJCF file name
    PARAMETERS: dict[str, Parameter]   named parameters (plant.Parameter)
    register_cli(commands)             add its sub-commands under 'stability', 'rollout', 'plan'
    TRACK_BODY: str                    body the render camera tracks
    make_plant(scenario) -> Plant      the (possibly perturbed) plant a scenario runs on
    run_scenario(scenario, record_trace=False) -> RolloutResult
    validate(out_dir, quick) -> ValidationSection
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

from ballwalk_sim.analysis.compare import ComparisonRow
from ballwalk_sim.errors import BallwalkError

WALKER_MODULES: dict[str, str] = {
    "rimless-wheel": "ballwalk_sim.walkers.rimless_wheel",
    "biped": "ballwalk_sim.walkers.semicircular_biped",
    "ball-walker": "ballwalk_sim.walkers.ball_walker",
}


@dataclass
class ValidationSection:
    """One walker's part of the `validate` report."""

    walker: str
    title: str
    rows: list[ComparisonRow] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)
    notes: str = ""  # markdown
    wall_s: float = 0.0


def available() -> dict[str, ModuleType]:
    """Import every walker module that exists in this install (name -> module)."""
    out: dict[str, ModuleType] = {}
    for name, module in WALKER_MODULES.items():
        try:
            out[name] = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
    return out


def get(name: str) -> ModuleType:
    """The walker module registered under ``name``."""
    walkers = available()
    if name not in walkers:
        raise BallwalkError(f"unknown walker '{name}' (known: {', '.join(walkers)})")
    return walkers[name]
