"""The walker contract: what a walker plug-in provides to the spine (CLI, report, sweeps).

A walker is a module (or any object) with these members; `walkers.REGISTRY` maps its NAME to
it. Typed as a Protocol, so a module conforms structurally (type checkers accept modules as
protocol implementations) and `isinstance(module, Walker)` checks the members at run time.

The Asano walkers are also `ComposedWalker`s: their rollout is assembled from the parts
(controller from its TOML -> plan from theory -> rollout), so ``run_scenario`` is
``rollout(scenario, plant, controller, plan(scenario, nominal, plant, controller))`` and the
rollout never builds theory itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from ballwalk_sim.analysis.compare import ValidationSection
from ballwalk_sim.plant import Parameter, Plant
from ballwalk_sim.sim.result import RolloutResult
from ballwalk_sim.sim.scenario import Scenario

# the members of Walker, for messages (typing exposes them only from Python 3.12)
MEMBERS = (
    "NAME",
    "MODEL",
    "PARAMETERS",
    "TRACK_BODY",
    "make_plant",
    "run_scenario",
    "validate",
    "register_cli",
    "video_scenario",
)


@runtime_checkable
class Walker(Protocol):
    """One walker plug-in (see ARCHITECTURE.md)."""

    NAME: str  # registry and CLI name ('rimless-wheel')
    MODEL: str  # bundled MJCF file name (models/), the only source of physical parameters
    PARAMETERS: Mapping[str, Parameter]  # named plant parameters (--param NAME=VALUE)
    TRACK_BODY: str | None  # body the render camera follows

    def make_plant(self, scenario: Scenario) -> Plant:
        """The (possibly perturbed) plant the scenario runs on; the controller keeps nominal."""
        ...

    def run_scenario(self, scenario: Scenario, record_trace: bool = False) -> RolloutResult:
        """One rollout; physical failures are a status, bad input a BallwalkError."""
        ...

    def validate(self, out_dir: Path, quick: bool) -> ValidationSection:
        """This walker's section of `ballwalk validate`: a table of named checks."""
        ...

    def register_cli(self, commands: dict[str, Any]) -> None:
        """Add its sub-commands under the walker command groups ('stability', 'rollout',
        'plan'); ``commands`` maps group name -> argparse sub-parsers."""
        ...

    def video_scenario(self, quick: bool) -> Scenario | None:
        """The run `ballwalk validate` films (None: a default rollout of a few steps)."""
        ...


@runtime_checkable
class ComposedWalker(Walker, Protocol):
    """A walker whose rollout is built from its parts: controller (from its
    controllers/*.toml), plan (from theory, for that controller) and rollout (MuJoCo, taking
    both)."""

    def make_controller(self, scenario: Scenario, nominal: Plant, plant: Plant) -> Any:
        """The controller, built from the scenario's controller TOML and the nominal model."""
        ...

    def plan(self, scenario: Scenario, nominal: Plant, plant: Plant, controller: Any) -> Any:
        """The start state / gait the rollout walks (theory's prediction on the nominal model
        for ``controller``'s settings, e.g. its T_set)."""
        ...

    def rollout(
        self, scenario: Scenario, plant: Plant, controller: Any, plan: Any, record_trace: bool
    ) -> RolloutResult:
        """Simulate ``plant`` under ``controller`` from ``plan`` (no theory built here)."""
        ...
