"""Checks of a Scenario against its walker before anything runs: one-line BallwalkError.

Every name a scenario uses is checked against what its walker declares, so a misspelled key is
an error instead of a silently ignored value:

- ``params``: the walker's ``PARAMETERS`` (plant parameters), finite numbers;
- ``nominal``: the same names, for a walker whose ``NOMINAL_PARAMETERS`` is true (its plant and
  controller both take them); any other walker refuses a non-empty ``nominal``;
- ``options``: the walker's ``OPTIONS``, a mapping name -> type (``float``, ``int``, ``bool``,
  ``str``, a tuple of allowed values, or a tuple of types), or a dataclass whose fields are the
  options; ``None`` is accepted for an option whose default is "as the walker decides";
- ``init_perturbation``: the walker's ``INIT_PERTURBATION`` names, finite numbers;
- ``controller`` and ``controller_overrides``: the walker's ``controller_spec(scenario)`` builds
  the controller spec (unknown TOML keys and wrong types are errors there);
- ``options.model``: the MJCF must have every named body, joint and actuator of the walker's
  bundled model (the walker's code addresses them by name);
- ``steps`` >= 1, ``seed`` >= 0, ``noise_sigma`` finite and >= 0, a push at a step in
  [0, steps) with a finite impulse;
- anything else the walker's ``check_options(scenario)`` refuses (combinations of keys).

A walker that does not declare one of these names is not checked for it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from functools import lru_cache
from types import ModuleType, UnionType
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import compile_spec, load_spec
from ballwalk_sim.resources import model_path
from ballwalk_sim.sim.scenario import Scenario

OptionType = type | tuple[Any, ...]


def is_number(v: Any) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def is_integer(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_scenario(scenario: Scenario, where: str = "") -> None:
    """Raise a one-line BallwalkError (prefixed ``where: ``) for anything the walker of
    ``scenario`` would not accept, or would silently ignore."""
    from ballwalk_sim import (
        walkers,  # at call time: walker modules import the CLI, which imports this
    )

    try:
        module = walkers.get(scenario.walker) if isinstance(scenario.walker, str) else None
        if module is None:
            raise BallwalkError("walker must be a name")
        check_run_numbers(scenario)
        _check_names(
            "parameter", scenario.params, getattr(module, "PARAMETERS", None), numbers=True
        )
        _check_nominal(module, scenario)
        _check_options(module, scenario.options)
        _check_names(
            "init_perturbation key",
            scenario.init_perturbation,
            getattr(module, "INIT_PERTURBATION", None),
            numbers=True,
        )
        model = scenario.options.get("model")
        if model is not None:
            check_model(module, str(model))
        _check_controller(module, scenario)
        extra = getattr(module, "check_options", None)
        if extra is not None:
            extra(scenario)
    except BallwalkError as exc:
        raise BallwalkError(f"{where}: {exc}" if where else str(exc)) from None


def check_run_numbers(s: Scenario) -> None:
    """steps, seed, noise and push of any walker."""
    if not is_integer(s.steps) or s.steps < 1:
        raise BallwalkError(f"steps must be an integer >= 1, got {s.steps!r}")
    if not is_integer(s.seed) or s.seed < 0:
        raise BallwalkError(f"seed must be an integer >= 0, got {s.seed!r}")
    if not is_number(s.noise_sigma) or s.noise_sigma < 0:
        raise BallwalkError(f"noise must be a finite number >= 0 (N m), got {s.noise_sigma!r}")
    if s.push is not None:
        if not is_number(s.push.impulse):
            raise BallwalkError(f"push impulse must be a finite number (N s), got {s.push.impulse}")
        if not is_integer(s.push.step) or not 0 <= s.push.step < s.steps:
            raise BallwalkError(
                f"push step must be in [0, {s.steps - 1}] (the run has {s.steps} steps), "
                f"got {s.push.step}"
            )


def _check_nominal(module: ModuleType, scenario: Scenario) -> None:
    """``scenario.nominal``: only for a walker that applies it to plant and controller."""
    if scenario.nominal and not getattr(module, "NOMINAL_PARAMETERS", False):
        raise BallwalkError(
            f"walker {scenario.walker} takes no nominal parameter values "
            "(params.NAME perturbs its plant only)"
        )
    _check_names(
        "nominal parameter", scenario.nominal, getattr(module, "PARAMETERS", None), numbers=True
    )


def _check_names(what: str, given: Any, known: Any, numbers: bool) -> None:
    if not isinstance(given, dict):
        raise BallwalkError(f"{what}s must be a table of names")
    if known is not None:
        unknown = sorted(set(given) - set(known))
        if unknown:
            listed = ", ".join(sorted(known)) or "none"
            raise BallwalkError(f"unknown {what}(s) {', '.join(unknown)} (known: {listed})")
    if numbers:
        bad = [k for k, v in given.items() if not is_number(v)]
        if bad:
            raise BallwalkError(f"{what} {bad[0]} must be a finite number, got {given[bad[0]]!r}")


def option_types(module: ModuleType) -> dict[str, OptionType] | None:
    """The walker's options as name -> type, from ``OPTIONS`` (a mapping or a dataclass)."""
    declared = getattr(module, "OPTIONS", None)
    if declared is None:
        return None
    if dataclasses.is_dataclass(declared):
        hints = get_type_hints(declared)
        return {f.name: hints.get(f.name, object) for f in dataclasses.fields(declared)}
    return dict(declared)


def _check_options(module: ModuleType, options: Any) -> None:
    types = option_types(module)
    _check_names(f"{module.NAME} option", options, types, numbers=False)
    if types is None:
        return
    for name, value in options.items():
        if value is not None and not _has_type(value, types[name]):
            raise BallwalkError(
                f"{module.NAME} option {name} must be {_describe(types[name])}, got {value!r}"
            )


def _has_type(value: Any, kind: Any) -> bool:
    if isinstance(kind, tuple):  # allowed values, or allowed types
        if all(isinstance(k, type) for k in kind):
            return any(_has_type(value, k) for k in kind)
        return value in kind
    origin = get_origin(kind)  # Literal[...] and X | None from a dataclass's type hints
    if origin is Literal:
        return value in get_args(kind)
    if origin in (Union, UnionType):
        return any(
            value is None if a is type(None) else _has_type(value, a) for a in get_args(kind)
        )
    if kind is float:
        return is_number(value)
    if kind is int:
        return is_integer(value)
    if kind is bool:
        return isinstance(value, bool)
    if isinstance(kind, type):
        return isinstance(value, kind)
    return True


def _describe(kind: Any) -> str:
    if isinstance(kind, tuple):
        return "one of " + ", ".join(
            repr(k) if not isinstance(k, type) else k.__name__ for k in kind
        )
    names = {float: "a finite number", int: "an integer", bool: "true or false", str: "a string"}
    return names.get(kind, str(kind))


def _check_controller(module: ModuleType, scenario: Scenario) -> None:
    build = getattr(module, "controller_spec", None)
    if build is None:
        return
    if scenario.controller is not None and not isinstance(scenario.controller, str):
        raise BallwalkError("controller must be a name or a TOML path")
    if not isinstance(scenario.controller_overrides, dict):
        raise BallwalkError("controller_overrides must be a table")
    key = json.dumps(
        [
            scenario.walker,
            scenario.controller,
            scenario.controller_overrides,
            {k: v for k, v in scenario.options.items() if k != "model"},
        ],
        sort_keys=True,
        default=repr,
    )
    _controller_ok(key, build, scenario)


_CONTROLLER_OK: dict[str, bool] = {}


def _controller_ok(key: str, build: Any, scenario: Scenario) -> None:
    if key not in _CONTROLLER_OK:
        build(scenario)  # raises a BallwalkError naming the bad key
        _CONTROLLER_OK[key] = True


def check_model(module: ModuleType, model: str) -> None:
    """The MJCF ``model`` has every named body, joint and actuator the walker's bundled
    model has (else a one-line error naming what is missing)."""
    bundled = getattr(module, "MODEL", None)
    if bundled is None:
        return
    path = model_path(model)  # a bundled name or a path; a missing file is a one-line error
    missing = _missing_names(str(bundled), str(path), path.stat().st_mtime_ns)
    if missing:
        raise BallwalkError(
            f"model {model} is not a {module.NAME} model: it lacks "
            + ", ".join(missing[:4])
            + (", ..." if len(missing) > 4 else "")
            + f" (as in the bundled {bundled})"
        )


@lru_cache(maxsize=32)
def _missing_names(bundled: str, model: str, mtime_ns: int) -> list[str]:
    """(mtime_ns keys the cache: an edited file is read again.)"""
    reference, candidate = _names(bundled), _names(model)
    return [
        f"{kind} '{n}'"
        for kind, names in reference.items()
        for n in names
        if n not in candidate[kind]
    ]


def _names(model: str) -> dict[str, set[str]]:
    spec, path = load_spec(model)
    m = compile_spec(spec, path)
    out: dict[str, set[str]] = {}
    for kind, count in (("body", m.nbody), ("joint", m.njnt), ("actuator", m.nu)):
        access = getattr(m, kind)
        out[kind] = {access(i).name for i in range(count) if access(i).name}
    return out
