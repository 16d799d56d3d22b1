"""Ball-walker parameters, read from the compiled MJCF (the single source of truth).

``PARAMETERS`` is the plant table (``plant.Parameter``): each entry reads its value back from a
compiled ``MjModel`` and writes an override into an ``MjSpec``. ``BallWalkerParams.from_model``
collects what the paper's model needs (SI units: m, kg, kg m^2, m/s^2).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import mujoco
import numpy as np

from ballwalk_sim import plant
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Parameter, parameter

MODEL = "ball_walker.xml"
FEET = ("foot_a", "foot_b")
SOLES = ("sole_a", "sole_b")
CONTACT_GEOMS = ("floor", "cylinder_geom", "sole_a", "sole_b")
SOLE_GEOMS = ("sole_a", "sole_b")


@dataclass(frozen=True)
class BallWalkerParams:
    """Physical parameters of the paper's model (Section VI-A).

    r0: cylinder radius (m); m0, I0: cylinder mass (kg) and inertia (kg m^2);
    m1, I1: one foot's mass and inertia about the ankle; l_heel, l_toe: sole extent behind and
    ahead of the ankle (m); m2, I2: lump mass and its inertia; L0: ankle-to-lump distance at
    leg slide 0 (m); g: gravity (m/s^2).
    """

    r0: float
    m0: float
    I0: float
    m1: float
    I1: float
    l_heel: float
    l_toe: float
    m2: float
    I2: float
    L0: float
    g: float
    # the swing leg in the single-support model (``with_swing_mass``; 0: the paper's massless
    # swing leg): its mass (kg), its inertia about its own CoM (kg m^2) and its CoM's distance
    # below the hip (m), the leg held rigid with the lump along the stance leg
    m_swing: float = 0.0
    I_swing: float = 0.0
    d_swing: float = 0.0

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> BallWalkerParams:
        """Read every parameter from the compiled model through ``PARAMETERS``."""
        values = {name: PARAMETERS[name].read(model) for name in _FIELDS_FROM_TABLE}
        values["g"] = float(np.linalg.norm(model.opt.gravity))
        return cls(**values)

    def key(self) -> tuple[float, ...]:
        """Hashable tuple of the values (for caches); the swing-leg fields only where the swing
        leg has mass, so the paper's model keeps its keys (and its cached plans)."""
        values = asdict(self)
        if not self.m_swing:
            for name in SWING_FIELDS:
                values.pop(name)
        return tuple(float(v) for v in values.values())

    @property
    def m_carried(self) -> float:
        """Mass the stance leg carries above the ankle (kg): the lump and the swing leg."""
        return self.m2 + self.m_swing if self.m_swing else self.m2

    @property
    def theta1_limits(self) -> tuple[float, float]:
        """Contact point on the sole, eq. (31): theta1 in [-l_h/r0, l_t/r0] (rad)."""
        return -self.l_heel / self.r0, self.l_toe / self.r0


_FIELDS_FROM_TABLE = ("r0", "m0", "I0", "m1", "I1", "l_heel", "l_toe", "m2", "I2", "L0")
SWING_FIELDS = ("m_swing", "I_swing", "d_swing")
# the swing leg's mass in the controller's single-support model: "none" (the paper's massless
# swing leg) | "lumped" (the swing leg rigid with the lump, hanging along the stance leg)
SWING_MASS_MODELS = ("none", "lumped")


def swing_leg_inertia(model: mujoco.MjModel) -> tuple[float, float, float]:
    """The swing leg as the compiled model has it, at qpos0 (leg along the torso's axis, slide
    and ankle at 0): the mass of the bodies below the hip (kg), their inertia about their joint
    CoM and the y axis (kg m^2) and that CoM's distance below the hip (m).

    Read through MuJoCo: subtree mass, subtree CoM (``mj_comPos``) and the hip's diagonal of the
    joint-space mass matrix (``mj_fullM``: I_cm + m |r|^2 about the hip axis, less armature).
    Both legs must agree (one model serves either stance); a CoM off the leg axis is an error."""
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    legs = []
    for foot in FEET:
        body = model.body(foot).id
        hip = model.joint("hip_" + foot.split("_")[1])
        mass = float(model.body_subtreemass[body])
        r = d.subtree_com[body] - d.xanchor[hip.id]
        if abs(r[0]) > 1e-9 * max(1.0, abs(r[2])):
            raise BallwalkError(f"swing leg {foot}: CoM {r[0]:.3g} m off the leg axis")
        dof = int(model.jnt_dofadr[hip.id])
        inertia = float(M[dof, dof] - model.dof_armature[dof]) - mass * float(r[0] ** 2 + r[2] ** 2)
        legs.append((mass, inertia, float(-r[2])))
    if not np.allclose(legs[0], legs[1], rtol=1e-12, atol=1e-12):
        raise BallwalkError(f"the two legs differ ({legs[0]} vs {legs[1]}): no single swing leg")
    return legs[0]


def with_swing_mass(
    p: BallWalkerParams, model: mujoco.MjModel, swing_mass: str
) -> BallWalkerParams:
    """``p`` with the swing leg of ``model`` in its single-support model (``SWING_MASS_MODELS``):
    "none" returns ``p`` unchanged (the paper); "lumped" sets m_swing, I_swing, d_swing from
    ``swing_leg_inertia`` (the collision model keeps its own swing foot m1, I1)."""
    if swing_mass == "none":
        return p
    if swing_mass != "lumped":
        raise BallwalkError(
            f"swing mass model must be one of {', '.join(SWING_MASS_MODELS)}, got '{swing_mass}'"
        )
    m, inertia, dist = swing_leg_inertia(model)
    return replace(p, m_swing=m, I_swing=inertia, d_swing=dist)


# --- readers / writers for the geometry ------------------------------------------------------


def _radius() -> tuple[plant.Reader, plant.Writer]:
    def read(m: mujoco.MjModel) -> float:
        return float(m.geom("cylinder_geom").size[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, "r0")
        old = float(s.geom("cylinder_geom").size[0])
        g = s.geom("cylinder_geom")
        size = np.array(g.size, dtype=float)
        size[0] = v
        g.size = size
        cyl = s.body("cylinder")
        pos = np.array(cyl.pos, dtype=float)
        pos[2] = v
        cyl.pos = pos
        torso = s.body("torso")
        tpos = np.array(torso.pos, dtype=float)
        tpos[2] += 2.0 * (v - old)
        torso.pos = tpos

    return read, write


def _leg_length() -> tuple[plant.Reader, plant.Writer]:
    """L0: distance from the ankle (foot body origin) to the hip (torso origin) at slide 0."""

    def read(m: mujoco.MjModel) -> float:
        return float(-m.body("foot_a").pos[2])

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, "L0")
        old = float(-s.body("foot_a").pos[2])
        for foot, hip in (("foot_a", "hip_a"), ("foot_b", "hip_b")):
            b = s.body(foot)
            b.pos = np.array([0.0, 0.0, -v])
            s.joint(hip).pos = np.array([0.0, 0.0, v])
        torso = s.body("torso")
        tpos = np.array(torso.pos, dtype=float)
        tpos[2] += v - old
        torso.pos = tpos

    return read, write


def _sole(which: str) -> tuple[plant.Reader, plant.Writer]:
    """Sole extent behind (heel) or ahead of (toe) the ankle, from the box's size and pos."""

    def read(m: mujoco.MjModel) -> float:
        g = m.geom("sole_a")
        half, centre = float(g.size[0]), float(g.pos[0])
        return half - centre if which == "heel" else half + centre

    def write(s: mujoco.MjSpec, v: float) -> None:
        _positive(v, "l_" + which)
        for name in SOLES:
            g = s.geom(name)
            half, centre = float(g.size[0]), float(g.pos[0])
            heel, toe = half - centre, half + centre
            if which == "heel":
                heel = v
            else:
                toe = v
            size = np.array(g.size, dtype=float)
            size[0] = 0.5 * (heel + toe)
            g.size = size
            pos = np.array(g.pos, dtype=float)
            pos[0] = 0.5 * (toe - heel)
            g.pos = pos

    return read, write


def _both_feet(rw_factory) -> tuple[plant.Reader, plant.Writer]:
    read_a, write_a = rw_factory("foot_a")
    _, write_b = rw_factory("foot_b")

    def write(s: mujoco.MjSpec, v: float) -> None:
        write_a(s, v)
        write_b(s, v)

    return read_a, write


def _positive(v: float, what: str) -> None:
    if not v > 0:
        raise BallwalkError(f"{what} must be positive, got {v}")


PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        parameter("r0", "m", "cylinder radius", _radius()),
        parameter("m0", "kg", "cylinder mass", plant.body_mass("cylinder", "cylinder")),
        parameter(
            "I0", "kg m^2", "cylinder inertia about its axis", plant.body_inertia_y("cylinder")
        ),
        parameter(
            "m1",
            "kg",
            "mass of each foot (CoM at the ankle)",
            _both_feet(lambda b: plant.body_mass(b, b)),
        ),
        parameter(
            "I1", "kg m^2", "inertia of each foot about the ankle", _both_feet(plant.body_inertia_y)
        ),
        parameter("m2", "kg", "lump mass (torso at the hips)", plant.body_mass("torso", "torso")),
        parameter("I2", "kg m^2", "lump-mass inertia", plant.body_inertia_y("torso")),
        parameter("L0", "m", "ankle to lump mass at leg slide 0", _leg_length()),
        parameter("l_heel", "m", "sole length behind the ankle", _sole("heel")),
        parameter("l_toe", "m", "sole length ahead of the ankle", _sole("toe")),
        parameter("timestep", "s", "MuJoCo physics timestep", plant.timestep()),
        parameter(
            "friction",
            "-",
            "sliding friction of floor, cylinder and soles",
            plant.geom_friction(CONTACT_GEOMS),
        ),
        parameter("gravity", "m/s^2", "magnitude of gravity", plant.gravity()),
        parameter(
            "sole_dampratio",
            "-",
            "contact damping ratio (solref[1]) of both soles; MuJoCo averages it with the "
            "cylinder's in the sole-cylinder contact",
            plant.geom_solref_dampratio(SOLE_GEOMS),
        ),
    )
}


def load_params(overrides: dict[str, float] | None = None, model: str = MODEL) -> BallWalkerParams:
    """Compile the MJCF (with plant overrides) and read the parameters back."""
    return BallWalkerParams.from_model(plant.load_plant(model, PARAMETERS, overrides).model)


def nominal_params() -> BallWalkerParams:
    """Parameters of the unmodified bundled model."""
    return load_params(None)
