"""The run options of Asano's two walkers (rimless wheel with torso, semicircular-foot biped),
typed: one parse of ``Scenario.options`` instead of string lookups at every use."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, get_args, get_type_hints

from ballwalk_sim.sim.scenario import Scenario


@dataclass(frozen=True)
class AsanoOptions:
    """tset: s, set time of the output-following quintic (None: the controller TOML's);
    passive: the uncontrolled gait (rimless wheel: torso welded; biped: compass gait);
    model: MJCF path replacing the bundled model (None: ``models/`` default).

    Types are checked before a run by ``scenario_check`` (this class is the walkers' OPTIONS).
    """

    tset: float | None = None
    passive: bool = False
    model: str | None = None

    @classmethod
    def from_mapping(cls, options: dict[str, Any]) -> AsanoOptions:
        """From a scenario's options mapping (unknown keys are scenario_check's to refuse)."""
        tset = options.get("tset")
        model = options.get("model")
        return cls(
            tset=None if tset is None else float(tset),
            passive=bool(options.get("passive", False)),
            model=None if model is None else str(model),
        )

    @classmethod
    def of(cls, scenario: Scenario) -> AsanoOptions:
        return cls.from_mapping(scenario.options)


def _given_type(hint: Any) -> type:
    """The type of a given (not None) value of a field typed ``X`` or ``X | None``."""
    args = [a for a in get_args(hint) if a is not type(None)]
    return args[0] if args else hint


# The walkers' OPTIONS (name -> type of a given value), as scenario_check reads them
OPTION_TYPES: dict[str, type] = {
    name: _given_type(hint) for name, hint in get_type_hints(AsanoOptions).items()
}
