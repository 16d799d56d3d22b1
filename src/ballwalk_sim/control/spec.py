"""Controller specs in TOML, loaded into dataclasses with strict key checking."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.resources import controller_path

T = TypeVar("T")


def read_toml(name_or_path: str | Path) -> tuple[dict[str, Any], Path]:
    """Parse a bundled controller spec by name, or any TOML path, with one-line errors."""
    path = controller_path(name_or_path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh), path
    except tomllib.TOMLDecodeError as exc:
        raise BallwalkError(f"malformed TOML in {path}: {exc}") from None
    except UnicodeDecodeError:
        raise BallwalkError(f"{path} is not a TOML text file (not UTF-8)") from None
    except OSError as exc:
        raise BallwalkError(f"cannot read controller file {path}: {exc.strerror}") from None


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise BallwalkError(f"controller override '{key}': '{part}' is not a table")
    node[parts[-1]] = value


def build(cls: type[T], data: dict[str, Any], where: str) -> T:
    """Construct dataclass ``cls`` from ``data``; unknown keys, missing keys (fields without a
    default: their value lives only in the TOML) and wrong types are errors.

    Nested dataclass fields are built from TOML tables; tuples from arrays.
    """
    if not isinstance(data, dict):
        raise BallwalkError(f"{where}: expected a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - set(fields)
    if unknown:
        raise BallwalkError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))} "
            f"(known: {', '.join(sorted(fields))})"
        )
    required = [
        name
        for name, f in fields.items()
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    missing = [name for name in required if name not in data]
    if missing:
        raise BallwalkError(f"{where}: missing key(s) {', '.join(missing)}")
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = build(hint, value, f"{where}.{name}")  # type: ignore[arg-type]
            continue
        kwargs[name] = _coerce(value, hint, f"{where}.{name}")
    return cls(**kwargs)


def _coerce(value: Any, hint: Any, where: str) -> Any:
    origin = getattr(hint, "__origin__", None)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise BallwalkError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise BallwalkError(f"{where}: expected an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise BallwalkError(f"{where}: expected true/false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise BallwalkError(f"{where}: expected a string, got {value!r}")
        return value
    if origin is tuple or hint is tuple:
        if not isinstance(value, list | tuple):
            raise BallwalkError(f"{where}: expected an array, got {value!r}")
        try:
            return tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise BallwalkError(f"{where}: expected an array of numbers") from None
    return value


def load_spec(
    cls: type[T],
    name_or_path: str | Path,
    overrides: dict[str, Any] | None = None,
) -> T:
    """Load controller spec ``name_or_path`` into dataclass ``cls`` with dotted overrides."""
    data, path = read_toml(name_or_path)
    for key, value in (overrides or {}).items():
        _set_dotted(data, key, value)
    return build(cls, data, path.name)
