"""The plant: load an MJCF, apply named parameter overrides, compile, read parameters back.

The MJCF is the single source of physical parameters. A walker declares a table of named
``Parameter`` objects; each knows how to write its value into an ``MjSpec`` (before compiling)
and how to read it back from the compiled ``MjModel``. Theory code reads the compiled model
through the same table, so a model-error scenario (a perturbed plant) never touches the
controller's nominal copy, which is compiled from the unperturbed file.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.resources import model_path
from ballwalk_sim.variants import PAPER, load_variant

Reader = Callable[[mujoco.MjModel], float]
Writer = Callable[[mujoco.MjSpec, float], None]


@dataclass(frozen=True)
class Parameter:
    """A named physical or numerical parameter of a plant (SI units, see ``unit``)."""

    name: str
    unit: str
    doc: str
    read: Reader
    write: Writer


@dataclass
class Plant:
    """A compiled plant: the MjModel plus the parameter table that describes it."""

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    source: Path
    parameters: Mapping[str, Parameter]
    overrides: dict[str, float] = field(default_factory=dict)  # plant-only (--param)
    variant: str = PAPER  # named variant the nominal values come from (variants.py)

    def param(self, name: str) -> float:
        """Read a named parameter back from the compiled model."""
        return read_param(self.model, self.parameters, name)

    def params(self) -> dict[str, float]:
        """All named parameters, read from the compiled model."""
        return {name: p.read(self.model) for name, p in self.parameters.items()}


def read_param(model: mujoco.MjModel, parameters: Mapping[str, Parameter], name: str) -> float:
    """Read one named parameter from a compiled model."""
    if name not in parameters:
        raise BallwalkError(unknown_parameter_message(name, parameters))
    return float(parameters[name].read(model))


def unknown_parameter_message(name: str, parameters: Mapping[str, Parameter]) -> str:
    return f"unknown parameter '{name}' (known: {', '.join(sorted(parameters))})"


def load_spec(model: str | Path) -> tuple[mujoco.MjSpec, Path]:
    """Parse an MJCF (bundled name or path) into an editable spec."""
    path = model_path(model)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line XML message
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BallwalkError(f"cannot load model {path}: {first}") from None
    return spec, path


def compile_spec(spec: mujoco.MjSpec, source: Path | str = "<spec>") -> mujoco.MjModel:
    """Compile a spec, turning MuJoCo's compile errors into one-line user errors.

    MuJoCo's automatic reset on a NaN/inf state is disabled, so a diverging run keeps its
    clock and state and the run loops record status ``diverged`` at the time it happened
    (with the reset, the state and time silently restart from the initial pose)."""
    try:
        model = spec.compile()
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BallwalkError(f"cannot compile model {source}: {first}") from None
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return model


def load_plant(
    model: str | Path,
    parameters: Mapping[str, Parameter],
    overrides: Mapping[str, float] | None = None,
    variant: str = PAPER,
    nominal: Mapping[str, float] | None = None,
) -> Plant:
    """Load an MJCF, apply the named ``variant``'s values, then ``nominal`` (name -> value, SI
    units: changes of the nominal model on top of the variant), then ``overrides`` (name ->
    value, SI units), and compile it."""
    spec, path = load_spec(model)
    v = load_variant(variant)
    if v.model is not None and v.model != path.name:
        raise BallwalkError(f"variant '{variant}' modifies {v.model}, not {path.name}")
    overrides = dict(overrides or {})
    for values in (v.params, dict(nominal or {}), overrides):
        for name, value in values.items():
            if name not in parameters:
                raise BallwalkError(unknown_parameter_message(name, parameters))
            if not math.isfinite(float(value)):
                raise BallwalkError(f"parameter '{name}' must be a finite number, got {value}")
            parameters[name].write(spec, float(value))
    compiled = compile_spec(spec, path)
    return Plant(
        compiled, spec, path, parameters, {k: float(x) for k, x in overrides.items()}, variant
    )


def parse_param_overrides(items: list[str] | None) -> dict[str, float]:
    """Parse CLI ``NAME=VALUE`` strings into a dict (values as floats)."""
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise BallwalkError(f"--param expects NAME=VALUE, got '{item}'")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise BallwalkError(f"--param {name.strip()}: '{value}' is not a number") from None
    return out


# --- reusable readers/writers ------------------------------------------------------------


def body_mass(body: str, doc: str) -> tuple[Reader, Writer]:
    """Mass of a named body (kg)."""

    def read(m: mujoco.MjModel) -> float:
        return float(m.body(body).mass[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, body + " mass")
        b = s.body(body)
        b.mass = v
        b.explicitinertial = True

    return read, write


def body_inertia_y(body: str) -> tuple[Reader, Writer]:
    """Moment of inertia of a named body about its own y axis through its CoM (kg m^2).

    The walkers are planar (x-z plane), so only I_yy enters the dynamics; the other two
    principal moments are kept as they are in the file.
    """

    def read(m: mujoco.MjModel) -> float:
        return float(m.body(body).inertia[1])

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, body + " inertia")
        b = s.body(body)
        inertia = np.array(b.inertia, dtype=float)
        inertia[1] = v
        b.inertia = inertia
        b.explicitinertial = True

    return read, write


TIMESTEP_RANGE = (1e-6, 0.05)  # s: finer never ends a run, coarser is not a contact simulation


def timestep() -> tuple[Reader, Writer]:
    def read(m: mujoco.MjModel) -> float:
        return float(m.opt.timestep)

    def write(s: mujoco.MjSpec, v: float) -> None:
        if not TIMESTEP_RANGE[0] <= v <= TIMESTEP_RANGE[1]:
            lo, hi = TIMESTEP_RANGE
            raise BallwalkError(f"timestep must be in [{lo:g}, {hi:g}] s, got {v}")
        s.option.timestep = v

    return read, write


def slope() -> tuple[Reader, Writer]:
    """Ground incline (rad), positive downhill towards +x: gravity is tilted, floor stays flat."""

    def read(m: mujoco.MjModel) -> float:
        gx, _, gz = m.opt.gravity
        return float(math.atan2(gx, -gz))

    def write(s: mujoco.MjSpec, v: float) -> None:
        g = float(np.linalg.norm(s.option.gravity))
        s.option.gravity = [g * math.sin(v), 0.0, -g * math.cos(v)]

    return read, write


def gravity() -> tuple[Reader, Writer]:
    """Magnitude of gravity (m/s^2); the direction (slope) is kept."""

    def read(m: mujoco.MjModel) -> float:
        return float(np.linalg.norm(m.opt.gravity))

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, "gravity")
        g = np.array(s.option.gravity, dtype=float)
        s.option.gravity = g / np.linalg.norm(g) * v

    return read, write


def geom_friction(geoms: tuple[str, ...]) -> tuple[Reader, Writer]:
    """Sliding friction coefficient of the named geoms (MuJoCo takes the max of a pair)."""

    def read(m: mujoco.MjModel) -> float:
        return float(m.geom(geoms[0]).friction[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, "friction")
        for name in geoms:
            g = s.geom(name)
            f = np.array(g.friction, dtype=float)
            f[0] = v
            g.friction = f

    return read, write


def _geom_solref_entry(geoms: tuple[str, ...], index: int, what: str) -> tuple[Reader, Writer]:
    """solref[index] of the named geoms (the other entry kept)."""

    def read(m: mujoco.MjModel) -> float:
        return float(m.geom(geoms[0]).solref[index])

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, what)
        for name in geoms:
            g = s.geom(name)
            ref = np.array(g.solref, dtype=float)
            ref[index] = v
            g.solref = ref

    return read, write


def geom_solref_timeconst(geoms: tuple[str, ...]) -> tuple[Reader, Writer]:
    """Contact time constant (s) of the named geoms' solref (dampratio kept)."""
    return _geom_solref_entry(geoms, 0, "solref time constant")


def geom_solref_dampratio(geoms: tuple[str, ...]) -> tuple[Reader, Writer]:
    """Contact damping ratio (-) of the named geoms' solref (time constant kept)."""
    return _geom_solref_entry(geoms, 1, "solref damping ratio")


def parameter(name: str, unit: str, doc: str, rw: tuple[Reader, Writer]) -> Parameter:
    """Build a Parameter from a (reader, writer) pair."""
    return Parameter(name, unit, doc, rw[0], rw[1])


def _positive(value: float, what: str) -> None:
    if not value > 0:
        raise BallwalkError(f"{what} must be positive, got {value}")
