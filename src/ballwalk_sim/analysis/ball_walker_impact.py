"""One real MuJoCo impact of the ball walker's contact swing beside the collision model, at a
measured pre-impact state: a repeatable experiment.

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball": collision model (17)-(29) with the spec's leg mass matrices (the lump split between the
legs, beta each).

The run walks the contact swing (``sim.ball_walker_contact``) to the touchdown of a chosen step;
there MuJoCo's impact (``ContactSwing.exchange``) is compared with ``solve_impact`` on the same
measured pre-impact state x- and swing velocity qc- (the new leg's coordinates at touchdown),
and with ``rigid_lump_impact``: the same collision model with the lump's pre-impact angular
momentum as a rigid lump has it. The collision model gives the swing leg's lump share the swing
leg's rate b_c- before the impact; a walker whose lump rotates with the stance leg (the paper's
single-support model, and MuJoCo) has b_s- there instead: beta I2 (b_s- - b_c-) less angular
momentum, which the new foot's tangential impulse F1 carries.

MuJoCo's contact impulses are integrated over the impact window; F0 and F2 then include the
finite forces that carry the walker's weight, so they are reported net of a twin window (the
same state, single support's locks, the new sole's collisions off). Units: N s, rad/s, m/s;
impulses in world (x, z) as in ``collision``.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from ballwalk_sim.control.ball_walker import leg_coordinates
from ballwalk_sim.control.ball_walker_touchdown import SwingPlan
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker import WALKER, BallWalkerRun
from ballwalk_sim.sim.ball_walker_setup import Setup, setup_for
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.ball_walker import collision as col
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import CollisionSpec

# the nominal contact-mode impact: the paper's walker, bounded realizable linear plan at
# 0.02 rad/s (the contact swing walks it 20 steps), T = 0.5 s, touchdown of step 0
IMPACT_SCENARIO = Scenario(
    WALKER,
    steps=1,
    options={"swing": "contact", "bounded": True, "starts": 30, "speed": 0.02, "step_time": 0.5},
)
IMPULSES = ("F0", "F1", "F2")


@dataclass
class ImpactComparison:
    """MuJoCo's impact beside the collision model and its rigid-lump variant, on the measured
    pre-impact state. x_plus_*: the new stance leg's rates [theta0, theta1, theta2, l]-dot;
    MuJoCo's at the end of the impact window (before the lump re-joins the new leg)."""

    x_minus: np.ndarray
    qc_minus: np.ndarray
    x_plus_mujoco: np.ndarray
    x_plus_model: np.ndarray
    x_plus_rigid_lump: np.ndarray
    impulses_mujoco: dict[str, np.ndarray]  # F0, F2 net of the twin window
    impulses_raw: dict[str, np.ndarray]  # integrated contact forces over the window
    impulses_model: dict[str, np.ndarray]
    impulses_rigid_lump: dict[str, np.ndarray]
    rejoin_impulse: float
    lump: str
    window: int

    def impulse_error(self, key: str = "F1", against: str = "model") -> float:
        """|MuJoCo - model| / |model| of impulse ``key`` against ``model`` or ``rigid_lump``."""
        ref = (self.impulses_model if against == "model" else self.impulses_rigid_lump)[key]
        return float(np.linalg.norm(self.impulses_mujoco[key] - ref) / np.linalg.norm(ref))

    def x_plus_error(self, against: str = "model") -> float:
        """max |rate difference| of the post-impact state (rad/s, m/s)."""
        ref = self.x_plus_model if against == "model" else self.x_plus_rigid_lump
        return float(np.max(np.abs(self.x_plus_mujoco - ref)))


def rigid_lump_impact(
    p: BallWalkerParams,
    x_minus: np.ndarray,
    qc_minus: np.ndarray,
    theta_c: np.ndarray,
    coll: CollisionSpec,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The collision map for a given qc- (``solve_impact``) with impact model "rigid-lump" (the
    swing leg's lump share turning at the stance leg's rate b_s- before the impact, whatever
    ``coll`` says otherwise): the new leg's rates (P z, (28)) and the impulses F0..F3."""
    rigid = dataclasses.replace(coll, impact_model=col.RIGID_LUMP)
    imp = col.solve_impact(p, x_minus, qc_minus, col.ImpactOptions(theta_c, None, rigid, None))
    return imp.x_plus[4:], {k: getattr(imp, k).copy() for k in ("F0", "F1", "F2", "F3")}


def walk_to_touchdown(setup: Setup, step: int = 0) -> tuple[BallWalkerRun, SwingPlan, np.ndarray]:
    """A contact-swing run of ``setup`` walked to the touchdown of step ``step`` (earlier steps
    complete with their exchanges): the run, the step's swing plan and the measured x-."""
    if setup.options.swing != "contact":
        raise BallwalkError("the impact experiment needs the contact swing (--swing contact)")
    run = BallWalkerRun(setup.plant, setup.theory, setup.options)
    x_start = run.begin()
    for i in range(step):  # the earlier steps whole (single support and exchange)
        rec, end = run.walk_step(i, x_start)
        if end is not None:
            raise BallwalkError(f"impact experiment: {end[1]}")
        x_start = rec.x_plus
    run.start_step(step, x_start)
    sp = run.contact.plan_swing(x_start)
    if sp.error is not None:
        raise BallwalkError(f"impact experiment: step {step}: {sp.error}")
    fail = run.contact.phase(step)
    if fail is not None:
        raise BallwalkError(f"impact experiment: step {step}: {fail[1]}")
    return run, sp, run.obs.leg_state(run.d, run.stance)


def twin_impulses(run: BallWalkerRun, window: int) -> dict[str, np.ndarray]:
    """The contact impulses of the impact window without the impact: a copy of the touchdown
    state with the new sole's collisions off, single support's locks and commands held,
    ``window`` physics steps (the finite forces that carry the walker meanwhile)."""
    m = run.m
    sole = run.lay.legs[1 - run.stance].sole
    flags = int(m.geom_contype[sole]), int(m.geom_conaffinity[sole])
    d_real = run.d
    run.d = copy.copy(d_real)
    try:
        m.geom_contype[sole] = m.geom_conaffinity[sole] = 0
        mujoco.mj_step1(m, run.d)
        return run.contact.impact_window(window)
    finally:
        run.d = d_real
        m.geom_contype[sole], m.geom_conaffinity[sole] = flags


def impact_experiment(
    setup: Setup | None = None, step: int = 0, window: int = 10, lump: str = "split"
) -> ImpactComparison:
    """MuJoCo's impact at the touchdown of step ``step`` (default setup: ``IMPACT_SCENARIO``)
    against the collision model on the measured pre-impact state (``ImpactComparison``)."""
    setup = setup or setup_for(IMPACT_SCENARIO)
    run, sp, x_minus = walk_to_touchdown(setup, step)
    m, d, lay = run.m, run.d, run.lay
    p = run.th.p_plant
    new = 1 - run.stance
    _, qc = leg_coordinates(m, d, lay, new, p.L0)
    theta_c = run.obs.leg_state(d, new)[:4]
    x_rigid, f_rigid = rigid_lump_impact(p, x_minus, qc, theta_c, run.th.cspec.collision)
    base = twin_impulses(run, window)
    rec = run.contact.exchange(x_minus, sp, window, lump)
    net = {k: rec.impulses[k] - base[k] for k in IMPULSES}
    return ImpactComparison(
        x_minus=x_minus,
        qc_minus=qc,
        x_plus_mujoco=rec.x_plus_impact[4:],
        x_plus_model=rec.x_plus_collision[4:],
        x_plus_rigid_lump=x_rigid,
        impulses_mujoco=net,
        impulses_raw=rec.impulses,
        impulses_model=rec.impulses_model,
        impulses_rigid_lump=f_rigid,
        rejoin_impulse=rec.rejoin_impulse,
        lump=lump,
        window=window,
    )
