"""One real MuJoCo impact of the contact swing against the collision model on the measured
pre-impact state (issue: ball walker with real MuJoCo impacts, "the measured impact impulse
within a stated tolerance of the collision model applied to the measured pre-impact state").

The nominal impact: the paper's walker on the bounded realizable plan at 0.02 rad/s (which the
contact swing walks), touchdown of step 0 (``analysis.ball_walker_impact.IMPACT_SCENARIO``).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_ball_walker_variant_contact import IMPULSE_TOL

from ballwalk_sim.analysis.ball_walker_impact import impact_experiment
from ballwalk_sim.sim.ball_walker_contact import TOUCH_DEPTH
from ballwalk_sim.sim.ball_walker_mjcf import LUMP_HALF, build_models
from ballwalk_sim.sim.ball_walker_setup import plant_for
from ballwalk_sim.sim.scenario import Scenario

X_PLUS_BOUND = 0.05  # max |rate| difference of x+ (rad/s, m/s) at the impact window's end
RIGID_LUMP_TOL = 0.03  # relative F1, and F0; |F2| within 0.01 N s


@pytest.fixture(scope="module")
def nominal():
    return impact_experiment()


@pytest.mark.slow
def test_mujoco_impact_is_the_collision_model_with_the_lump_as_rigid(nominal):
    """MuJoCo's impulses (F0, F2 net of the weight-carrying forces of a twin window) are the
    collision map with the lump's pre-impact angular momentum as a rigid lump has it; the
    post-impact state is within X_PLUS_BOUND of both collision maps. Measured: F1 1.4 %, F0
    1.6 % off the rigid-lump map, |F2| 0.004 N s apart; x+ 0.034 (paper's map) and 0.042 rad/s
    (rigid lump) apart, the new leg's ldot -0.004 m/s (the bounce of a late-found contact,
    -0.09 m/s, is gone)."""
    r = nominal
    print(
        f"F1 {r.impulses_mujoco['F1']} rigid lump {r.impulses_rigid_lump['F1']} model "
        f"{r.impulses_model['F1']}; x+ {r.x_plus_mujoco} model {r.x_plus_model}"
    )
    assert r.impulse_error("F1", "rigid_lump") < RIGID_LUMP_TOL
    assert r.impulse_error("F0", "rigid_lump") < RIGID_LUMP_TOL
    assert np.linalg.norm(r.impulses_mujoco["F2"] - r.impulses_rigid_lump["F2"]) < 0.01
    assert r.x_plus_error("model") < X_PLUS_BOUND
    assert r.x_plus_error("rigid_lump") < X_PLUS_BOUND
    # the foot stays on the cylinder: no rebound of the leg
    assert abs(r.x_plus_mujoco[3] - r.x_plus_model[3]) < 0.01
    # the lump half that turned with the old leg re-joins the new leg: a small angular impulse
    assert abs(r.rejoin_impulse) < 0.02


@pytest.mark.slow
def test_mujoco_impulse_against_the_paper_collision_model_is_what_the_lump_split_explains(
    nominal,
):
    """Against the paper's collision map F1 is 22 % off (measured 0.219), all of it in the
    tangential component, and that difference is the rigid-lump correction: the map gives the
    swing leg's lump half the swing leg's rate before the impact."""
    r = nominal
    err = r.impulse_error("F1", "model")
    print(f"F1 relative error against the paper's collision map: {err:.3f}")
    assert err < 0.25
    gap = r.impulses_model["F1"] - r.impulses_mujoco["F1"]
    correction = r.impulses_model["F1"] - r.impulses_rigid_lump["F1"]
    assert abs(gap[1]) < 0.1 * abs(gap[0])  # tangential (world x at a nearly level foot)
    assert np.linalg.norm(gap - correction) < 0.1 * np.linalg.norm(correction)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason=(
        "measured: F1 0.219 relative off the paper's collision map at the nominal contact-mode "
        "impact (paper walker, 0.02 rad/s, step 0; MuJoCo [0.651, 5.715] N s, map [1.955, "
        "5.630]). Cause: the map's leg mass matrices give the swing leg's lump share beta I2 "
        "the swing leg's rate b_c- = 0.195 rad/s before the impact, while the walker's lump "
        "turns with the stance leg (b_s- = -0.029 rad/s): 1.34 N m s of angular momentum that "
        "no rigid lump has, carried by F1's tangential part. With the lump's pre-impact "
        "momentum as MuJoCo has it the map agrees to 1.4 % (the test above); matching the "
        "paper's map needs a lump that turns with both legs at once, which no physical torso "
        "does"
    ),
)
def test_mujoco_impulse_within_tolerance_of_the_collision_model(nominal):
    assert nominal.impulse_error("F1", "model") <= IMPULSE_TOL


def test_contact_copy_splits_the_lump_without_changing_it():
    """The contact copy's torso and lump half carry the MJCF's lump (mass, inertia, CoM at the
    hip) in the collision model's shares; the kinematic copy keeps the MJCF's torso."""
    plant = plant_for(Scenario("ball-walker"))
    m = build_models(plant, "contact", lump_share=0.5)[0]
    torso, half = m.body("torso").id, m.body(LUMP_HALF).id
    m0 = plant.model
    t0 = m0.body("torso").id
    assert m.body_mass[torso] + m.body_mass[half] == pytest.approx(m0.body_mass[t0])
    assert m.body_mass[half] == pytest.approx(0.5 * m0.body_mass[t0])
    np.testing.assert_allclose(m.body_inertia[torso] + m.body_inertia[half], m0.body_inertia[t0])
    np.testing.assert_allclose(m.body_ipos[half], m0.body_ipos[t0])
    assert m.nq == m0.nq + 1 and m.jnt_qposadr[m.joint("lump_hinge").id] == m0.nq
    k = build_models(plant, "kinematic")[0]
    assert k.nbody == m0.nbody and k.body_mass[t0] == m0.body_mass[t0]
    assert TOUCH_DEPTH > m.opt.ccd_tolerance
