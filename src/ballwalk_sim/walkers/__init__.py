"""The walker registry: a static dict from CLI name to walker plug-in (walkers.protocol).

Adding a walker: write its module (see ARCHITECTURE.md), import it here and add it to
REGISTRY; or, for a plug-in outside the package (tests, experiments), call ``register``.
No module is loaded by name, so a renamed or broken walker module fails at import.
"""

from __future__ import annotations

from ballwalk_sim.analysis.compare import ValidationSection
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.walkers import ball_walker, rimless_wheel, semicircular_biped
from ballwalk_sim.walkers.protocol import MEMBERS, ComposedWalker, Walker

__all__ = ["REGISTRY", "ComposedWalker", "ValidationSection", "Walker", "available", "get"]

REGISTRY: dict[str, Walker] = {w.NAME: w for w in (rimless_wheel, semicircular_biped, ball_walker)}  # type: ignore[misc]  # modules implement the protocol structurally


def available() -> dict[str, Walker]:
    """Every registered walker (name -> walker), in registration order."""
    return dict(REGISTRY)


def get(name: str) -> Walker:
    """The walker registered under ``name`` (one-line error for an unknown name)."""
    known = available()
    if name not in known:
        raise BallwalkError(f"unknown walker '{name}' (known: {', '.join(known)})")
    return known[name]


def register(walker: Walker) -> None:
    """Add a walker plug-in from outside the package (its NAME must be new)."""
    if not isinstance(walker, Walker):
        missing = [m for m in MEMBERS if not hasattr(walker, m)]
        raise BallwalkError(f"not a walker (missing {', '.join(sorted(missing))})")
    if walker.NAME in REGISTRY and REGISTRY[walker.NAME] is not walker:
        raise BallwalkError(f"walker '{walker.NAME}' is already registered")
    REGISTRY[walker.NAME] = walker


def unregister(name: str) -> None:
    """Remove a plug-in added with ``register``."""
    REGISTRY.pop(name, None)
