"""Sweep specs in TOML: a base scenario plus axes (lists or ranges, zipped or crossed) and seeds.

A spec expands into a list of ``SweepCase`` (one ``Scenario`` each, named by its hash).

```toml
[sweep]
name = "rimless-basin"          # optional, used in plot titles
seeds = 3                       # N (seeds 0..N-1) or a list of integers; default [base.seed]

[base]                          # any Scenario field (see sim/scenario.py)
walker = "rimless-wheel"
steps = 30
options = { tset = 0.7 }

[[axes]]
path = "options.tset"           # dotted path into the scenario
range = [0.5, 1.1, 7]           # [start, stop, n] inclusive, or "START:STOP:N", or values = [...]

[[axes]]
path = "init_perturbation.vplus_scale"
values = [0.5, 1.0, 1.5]
relative = false                # true: value is a fractional error on the nominal parameter
group = ""                      # axes sharing a non-empty group are zipped; groups are crossed
```

Paths: ``steps``, ``noise_sigma``, ``controller``, ``variant``, ``push.impulse``, ``push.step``,
``params.NAME``, ``nominal.NAME`` (the nominal model of plant and controller, on top of the
variant: a design axis, where ``params.NAME`` is a plant-only model error), ``options.NAME``,
``init_perturbation.NAME``, ``controller_overrides.KEY`` (KEY may itself be dotted).
``relative = true`` is only valid for ``params.NAME``: the scenario then gets
``nominal * (1 + value)`` with the nominal read from the walker's compiled MJCF (of the base
scenario's variant and nominal values).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.scenario import Push, Scenario

_SWEEP_KEYS = {"name", "seeds", "compare"}
_AXIS_KEYS = {"path", "values", "range", "relative", "group", "label", "log"}
_TOP_KEYS = {"sweep", "base", "axes"}
_PREFIXES = ("params", "nominal", "options", "init_perturbation", "controller_overrides", "push")
_SCALAR_PATHS = ("steps", "noise_sigma", "controller", "variant")


@dataclass(frozen=True)
class Axis:
    """One sweep axis: a scenario path and the coordinate values it takes."""

    path: str
    values: tuple[Any, ...]
    relative: bool = False
    group: str = ""
    label: str = ""

    @property
    def name(self) -> str:
        """Column name of this axis in the summary table."""
        return self.label or self.path


@dataclass(frozen=True)
class SweepCase:
    """One expanded case: the scenario plus its axis coordinates (as written in the spec)."""

    index: int
    scenario: Scenario
    coords: dict[str, Any]

    @property
    def key(self) -> str:
        return self.scenario.key()


@dataclass
class SweepSpec:
    """A parsed sweep spec."""

    name: str
    base: Scenario
    axes: list[Axis]
    seeds: list[int]
    compare: dict[str, str] = field(default_factory=dict)
    source: str = ""  # canonical JSON of the parsed spec (names the sweep)

    def spec_hash(self) -> str:
        return hashlib.sha256(self.source.encode()).hexdigest()[:16]

    def expand(self) -> list[SweepCase]:
        """All cases: groups of zipped axes crossed with each other, times the seeds."""
        return expand(self)


def _fail(where: str, message: str) -> BallwalkError:
    return BallwalkError(f"sweep spec {where}: {message}")


MAX_CASES = 100_000  # cases a spec may expand to unless the caller raises it (--max-cases)


def load_sweep_spec(path: str | Path, max_cases: int = MAX_CASES) -> SweepSpec:
    """Read and validate a sweep spec TOML file (one-line BallwalkError on any problem)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise BallwalkError(f"sweep spec not found: {path}") from None
    except IsADirectoryError:
        raise BallwalkError(f"sweep spec is a folder, not a file: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise BallwalkError(f"malformed TOML in {path}: {exc}") from None
    except UnicodeDecodeError:
        raise BallwalkError(f"sweep spec {path} is not a TOML text file (not UTF-8)") from None
    except OSError as exc:
        raise BallwalkError(f"cannot read sweep spec {path}: {exc.strerror}") from None
    return parse_sweep_spec(data, where=path.name, max_cases=max_cases)


def parse_sweep_spec(
    data: dict[str, Any], where: str = "<spec>", max_cases: int = MAX_CASES
) -> SweepSpec:
    """Validate a parsed TOML document into a SweepSpec.

    Every case is checked against its walker (``scenario_check``: parameter, option,
    init_perturbation and controller keys, types, model) before anything runs; a spec of more
    than ``max_cases`` cases is refused before it is expanded."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise _fail(
            where,
            f"unknown top-level key(s) {', '.join(sorted(unknown))} "
            f"(known: {', '.join(sorted(_TOP_KEYS))})",
        )
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise _fail(where, "[sweep] must be a table")
    unknown = set(sweep) - _SWEEP_KEYS
    if unknown:
        raise _fail(
            where,
            f"unknown [sweep] key(s) {', '.join(sorted(unknown))} "
            f"(known: {', '.join(sorted(_SWEEP_KEYS))})",
        )
    base_data = data.get("base")
    if not isinstance(base_data, dict):
        raise _fail(where, "needs a [base] table with at least 'walker'")
    base = _scenario(base_data, f"{where} [base]")
    axes_data = data.get("axes", [])
    if not isinstance(axes_data, list):
        raise _fail(where, "'axes' must be an array of tables ([[axes]])")
    axes = [_axis(a, f"{where} axes[{i}]", max_cases) for i, a in enumerate(axes_data)]
    names = [a.name for a in axes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise _fail(where, f"axis name(s) used twice: {', '.join(sorted(dup))}")
    paths = [a.path for a in axes]
    dup = {p for p in paths if paths.count(p) > 1}
    if dup:
        raise _fail(where, f"axis path(s) used twice: {', '.join(sorted(dup))}")
    _check_groups(axes, where)
    seeds = _seeds(sweep.get("seeds"), base.seed, where, max_cases)
    n_cases = math.prod(len(b[0].values) for b in _blocks(axes)) * len(seeds)
    if n_cases > max_cases:
        raise _fail(
            where,
            f"expands to {n_cases} cases, more than the limit of {max_cases} "
            "(raise it with --max-cases N)",
        )
    compare = sweep.get("compare", {})
    if not isinstance(compare, dict) or not all(isinstance(v, str) for v in compare.values()):
        raise _fail(where, "[sweep.compare] must map 'measured'/'predicted' to summary keys")
    bad = set(compare) - {"measured", "predicted"}
    if bad:
        raise _fail(where, f"unknown [sweep.compare] key(s) {', '.join(sorted(bad))}")
    name = sweep.get("name", Path(where).stem)
    if not isinstance(name, str):
        raise _fail(where, "[sweep] name must be a string")
    source = json.dumps(
        {"base": base.to_dict(), "axes": [a.__dict__ for a in axes], "seeds": seeds},
        sort_keys=True,
        separators=(",", ":"),
        default=list,
    )
    spec = SweepSpec(name, base, axes, seeds, dict(compare), source)
    cases = spec.expand()
    keys = [c.key for c in cases]
    if len(set(keys)) != len(keys):
        raise _fail(where, "two cases describe the same scenario (repeated axis values?)")
    check_cases(cases, where)
    return spec


def check_cases(cases: list[SweepCase], where: str) -> None:
    """Every case's scenario checked against its walker (the first bad one named)."""
    from ballwalk_sim.scenario_check import check_scenario

    seen: set[str] = set()
    for case in cases:
        data = case.scenario.to_dict()
        data.pop("seed")
        text = json.dumps(data, sort_keys=True, default=repr)
        if text in seen:  # the same case under another seed
            check_seed(case, where)
            continue
        seen.add(text)
        label = ", ".join(f"{k}={v!r}" for k, v in case.coords.items())
        check_scenario(
            case.scenario,
            f"sweep spec {where} case {case.index}" + (f" ({label})" if label else ""),
        )


def check_seed(case: SweepCase, where: str) -> None:
    if case.scenario.seed < 0:
        raise _fail(where, f"seeds must be >= 0, got {case.scenario.seed}")


def _scenario(data: dict[str, Any], where: str) -> Scenario:
    data = dict(data)
    if "walker" not in data or not isinstance(data["walker"], str):
        raise BallwalkError(f'sweep spec {where}: needs walker = "NAME"')
    try:
        scenario = Scenario.from_dict(data)
    except BallwalkError as exc:
        raise BallwalkError(f"sweep spec {where}: {exc}") from None
    except TypeError as exc:
        raise BallwalkError(f"sweep spec {where}: {exc}") from None
    _check_scenario_types(scenario, where)
    return scenario


def _check_scenario_types(s: Scenario, where: str) -> None:
    def number(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

    if not isinstance(s.steps, int) or isinstance(s.steps, bool) or s.steps < 1:
        raise BallwalkError(f"sweep spec {where}: steps must be a positive integer")
    if not isinstance(s.seed, int) or isinstance(s.seed, bool):
        raise BallwalkError(f"sweep spec {where}: seed must be an integer")
    if not number(s.noise_sigma) or s.noise_sigma < 0:
        raise BallwalkError(f"sweep spec {where}: noise_sigma must be a number >= 0")
    for table in ("params", "nominal", "init_perturbation"):
        value = getattr(s, table)
        if not isinstance(value, dict) or not all(number(v) for v in value.values()):
            raise BallwalkError(f"sweep spec {where}: {table} must map names to numbers")
    for table in ("options", "controller_overrides"):
        if not isinstance(getattr(s, table), dict):
            raise BallwalkError(f"sweep spec {where}: {table} must be a table")
    if s.controller is not None and not isinstance(s.controller, str):
        raise BallwalkError(f"sweep spec {where}: controller must be a string")


def _axis(data: Any, where: str, max_cases: int = MAX_CASES) -> Axis:
    if not isinstance(data, dict):
        raise BallwalkError(f"sweep spec {where}: each [[axes]] entry must be a table")
    unknown = set(data) - _AXIS_KEYS
    if unknown:
        raise BallwalkError(
            f"sweep spec {where}: unknown key(s) {', '.join(sorted(unknown))} "
            f"(known: {', '.join(sorted(_AXIS_KEYS))})"
        )
    path = data.get("path")
    if not isinstance(path, str) or not path:
        raise BallwalkError(f'sweep spec {where}: needs path = "..." (e.g. "options.tset")')
    _check_path(path, where)
    if ("values" in data) == ("range" in data):
        raise BallwalkError(f"sweep spec {where}: give exactly one of 'values' or 'range'")
    if "values" in data:
        values = data["values"]
        if not isinstance(values, list) or not values:
            raise BallwalkError(f"sweep spec {where}: values must be a non-empty array")
    else:
        values = _range(data["range"], bool(data.get("log", False)), where, max_cases)
    relative = data.get("relative", False)
    if not isinstance(relative, bool):
        raise BallwalkError(f"sweep spec {where}: relative must be true or false")
    if relative and not path.startswith("params."):
        raise BallwalkError(f"sweep spec {where}: relative = true only applies to params.NAME")
    numeric_paths = ("steps", "noise_sigma", "push.", "params.", "nominal.", "init_perturbation.")
    if (relative or path.startswith(numeric_paths)) and not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values
    ):
        raise BallwalkError(f"sweep spec {where}: values of {path} must be finite numbers")
    if path in ("steps", "push.step") and not all(isinstance(v, int) for v in values):
        raise BallwalkError(f"sweep spec {where}: values of {path} must be integers")
    group = data.get("group", "")
    label = data.get("label", "")
    if not isinstance(group, str) or not isinstance(label, str):
        raise BallwalkError(f"sweep spec {where}: group and label must be strings")
    return Axis(path, tuple(values), relative, group, label)


def _check_path(path: str, where: str) -> None:
    if path in _SCALAR_PATHS:
        return
    head, sep, rest = path.partition(".")
    if head == "seed":
        raise BallwalkError(f"sweep spec {where}: sweep seeds with [sweep] seeds, not an axis")
    if head not in _PREFIXES or not sep or not rest:
        raise BallwalkError(
            f"sweep spec {where}: unknown path '{path}' (use steps, noise_sigma, controller, "
            "variant, push.impulse, push.step, params.NAME, nominal.NAME, options.NAME, "
            "init_perturbation.NAME, controller_overrides.KEY)"
        )
    if head == "push" and rest not in ("impulse", "step"):
        raise BallwalkError(f"sweep spec {where}: push has only 'impulse' and 'step'")


def _range(value: Any, log: bool, where: str, max_cases: int = MAX_CASES) -> list[float]:
    if isinstance(value, str):
        parts = value.split(":")
    elif isinstance(value, list):
        parts = value
    else:
        parts = []
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
        if n < 1 or float(parts[2]) != n or not (math.isfinite(start) and math.isfinite(stop)):
            raise ValueError
    except (TypeError, ValueError):
        raise BallwalkError(
            f'sweep spec {where}: range must be [start, stop, n] or "START:STOP:N" with n >= 1'
        ) from None
    if n > max_cases:
        raise BallwalkError(
            f"sweep spec {where}: range of {n} values, more than the limit of {max_cases} "
            "cases (raise it with --max-cases N)"
        )
    if log:
        if start <= 0 or stop <= 0:
            raise BallwalkError(f"sweep spec {where}: a log range needs positive ends")
        a, b = math.log(start), math.log(stop)
        return [start] if n == 1 else [math.exp(a + (b - a) * i / (n - 1)) for i in range(n)]
    return [start] if n == 1 else [start + (stop - start) * i / (n - 1) for i in range(n)]


def _check_groups(axes: list[Axis], where: str) -> None:
    groups: dict[str, list[Axis]] = {}
    for a in axes:
        if a.group:
            groups.setdefault(a.group, []).append(a)
    for name, members in groups.items():
        lengths = {len(a.values) for a in members}
        if len(lengths) > 1:
            raise _fail(
                where,
                f"zipped axes of group '{name}' have different lengths "
                f"({', '.join(str(len(a.values)) for a in members)})",
            )


def _seeds(value: Any, default: int, where: str, max_cases: int = MAX_CASES) -> list[int]:
    if value is None:
        return [default]
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise _fail(where, "seeds = N needs N >= 1")
        if value > max_cases:
            raise _fail(
                where, f"seeds = {value}, more than the limit of {max_cases} cases (--max-cases)"
            )
        return list(range(value))
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        if len(set(value)) != len(value):
            raise _fail(where, "seeds repeat")
        return list(value)
    raise _fail(where, "seeds must be a positive integer N or a non-empty array of integers")


def _blocks(axes: list[Axis]) -> list[list[Axis]]:
    """Axes grouped into zipped blocks (in order of first appearance); blocks are crossed."""
    blocks: list[list[Axis]] = []
    by_group: dict[str, list[Axis]] = {}
    for a in axes:
        if a.group and a.group in by_group:
            by_group[a.group].append(a)
            continue
        block = [a]
        blocks.append(block)
        if a.group:
            by_group[a.group] = block
    return blocks


def expand(spec: SweepSpec) -> list[SweepCase]:
    """Expand the spec into cases (row-major over blocks, seeds innermost)."""
    blocks = _blocks(spec.axes)
    choices = [range(len(b[0].values)) for b in blocks]
    nominal = _nominals(spec) if any(a.relative for a in spec.axes) else {}
    cases: list[SweepCase] = []
    for combo in itertools.product(*choices):
        coords: dict[str, Any] = {}
        data = spec.base.to_dict()
        for block, i in zip(blocks, combo):
            for axis in block:
                value = axis.values[i]
                coords[axis.name] = value
                if axis.relative:
                    value = nominal[axis.path] * (1.0 + float(value))
                _assign(data, axis.path, value)
        for seed in spec.seeds:
            d = dict(data)
            d["seed"] = seed
            scenario = Scenario.from_dict(d)
            cases.append(SweepCase(len(cases), scenario, dict(coords)))
    return cases


def _assign(data: dict[str, Any], path: str, value: Any) -> None:
    head, _, rest = path.partition(".")
    if not rest:
        data[head] = value
        return
    if head == "push":
        push = data.get("push")
        if push is None:
            if rest == "step":
                raise BallwalkError("sweep axis push.step needs [base] push = {impulse = ...}")
            raise BallwalkError("sweep axis push.impulse needs [base] push = {step = N, ...}")
        if not isinstance(push, dict):
            push = {"step": push.step, "impulse": push.impulse}
        push = dict(push)
        push[rest] = int(value) if rest == "step" else float(value)
        data["push"] = Push(push["step"], push["impulse"])
        return
    table = dict(data.get(head) or {})
    table[rest] = float(value) if head in ("params", "nominal", "init_perturbation") else value
    data[head] = table


def _nominals(spec: SweepSpec) -> dict[str, float]:
    """Nominal values (the walker's MJCF with the base scenario's variant and nominal values) of
    the relative axes' parameters."""
    from ballwalk_sim import walkers
    from ballwalk_sim.plant import load_plant

    module = walkers.get(spec.base.walker)
    model = spec.base.options.get("model", module.MODEL)
    plant = load_plant(
        model, module.PARAMETERS, variant=spec.base.variant, nominal=spec.base.nominal
    )
    return {a.path: plant.param(a.path.partition(".")[2]) for a in spec.axes if a.relative}
