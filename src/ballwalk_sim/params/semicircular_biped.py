"""Named parameters of models/semicircular_biped.xml, loading the plant, and the theory's
parameters read from a compiled model (the MJCF is the only source of physical parameters).

Geometry lives in the MJCF only: b is the legs' centre-of-mass depth below the hip (inertial
pos), the foot sphere of radius r sits at l - r below the hip, so l = r - foot z and a = l - b.
Writers keep the other geometric parameters fixed (e.g. writing ``a`` lengthens the leg).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import (
    Parameter,
    Plant,
    geom_friction,
    geom_solref_timeconst,
    load_plant,
    parameter,
    slope,
    timestep,
)
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.semicircular_biped import BipedParams

MODEL = "semicircular_biped.xml"

LEGS = ("leg1", "leg2")
FEET = ("foot1", "foot2")
RODS = ("leg1_rod", "leg2_rod")


def _geometry_model(m: mujoco.MjModel) -> tuple[float, float, float]:
    """(a, b, r) in m from a compiled model."""
    b = -float(m.body(LEGS[0]).ipos[2])
    r = float(m.geom(FEET[0]).size[0])
    l = r - float(m.geom(FEET[0]).pos[2])
    return l - b, b, r


def _geometry_spec(s: mujoco.MjSpec) -> tuple[float, float, float]:
    b = -float(s.body(LEGS[0]).ipos[2])
    r = float(s.geom(FEET[0]).size[0])
    l = r - float(s.geom(FEET[0]).pos[2])
    return l - b, b, r


def _set_geometry(s: mujoco.MjSpec, a: float, b: float, r: float) -> None:
    if not (a > 0 and b > 0):
        raise BallwalkError(f"biped: a and b must be positive, got a={a:g}, b={b:g}")
    l = a + b
    if not 0 <= r < l:
        raise BallwalkError(f"biped: foot_radius {r:g} m must lie in [0, l) with l = {l:g} m")
    for leg, foot, rod in zip(LEGS, FEET, RODS):
        body = s.body(leg)
        body.ipos = [0.0, 0.0, -b]
        foot_geom = s.geom(foot)
        foot_geom.pos = [0.0, 0.0, -(l - r)]
        size = np.array(foot_geom.size, dtype=float)
        size[0] = max(r, 1e-6)  # a sphere needs a positive radius; r = 0 means 1 micron
        foot_geom.size = size
        s.geom(rod).fromto = [0.0, 0.0, 0.0, 0.0, 0.0, -(l - r)]


def _geom_rw(which: int):
    def read(m: mujoco.MjModel) -> float:
        return _geometry_model(m)[which]

    def write(s: mujoco.MjSpec, v: float) -> None:
        geo = list(_geometry_spec(s))
        geo[which] = v
        _set_geometry(s, *geo)

    return read, write


def _legs_mass():
    def read(m: mujoco.MjModel) -> float:
        return float(m.body(LEGS[0]).mass[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        if not v > 0:
            raise BallwalkError(f"leg_mass must be positive, got {v}")
        for leg in LEGS:
            s.body(leg).mass = v

    return read, write


def _hip_mass():
    def read(m: mujoco.MjModel) -> float:
        return float(m.body("hip").mass[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        if not v > 0:
            raise BallwalkError(f"hip_mass must be positive, got {v}")
        s.body("hip").mass = v

    return read, write


def _legs_inertia():
    def read(m: mujoco.MjModel) -> float:
        return float(m.body(LEGS[0]).inertia[1])

    def write(s: mujoco.MjSpec, v: float) -> None:
        if not v > 0:
            raise BallwalkError(f"leg_inertia must be positive (MuJoCo), got {v}")
        for leg in LEGS:
            s.body(leg).inertia = [v, v, v]

    return read, write


def _alpha():
    def read(m: mujoco.MjModel) -> float:
        return float(m.numeric("alpha").data[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        s.numeric("alpha").data = [v]

    return read, write


PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        parameter("leg_mass", "kg", "point mass m of each leg", _legs_mass()),
        parameter("hip_mass", "kg", "hip point mass mH", _hip_mass()),
        parameter("a", "m", "leg centre of mass above the foot end (l = a + b)", _geom_rw(0)),
        parameter("b", "m", "leg centre of mass below the hip", _geom_rw(1)),
        parameter(
            "foot_radius", "m", "foot arc radius r (centre at l - r from the hip)", _geom_rw(2)
        ),
        parameter("alpha", "rad", "impact posture theta1 = -theta2 = alpha", _alpha()),
        parameter("slope", "rad", "ground incline, downhill towards +x (gravity tilt)", slope()),
        parameter(
            "leg_inertia",
            "kg m^2",
            "each leg's inertia about its own centre of mass",
            _legs_inertia(),
        ),
        parameter("friction", "-", "foot/floor sliding friction", geom_friction(("floor", *FEET))),
        parameter("timestep", "s", "physics timestep", timestep()),
        parameter(
            "solref_timeconst",
            "s",
            "contact time constant of feet and floor",
            geom_solref_timeconst(("floor", *FEET)),
        ),
    )
}


def params_from_model(m: mujoco.MjModel) -> BipedParams:
    """The theory's parameters read from a compiled model (the MJCF is the only source)."""
    a, b, r = _geometry_model(m)
    if r <= 1e-6:
        r = 0.0
    g = float(np.linalg.norm(m.opt.gravity))
    return BipedParams(
        m=float(m.body(LEGS[0]).mass[0]),
        mH=float(m.body("hip").mass[0]),
        a=a,
        b=b,
        r=r,
        alpha=float(m.numeric("alpha").data[0]),
        g=g,
        slope=PARAMETERS["slope"].read(m),
        J=float(m.body(LEGS[0]).inertia[1]),
    )


def load(overrides: dict[str, float] | None = None, model: str | None = None) -> Plant:
    """Load the (possibly perturbed) plant and check the impact posture is reachable."""
    plant = load_plant(model or MODEL, PARAMETERS, overrides)
    params_from_model(plant.model).check()
    return plant


def make_plant(scenario: Scenario) -> Plant:
    """The plant a scenario runs on (plant-only overrides applied)."""
    return load(scenario.params, AsanoOptions.of(scenario).model)
