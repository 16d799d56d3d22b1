"""The ball walker's controller spec (controllers/ball_walker_lqr.toml) as dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ballwalk_sim.control.spec import load_spec

DEFAULT_CONTROLLER = "ball_walker_lqr"


@dataclass(frozen=True)
class LQRSpec:
    """Balance law u = K (x* - x), eq. (3): LQR weights or poles per decoupled block."""

    method: str = "lqr"
    q: tuple[float, ...] = (100.0, 100.0, 100.0, 1e5, 10.0, 10.0, 10.0, 100.0)
    r: tuple[float, ...] = (1.0, 1e-3)
    poles_theta: tuple[float, ...] = (-3.0, -3.5, -4.0, -4.5, -5.0, -5.5)
    poles_l: tuple[float, ...] = (-8.0, -9.0)


@dataclass(frozen=True)
class CollisionSpec:
    """Collision model (17)-(29): friction coefficient, which cones (18) are enforced."""

    mu: float = 1.0
    cone_f0: bool = True
    cone_f1: bool = True
    cone_f2: bool = False
    beta: float = 0.5


@dataclass(frozen=True)
class BoundsSpec:
    """Bounds on the pre-impact swing velocity qc- and the impulses (m/s, rad/s, N s)."""

    v_max: float = 1.5
    approach_max: float = 1.5
    rate_max: float = 10.0
    ldot_max: float = 1.5
    impulse_max: float = 200.0


@dataclass(frozen=True)
class GaitSpec:
    """Cyclic-gait optimization (33)."""

    w_p: float = 1.0
    theta1_margin: float = 0.01
    grid: int = 41
    exact_tol: float = 1e-10
    maxiter: int = 60
    ftol: float = 1e-14
    start_shrink: float = 0.2
    # single-support realizability (contact_forces): at every control instant of the step under
    # the closed loop, both contacts push with >= normal_force_min (N) and stay inside
    # friction_use times the friction cone mu (collision.mu). False = problem (33) as written
    # (the paper's figures, the linear model's walks); a MuJoCo run turns it on unless its
    # scenario option realizable is false
    realizable: bool = False
    normal_force_min: float = 100.0
    friction_use: float = 0.8


@dataclass(frozen=True)
class ResetSpec:
    """Swing-leg reset, Section V: IK (34)-(35) and QP (41)."""

    k_p: float = 0.2
    k_s: float = 0.2
    w_p: float = 1e4
    w_s: float = 1.0
    ik_damping: float = 1e-3
    ik_tol: float = 1e-12
    ik_max_iter: int = 50
    gn_iter: int = 20
    gn_tol: float = 1e-12


@dataclass(frozen=True)
class WalkSpec:
    """Linear-model walking loop."""

    control_period: float = 1e-3


@dataclass(frozen=True)
class BallWalkerSpec:
    """Everything controllers/ball_walker_lqr.toml holds."""

    lqr: LQRSpec = field(default_factory=LQRSpec)
    collision: CollisionSpec = field(default_factory=CollisionSpec)
    bounds: BoundsSpec = field(default_factory=BoundsSpec)
    gait: GaitSpec = field(default_factory=GaitSpec)
    reset: ResetSpec = field(default_factory=ResetSpec)
    walk: WalkSpec = field(default_factory=WalkSpec)


def load_controller_spec(
    name_or_path: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> BallWalkerSpec:
    """Load the ball walker's TOML (bundled default when None) with dotted overrides."""
    return load_spec(BallWalkerSpec, name_or_path or DEFAULT_CONTROLLER, overrides)
