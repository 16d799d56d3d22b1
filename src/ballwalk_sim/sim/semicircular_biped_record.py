"""Typed per-impact records of a MuJoCo semicircular-foot biped run.

``ImpactRecord.to_json`` is the step of the rollout JSON ({t_impact, theta_plus,
thetadot_plus}, angles from the true vertical); ``details`` is the whole record (an environment
episode's step), key for key and in the same order as the untyped records had.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np


@dataclass
class ImpactRecord:
    """One impact (step). Angles rad, rates rad/s, times s, lengths m, energy J.

    t_impact: crossing instant; theta_plus / thetadot_plus: [new stance, new swing] just after
    the impact (at the physics step that resolves it; rates from a quadratic fit over
    FIT_WINDOW after it, extrapolated back); vminus: old stance rate at the crossing;
    vminus_step: the same at the resolving step; vplus: new stance rate just after;
    theta_minus / thetadot_minus: [old stance, old swing] at the crossing;
    step_time: time since the previous impact; max_tracking_error: max |y_d - y| during the
    stance that ended here; max_slip: stance-foot slip speed; max_penetration: floor depth.
    """

    t_impact: float
    theta_plus: list[float]
    thetadot_plus: list[float]
    vminus: float
    vplus: float
    vminus_step: float
    theta_minus: list[float]
    thetadot_minus: list[float]
    step_time: float
    max_tracking_error: float
    max_slip: float
    max_penetration: float
    energy_minus: float
    slope: float = 0.0  # floor slope of the run (rad): to_json's angles are from the vertical

    @property
    def ratio(self) -> float:
        """Impact ratio v+/v- with both rates at the physics step that resolves the impact."""
        return self.vplus / self.vminus_step if self.vminus_step else math.nan

    @property
    def section_minus(self) -> np.ndarray:
        """Pre-impact section state at the crossing: (phi, stance rate, swing rate)."""
        phi = 0.5 * (self.theta_minus[0] - self.theta_minus[1])
        return np.array([phi, self.thetadot_minus[0], self.thetadot_minus[1]])

    @property
    def section(self) -> np.ndarray:
        """Poincare section state just after the impact: (phi, stance rate, swing rate), with
        phi the half inter-leg angle at the crossing (theta+ = [-phi, phi])."""
        phi = 0.5 * (self.theta_plus[1] - self.theta_plus[0])
        return np.array([phi, self.thetadot_plus[0], self.thetadot_plus[1]])

    def to_json(self) -> dict[str, Any]:
        """The rollout JSON step: {t_impact, theta_plus, thetadot_plus}.

        Angles here are from the true vertical (the gravity direction): the floor-normal angles
        of the simulation plus ``slope`` (rad); on level ground the two coincide."""
        return {
            "t_impact": self.t_impact,
            "theta_plus": [float(t + self.slope) for t in self.theta_plus],
            "thetadot_plus": list(self.thetadot_plus),
        }

    def details(self) -> dict[str, Any]:
        """Every measured field (floor-normal angles), the ratio and the section state."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "slope"}
        return {**out, "ratio": self.ratio, "section": self.section.tolist()}
