"""Run-ready copies of the ball-walker MJCF per swing mode: hip motors, swing-leg joint
equalities and, for the kinematic swing, a massless non-colliding swing foot.

The MJCF's physical parameters are never touched here; only what the controller needs is added.
"""

from __future__ import annotations

import mujoco

from ballwalk_sim.control.ball_walker import LEGS
from ballwalk_sim.plant import Plant, compile_spec

SWING_MODES = ("kinematic", "contact")
MASSLESS_MASS = 1e-5  # kg, kinematic swing foot
MASSLESS_INERTIA = 1e-7  # kg m^2


def prepare_spec(spec: mujoco.MjSpec, swing_mode: str, massless_leg: int | None) -> mujoco.MjSpec:
    """A copy of the plant spec made ready for a run (the MJCF's parameters are untouched).

    Adds what the controller needs if the MJCF lacks it (hip motors for the swing servo;
    for the kinematic mode, joint equalities ``swing_leg_*`` / ``swing_ankle_*`` that drive the
    swing leg's slide and ankle, the hip being driven by ``lock_hip_*``); makes the hip locks
    as stiff as the contacts (solref = (2 timestep, 1)); in the kinematic copy for stance leg
    ``1 - massless_leg`` the swing foot gets a negligible mass and its sole no collision.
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
    return s


def build_models(plant: Plant, swing_mode: str) -> list[mujoco.MjModel]:
    """Compiled models indexed by stance leg (0 = a, 1 = b); one shared model in contact mode."""
    if swing_mode == "kinematic":
        return [
            compile_spec(prepare_spec(plant.spec, swing_mode, 1 - st), plant.source)
            for st in (0, 1)
        ]
    model = compile_spec(prepare_spec(plant.spec, swing_mode, None), plant.source)
    return [model, model]
