"""The ball walker's controller spec (controllers/ball_walker_lqr.toml) as dataclasses.

The values live only in the TOML: the dataclasses have no defaults, so a missing key is a
one-line error, and code that needs the bundled spec calls ``load_controller_spec()``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ballwalk_sim.control.spec import load_spec

DEFAULT_CONTROLLER = "ball_walker_lqr"


@dataclass(frozen=True)
class LQRSpec:
    """Balance law u = K (x* - x), eq. (3): LQR weights or poles per decoupled block."""

    method: str
    q: tuple[float, ...]
    r: tuple[float, ...]
    poles_theta: tuple[float, ...]
    poles_l: tuple[float, ...]


@dataclass(frozen=True)
class CollisionSpec:
    """Collision model (17)-(29): friction coefficient, which cones (18) are enforced, the lump
    share beta and the impact model ("paper" (17b) as written | "rigid-lump": the swing leg's
    lump share turning with the stance leg before the impact, ``collision``)."""

    mu: float
    cone_f0: bool
    cone_f1: bool
    cone_f2: bool
    beta: float
    impact_model: str


@dataclass(frozen=True)
class BoundsSpec:
    """Bounds on the pre-impact swing velocity qc- and the impulses (m/s, rad/s, N s)."""

    v_max: float
    approach_max: float
    rate_max: float
    ldot_max: float
    impulse_max: float


@dataclass(frozen=True)
class GaitSpec:
    """Cyclic-gait optimization (33)."""

    w_p: float
    theta1_margin: float
    grid: int
    exact_tol: float
    maxiter: int
    ftol: float
    start_shrink: float
    # single-support realizability (contact_forces): at every control instant of the step under
    # the closed loop, both contacts push with >= normal_force_min (N) and stay inside
    # friction_use times the friction cone mu (collision.mu). False = problem (33) as written
    # (the paper's figures, the linear model's walks); a MuJoCo run turns it on unless its
    # scenario option realizable is false
    realizable: bool
    normal_force_min: float
    friction_use: float


@dataclass(frozen=True)
class ResetSpec:
    """Swing-leg reset, Section V: IK (34)-(35) and QP (41)."""

    k_p: float
    k_s: float
    w_p: float
    w_s: float
    ik_damping: float
    ik_tol: float
    ik_max_iter: int
    gn_iter: int
    gn_tol: float


@dataclass(frozen=True)
class WalkSpec:
    """Linear-model walking loop."""

    control_period: float


@dataclass(frozen=True)
class BallWalkerSpec:
    """Everything controllers/ball_walker_lqr.toml holds."""

    lqr: LQRSpec
    collision: CollisionSpec
    bounds: BoundsSpec
    gait: GaitSpec
    reset: ResetSpec
    walk: WalkSpec


def load_controller_spec(
    name_or_path: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> BallWalkerSpec:
    """Load the ball walker's TOML (bundled default when None) with dotted overrides."""
    return load_spec(BallWalkerSpec, name_or_path or DEFAULT_CONTROLLER, overrides)
