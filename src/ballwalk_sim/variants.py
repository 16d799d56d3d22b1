"""Named model variants, stated once as data: ``models/variants/<name>.toml`` holds the walker,
the MJCF it modifies and the values of its named parameters (SI units).

A variant becomes the *nominal* model of both the plant and the controller (``plant.load_plant``
writes its values through MjSpec before any ``--param`` override, which still perturbs the
plant only). ``paper`` is every walker's unmodified MJCF and has no file. The file name is the
variant name with '-' as '_' (``long-sole`` -> ``long_sole.toml``).
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.resources import models_dir

PAPER = "paper"
_KEYS = {"walker", "model", "description", "params"}


@dataclass(frozen=True)
class Variant:
    """A named variant: parameter values applied to ``model`` (an MJCF file name)."""

    name: str
    walker: str | None = None  # None: any walker (the paper's model)
    model: str | None = None
    description: str = ""
    params: dict[str, float] = field(default_factory=dict)


def known_variants() -> list[str]:
    """The variant names: ``paper`` and one per ``models/variants/*.toml``."""
    folder = models_dir() / "variants"
    files = sorted(folder.glob("*.toml")) if folder.is_dir() else []
    return [PAPER] + [p.stem.replace("_", "-") for p in files]


@functools.cache
def load_variant(name: str) -> Variant:
    """The variant called ``name``; a one-line error for an unknown name or a malformed file."""
    if name == PAPER:
        return Variant(PAPER, description="the paper's model, unmodified")
    path = models_dir() / "variants" / f"{str(name).replace('-', '_')}.toml"
    if not isinstance(name, str) or not path.is_file():
        raise BallwalkError(f"unknown variant '{name}' (known: {', '.join(known_variants())})")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise BallwalkError(f"malformed TOML in variant {path}: {exc}") from None
    unknown = set(data) - _KEYS
    if unknown:
        raise BallwalkError(f"variant {path}: unknown key(s) {', '.join(sorted(unknown))}")
    params = data.get("params", {})
    if not isinstance(data.get("walker"), str) or not isinstance(data.get("model"), str):
        raise BallwalkError(f"variant {path}: needs string keys 'walker' and 'model'")
    if not isinstance(params, dict):
        raise BallwalkError(f"variant {path}: [params] must be a table of numbers")
    values: dict[str, float] = {}
    for key, value in params.items():
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value)):
            raise BallwalkError(f"variant {path}: params.{key} must be a finite number")
        values[key] = float(value)
    return Variant(name, data["walker"], data["model"], str(data.get("description", "")), values)


def check_variant(name: str, walker: str) -> Variant:
    """``load_variant(name)``, and a one-line error unless it is a variant of ``walker``."""
    v = load_variant(name)
    if v.walker is not None and v.walker != walker:
        raise BallwalkError(f"variant '{name}' is a {v.walker} variant, not one of {walker}")
    return v
