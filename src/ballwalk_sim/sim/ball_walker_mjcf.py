"""Run-ready copies of the ball-walker MJCF per swing mode: hip motors, swing-leg joint
equalities and, for the kinematic swing, a massless non-colliding swing foot; for the contact
swing, the lump split into two halves at the hip (the collision model's structure).

The MJCF's physical parameters are never changed here; only what the controller needs is added,
and the contact copy redistributes the torso's own mass and inertia over two bodies.
"""

from __future__ import annotations

import mujoco

from ballwalk_sim.control.ball_walker import LEGS
from ballwalk_sim.plant import Plant, compile_spec

SWING_MODES = ("kinematic", "contact")
MASSLESS_MASS = 1e-5  # kg, kinematic swing foot
MASSLESS_INERTIA = 1e-7  # kg m^2
LUMP_HALF = "lump_half"  # contact copy: the body carrying the lump share beta
LUMP_HINGE = "lump_hinge"  # its hinge on the torso at the hip (the pin of constraint (22))
LOCK_LUMP = "lock_lump"  # single support: the lump half rigid with the torso


def split_lump(s: mujoco.MjSpec, beta: float) -> None:
    """Split the torso (lump m2, I2 at the hips) into the torso with (1 - beta) m2, (1 - beta) I2
    and a child body ``lump_half`` with beta m2, beta I2 (same CoM), on a hinge ``lump_hinge``
    at the hip.

    This is the collision model's structure (Zheng & Yamane, (17b)-(17c) with the spec's leg
    mass matrices): each leg carries a share of the lump that rotates with it, the shares joined
    at the hip by constraint (22). Equalities: ``lock_lump`` (hinge fixed: the halves are one
    rigid lump, as in single support) and ``lock_lump_a`` / ``lock_lump_b`` (the half rotates
    with hip a / b: lump_hinge = c + hip; c is set when a lock is switched on). All inactive;
    as stiff as the hip locks (solref = (2 timestep, 1)).
    """
    dt = float(s.option.timestep)
    torso = s.body("torso")
    half = torso.add_body(name=LUMP_HALF, pos=[0.0, 0.0, 0.0])
    half.mass = beta * torso.mass
    half.inertia = [beta * v for v in torso.inertia]
    half.ipos = list(torso.ipos)
    half.iquat = list(torso.iquat)
    half.explicitinertial = True
    torso.mass = (1.0 - beta) * torso.mass
    torso.inertia = [(1.0 - beta) * v for v in torso.inertia]
    half.add_joint(name=LUMP_HINGE, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0])
    for name, other in ((LOCK_LUMP, ""), *((f"{LOCK_LUMP}_{leg}", f"hip_{leg}") for leg in LEGS)):
        e = s.add_equality()
        e.name = name
        e.type = mujoco.mjtEq.mjEQ_JOINT
        e.name1 = LUMP_HINGE
        e.name2 = other
        e.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]
        e.active = False
        e.solref = [2.0 * dt, 1.0]


def prepare_spec(
    spec: mujoco.MjSpec, swing_mode: str, massless_leg: int | None, lump_share: float = 0.5
) -> mujoco.MjSpec:
    """A copy of the plant spec made ready for a run (the MJCF's parameters are untouched).

    Adds what the controller needs if the MJCF lacks it (hip motors for the swing servo;
    for the kinematic mode, joint equalities ``swing_leg_*`` / ``swing_ankle_*`` that drive the
    swing leg's slide and ankle, the hip being driven by ``lock_hip_*``); makes the hip locks
    as stiff as the contacts (solref = (2 timestep, 1)); in the kinematic copy for stance leg
    ``1 - massless_leg`` the swing foot gets a negligible mass and its sole no collision; the
    contact copy gets the lump split (``split_lump``, share ``lump_share`` = the collision
    model's beta).
    """
    s = spec.copy()
    dt = float(s.option.timestep)
    names = {a.name for a in s.actuators}
    for leg in LEGS:
        if f"hip_{leg}_motor" not in names:
            s.add_actuator(
                name=f"hip_{leg}_motor", target=f"hip_{leg}", trntype=mujoco.mjtTrn.mjTRN_JOINT
            )
        s.equality(f"lock_hip_{leg}").solref = [2.0 * dt, 1.0]
    if swing_mode == "kinematic":
        eq_names = {e.name for e in s.equalities}
        for leg in LEGS:
            for joint in ("leg", "ankle"):
                name = f"swing_{joint}_{leg}"
                if name in eq_names:
                    continue
                e = s.add_equality()
                e.name = name
                e.type = mujoco.mjtEq.mjEQ_JOINT
                e.name1 = f"{joint}_{leg}"
                e.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]
                e.active = False
                e.solref = [2.0 * dt, 1.0]
        if massless_leg is not None:
            foot = s.body(f"foot_{LEGS[massless_leg]}")
            foot.mass = MASSLESS_MASS
            foot.inertia = [MASSLESS_INERTIA] * 3
            foot.explicitinertial = True
            sole = s.geom(f"sole_{LEGS[massless_leg]}")
            sole.contype = 0
            sole.conaffinity = 0
    if swing_mode == "contact":
        split_lump(s, lump_share)
    return s


def build_models(plant: Plant, swing_mode: str, lump_share: float = 0.5) -> list[mujoco.MjModel]:
    """Compiled models indexed by stance leg (0 = a, 1 = b); one shared model in contact mode
    (lump split with share ``lump_share``, the collision model's beta)."""
    if swing_mode == "kinematic":
        return [
            compile_spec(prepare_spec(plant.spec, swing_mode, 1 - st), plant.source)
            for st in (0, 1)
        ]
    model = compile_spec(prepare_spec(plant.spec, swing_mode, None, lump_share), plant.source)
    return [model, model]
