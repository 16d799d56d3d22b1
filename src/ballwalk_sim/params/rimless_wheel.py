"""Named parameters of models/rimless_wheel_torso.xml, loading the plant, and the theory's
parameters read from a compiled model (the MJCF is the only source of physical parameters).

Parameters (``--param NAME=VALUE``, SI units), all read back from the compiled MJCF:
hub_mass (kg), leg_length (m, hub to ground with a vertical spoke), torso_inertia (kg m^2,
about the hub joint), wheel_inertia (kg m^2), foot_radius (m), slope (rad, downhill to +x),
gravity (m/s^2), timestep (s), friction (-), contact_timeconst (s, solref[0]),
contact_dampratio (-, solref[1]).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ballwalk_sim import plant as P
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Parameter, Plant, load_plant, parameter
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.rimless_wheel import WheelParams

MODEL = "rimless_wheel_torso.xml"
N_SPOKES = 8
FEET = tuple(f"foot{k}" for k in range(N_SPOKES))
CONTACT_GEOMS = (*FEET, "floor")


def _n_spokes(m: mujoco.MjModel) -> int:
    return sum(1 for i in range(m.ngeom) if m.geom(i).name.startswith("foot"))


def _leg_length() -> tuple[P.Reader, P.Writer]:
    """Hub to ground with a vertical spoke: |foot centre| + foot radius (m)."""

    def read(m: mujoco.MjModel) -> float:
        g = m.geom("foot0")
        return float(np.linalg.norm(g.pos) + g.size[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        P._positive(v, "leg_length")
        r = float(s.geom("foot0").size[0])
        if v <= 2 * r:
            raise BallwalkError(f"leg_length {v} must exceed twice the foot radius {r}")
        _place_feet(s, v, r)

    return read, write


def _foot_radius() -> tuple[P.Reader, P.Writer]:
    """Radius of the sphere feet (m); the leg length is kept."""

    def read(m: mujoco.MjModel) -> float:
        return float(m.geom("foot0").size[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        P._positive(v, "foot_radius")
        g = s.geom("foot0")
        l = float(np.linalg.norm(g.pos) + g.size[0])
        if v >= l / 2:
            raise BallwalkError(f"foot_radius {v} too large for leg length {l}")
        _place_feet(s, l, v)

    return read, write


def _place_feet(s: mujoco.MjSpec, l: float, r: float) -> None:
    k = 0
    while True:
        try:
            foot = s.geom(f"foot{k}")
        except Exception:
            foot = None
        if foot is None:
            break
        pos = np.array(foot.pos, dtype=float)
        unit = pos / np.linalg.norm(pos)
        d = l - r
        foot.pos = unit * d
        size = np.array(foot.size, dtype=float)
        size[0] = r
        foot.size = size
        spoke = s.geom(f"spoke{k}")
        spoke.fromto = np.concatenate([np.zeros(3), unit * d])
        k += 1


PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        parameter("hub_mass", "kg", "point mass at the hub (M)", P.body_mass("hub", "hub")),
        parameter("leg_length", "m", "hub to ground with a vertical spoke (l)", _leg_length()),
        parameter(
            "torso_inertia",
            "kg m^2",
            "torso inertia about the hub joint (I)",
            P.body_inertia_y("torso"),
        ),
        parameter(
            "wheel_inertia", "kg m^2", "wheel inertia about the hub (J)", P.body_inertia_y("hub")
        ),
        parameter("foot_radius", "m", "sphere foot radius (r)", _foot_radius()),
        parameter("slope", "rad", "ground incline, downhill towards +x", P.slope()),
        parameter("gravity", "m/s^2", "magnitude of gravity (g)", P.gravity()),
        parameter("timestep", "s", "physics timestep", P.timestep()),
        parameter("friction", "-", "foot/floor sliding friction", P.geom_friction(CONTACT_GEOMS)),
        parameter(
            "contact_timeconst",
            "s",
            "contact solref time constant",
            P.geom_solref_timeconst(CONTACT_GEOMS),
        ),
        parameter(
            "contact_dampratio",
            "-",
            "contact solref damping ratio",
            P.geom_solref_dampratio(CONTACT_GEOMS),
        ),
    )
}


def load(
    overrides: dict[str, float] | None = None, model: str | None = None, passive: bool = False
) -> Plant:
    """Load the (possibly perturbed) plant; ``passive`` welds the torso to the wheel."""
    plant = load_plant(model or MODEL, PARAMETERS, overrides)
    if passive:
        spec = plant.spec
        for act in list(spec.actuators):
            spec.delete(act)
        spec.delete(spec.joint("torso"))
        plant.model = P.compile_spec(spec, plant.source)
    return plant


def make_plant(scenario: Scenario) -> Plant:
    """The plant a scenario runs on (plant-only overrides applied)."""
    opts = AsanoOptions.of(scenario)
    return load(scenario.params, opts.model, opts.passive)


def wheel_params(plant_or_model: Plant | mujoco.MjModel) -> WheelParams:
    """The theory's parameters read from a compiled model (the MJCF is the only source).

    M is the total mass carried at the hub (hub + torso); the torso inertia is read from
    the torso body (also in a passive plant where it is welded to the hub).
    """
    m = plant_or_model.model if isinstance(plant_or_model, Plant) else plant_or_model
    hub, torso = m.body("hub"), m.body("torso")
    M = float(hub.subtreemass[0])
    g = float(np.linalg.norm(m.opt.gravity))
    return WheelParams(
        M=M,
        l=PARAMETERS["leg_length"].read(m),
        I=float(torso.inertia[1]),
        g=g,
        n_spokes=_n_spokes(m),
        foot_radius=PARAMETERS["foot_radius"].read(m),
        wheel_inertia=float(hub.inertia[1]),
        slope=PARAMETERS["slope"].read(m),
    )
