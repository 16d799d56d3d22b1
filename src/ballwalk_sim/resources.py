"""Locate the bundled models/ and controllers/ (wheel package data or the source checkout)."""

from __future__ import annotations

import os
from pathlib import Path

from ballwalk_sim.errors import BallwalkError

_PKG = Path(__file__).resolve().parent


def _root(kind: str) -> Path:
    for candidate in (_PKG / kind, _PKG.parents[1] / kind):
        if candidate.is_dir():
            return candidate
    raise BallwalkError(f"bundled {kind}/ folder not found (broken install?)")


def cache_dir(kind: str) -> Path | None:
    """Folder of the on-disk cache ``kind`` (plans, start speeds): under ``$BALLWALK_CACHE``
    (default ``~/.cache/ballwalk-sim``); None when ``BALLWALK_CACHE=off``."""
    root = os.environ.get("BALLWALK_CACHE", "")
    if root.lower() == "off":
        return None
    base = Path(root) if root else Path.home() / ".cache" / "ballwalk-sim"
    return base / kind


def models_dir() -> Path:
    """Folder with the bundled MJCF models."""
    return _root("models")


def controllers_dir() -> Path:
    """Folder with the bundled controller specs (TOML)."""
    return _root("controllers")


def _resolve(name_or_path: str | Path, folder: Path, suffix: str, what: str) -> Path:
    path = Path(name_or_path)
    if path.is_file():
        return path
    for candidate in (folder / path.name, folder / f"{path.name}{suffix}"):
        if path.parent == Path(".") and candidate.is_file():
            return candidate
    raise BallwalkError(f"{what} not found: {name_or_path}")


def model_path(name_or_path: str | Path) -> Path:
    """A bundled model by name (with or without .xml) or any existing MJCF path."""
    return _resolve(name_or_path, models_dir(), ".xml", "model file")


def controller_path(name_or_path: str | Path) -> Path:
    """A bundled controller spec by name (with or without .toml) or any existing TOML path."""
    return _resolve(name_or_path, controllers_dir(), ".toml", "controller file")
