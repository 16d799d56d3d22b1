"""Typed per-step records of a MuJoCo ball-walker run and the run's summary.

A ``StepRecord`` serializes (``to_json``) to the step dict of the rollout JSON, key for key and
in the same order as before the records were typed; the impact part is one of
``SwingFailure`` (the touchdown could not be planned), ``CollisionImpact`` (kinematic swing:
the collision model applied to the measured pre-impact state) or ``MujocoImpact`` (contact
swing: MuJoCo's own impact, the collision model's prediction beside it). Units: rad, m, s,
N s; x vectors are a leg's linear state [theta0, theta1, theta2, l, and rates].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams


@dataclass(frozen=True)
class SwingFailure:
    """The swing leg's touchdown could not be planned (reset or IK failed)."""

    reset_status: str

    def to_json(self) -> dict[str, Any]:
        return {"reset_status": self.reset_status}


@dataclass(frozen=True)
class CollisionImpact:
    """Kinematic swing: the impact from the collision model (QP (29)) on the measured state."""

    reset_status: str  # Section V reset status, "off" without the reset
    reset_wall_s: float  # s the reset took
    impact_status: str
    qc_minus: np.ndarray  # pre-impact swing velocity [xdot, ydot, alphadot, theta2dot, ldot]
    impulses: dict[str, np.ndarray]  # F0..F3 (N s)
    impact_cones_ok: bool
    x_plus_collision: np.ndarray
    x_plus_reset_prediction: np.ndarray | None = None  # the reset's predicted x+ (reset on)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "reset_status": self.reset_status,
            "reset_wall_s": self.reset_wall_s,
            "impact_status": self.impact_status,
            "qc_minus": self.qc_minus,
            "impulses": self.impulses,
            "impact_cones_ok": self.impact_cones_ok,
            "x_plus_collision": self.x_plus_collision,
        }
        if self.x_plus_reset_prediction is not None:
            out["x_plus_reset_prediction"] = self.x_plus_reset_prediction
        return out


@dataclass(frozen=True)
class MujocoImpact:
    """Contact swing: MuJoCo's impact (measured impulses) beside the collision model's."""

    qc_minus_measured: np.ndarray
    x_plus_collision: np.ndarray  # collision model on the measured pre-impact state and qc-
    impact_status: str
    impulses_model: dict[str, np.ndarray]  # F0..F3 of the collision model (N s)
    impulses: dict[str, np.ndarray]  # F0..F2 integrated from MuJoCo's contact forces (N s)
    rejoin_impulse: float  # I * change of rate of the lump part that re-joins (N m s)
    reset_status: str
    reset_wall_s: float
    qc_minus_planned: np.ndarray
    x_plus_impact: np.ndarray  # new leg's state at the impact window's end (before the rejoin)
    lump: str  # how the lump was held in the impact window (sim.ball_walker_contact.LUMP_MODES)

    def to_json(self) -> dict[str, Any]:
        return {
            "qc_minus_measured": self.qc_minus_measured,
            "x_plus_collision": self.x_plus_collision,
            "impact_status": self.impact_status,
            "impulses_model": self.impulses_model,
            "impulses": self.impulses,
            "rejoin_impulse": self.rejoin_impulse,
            "reset_status": self.reset_status,
            "reset_wall_s": self.reset_wall_s,
            "qc_minus_planned": self.qc_minus_planned,
            "x_plus_impact": self.x_plus_impact,
            "lump": self.lump,
        }


Impact = SwingFailure | CollisionImpact | MujocoImpact


@dataclass
class StepRecord:
    """One completed single-support phase and its support exchange."""

    step: int
    stance: str  # "a" | "b"
    time: float  # s at the end of single support
    x0: np.ndarray  # state at the step start
    x_minus: np.ndarray  # pre-impact state
    roll_prediction: float  # predicted roll over single support, by the plan's model (rad)
    theta1_min: float
    theta1_max: float
    contact_min: float | None  # sole contact points along the foot (m from the ankle)
    contact_max: float | None
    contact_on_sole: bool
    friction_use_floor: float  # max |f_t| / (mu f_n)
    friction_use_sole: float
    slip_floor_m: float
    slip_sole_m: float
    energy: float  # integral of tau2^2 (N^2 m^2 s)
    mech_energy: float  # J, whole MuJoCo system at the end of single support
    slip: bool
    impact: Impact | None = None
    roll: float = math.nan  # step start to the next step's start (after the impact)
    duration: float = math.nan  # s
    x_plus: np.ndarray | None = None  # post-impact state of the new stance leg
    x_plus_error: float | None = None  # max |x_plus - plan x0|

    def to_json(self) -> dict[str, Any]:
        """The rollout JSON's step dict (same keys and order as the untyped records had)."""
        out: dict[str, Any] = {
            "step": self.step,
            "stance": self.stance,
            "time": self.time,
            "x0": self.x0,
            "x_minus": self.x_minus,
            "roll_prediction": self.roll_prediction,
            "theta1_min": self.theta1_min,
            "theta1_max": self.theta1_max,
            "contact_min": self.contact_min,
            "contact_max": self.contact_max,
            "contact_on_sole": self.contact_on_sole,
            "friction_use_floor": self.friction_use_floor,
            "friction_use_sole": self.friction_use_sole,
            "slip_floor_m": self.slip_floor_m,
            "slip_sole_m": self.slip_sole_m,
            "energy": self.energy,
            "mech_energy": self.mech_energy,
            "slip": self.slip,
        }
        if self.impact is not None:
            out.update(self.impact.to_json())
        out["roll"] = self.roll
        out["duration"] = self.duration
        if self.x_plus is not None:
            out["x_plus"] = self.x_plus
            out["x_plus_error"] = self.x_plus_error
        return out


@dataclass(frozen=True)
class RunTotals:
    """What the run loop measured beyond the step records."""

    roll: float  # rad over the completed steps
    duration: float  # s over the completed steps
    partial_theta1: tuple[float, float]  # theta1 range of the step the run failed in (or inf)
    wall_s: float
    physics_steps: int
    control_period: float  # s
    timestep: float  # s


def summarize(
    steps: list[StepRecord],
    totals: RunTotals,
    opts: BallWalkerOptions,
    p: BallWalkerParams,
    params: dict[str, float],
    plan_x0: np.ndarray,
) -> dict[str, Any]:
    """The run's summary (rollout JSON keys): speed, post-impact error, sole and friction use."""
    errs = [s.x_plus_error for s in steps if s.x_plus is not None]
    cmin = [s.contact_min for s in steps if s.contact_min is not None]
    cmax = [s.contact_max for s in steps if s.contact_max is not None]
    # theta1 over the completed steps and the step the run failed in (if any)
    part = totals.partial_theta1
    lo = [s.theta1_min for s in steps] + [v for v in part[:1] if math.isfinite(v)]
    hi = [s.theta1_max for s in steps] + [v for v in part[1:] if math.isfinite(v)]
    t1min = min(lo, default=None)
    t1max = max(hi, default=None)
    roll, duration, wall = totals.roll, totals.duration, totals.wall_s
    return {
        "sim": "mujoco",
        "variant": opts.variant,
        "swing": opts.swing,
        "reset": opts.reset,
        "speed_correction": opts.speed_correction,
        "reset_bounded": opts.reset_bounded,
        "bounded": opts.bounded,
        "plan_model": opts.plan_model,
        "reset_model": opts.reset_model,
        "impact_model": opts.impact_model,
        "swing_mass": opts.swing_mass,
        "swing_compensation": opts.swing_compensation,
        "speed_target": opts.speed,
        "step_time": opts.step_time,
        "noise_sigma": opts.noise_sigma,
        "seed": opts.seed,
        "params": dict(params),
        "steps_requested": opts.steps,
        "steps_completed": len(steps),
        "mean_speed": roll / duration if duration > 0 else None,
        "total_roll": roll,
        "total_time": duration,
        "plan_x0": plan_x0,
        "post_impact_error_max": max(errs) if errs else None,
        "post_impact_error_median": float(np.median(errs)) if errs else None,
        "theta1_min": t1min,
        "theta1_max": t1max,
        "contact_min": min(cmin) if cmin else None,
        "contact_max": max(cmax) if cmax else None,
        "sole_use_heel": (-r0t1 / p.l_heel) if (r0t1 := (t1min or 0.0) * p.r0) < 0 else 0.0,
        "sole_use_toe": (t1max or 0.0) * p.r0 / p.l_toe,
        "contact_on_sole": all(s.contact_on_sole for s in steps),
        "friction_use_floor_max": max((s.friction_use_floor for s in steps), default=None),
        "friction_use_sole_max": max((s.friction_use_sole for s in steps), default=None),
        "slip_max_m": max(
            (max(abs(s.slip_floor_m), abs(s.slip_sole_m)) for s in steps), default=None
        ),
        "energy_mean": float(np.mean([s.energy for s in steps])) if steps else None,
        "control_period": totals.control_period,
        "timestep": totals.timestep,
        "wall_s": wall,
        "physics_steps": totals.physics_steps,
        "physics_steps_per_s": totals.physics_steps / wall if wall > 0 else None,
    }
