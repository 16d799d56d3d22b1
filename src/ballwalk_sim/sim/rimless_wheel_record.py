"""Typed per-impact records of a MuJoCo rimless-wheel run and the run's limit-cycle summary.

Rates in rad/s, angles rad, times s, lengths m, energy J. ``to_json`` is the step of the
rollout JSON ({t_impact, vminus, vplus}); ``details`` is the whole record (the rollout's
``summary['details']`` and an environment episode's step), key for key and in the same order
as the untyped records had.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RimlessImpact:
    """One impact of the rimless wheel: v- at the crossing instant, v+ extrapolated back to it.

    stance_angle: the old stance spoke's angle at the crossing; tracking_error: max |y_d - y|
    of the torso over the stance that ended here (None without a torso controller, as in an
    environment episode); slip: stance-foot travel minus rolling (m); penetration_max: floor
    depth of the stance foot (m); energy: MuJoCo's mechanical energy at the crossing (J).
    """

    t_impact: float
    vminus: float
    stance_angle: float
    tracking_error: float | None
    slip: float
    penetration_max: float
    energy: float
    vplus: float

    @property
    def ratio(self) -> float:
        """Impact ratio v+/v- (nan where v- is zero)."""
        return self.vplus / self.vminus if self.vminus else math.nan

    def to_json(self) -> dict[str, Any]:
        """The rollout JSON's step."""
        return {"t_impact": self.t_impact, "vminus": self.vminus, "vplus": self.vplus}

    def details(self) -> dict[str, Any]:
        """Every field and the ratio (tracking_error left out where there is none)."""
        out: dict[str, Any] = {
            "t_impact": self.t_impact,
            "vminus": self.vminus,
            "stance_angle": self.stance_angle,
        }
        if self.tracking_error is not None:
            out["tracking_error"] = self.tracking_error
        out.update(
            slip=self.slip,
            penetration_max=self.penetration_max,
            energy=self.energy,
            vplus=self.vplus,
            ratio=self.ratio,
        )
        return out


def impact_from_pending(pending: dict[str, Any], vplus: float) -> RimlessImpact:
    """The record of an impact whose pre-impact part the run loop held in ``pending`` (its
    keys: the fields before vplus, plus loop bookkeeping such as the old foot), once v+ is
    measured."""
    return RimlessImpact(
        t_impact=pending["t_impact"],
        vminus=pending["vminus"],
        stance_angle=pending["stance_angle"],
        tracking_error=pending.get("tracking_error"),
        slip=pending["slip"],
        penetration_max=pending["penetration_max"],
        energy=pending["energy"],
        vplus=vplus,
    )


def summarize(records: list[RimlessImpact], tail: int = 5) -> dict[str, Any]:
    """Limit-cycle figures from the last ``tail`` impacts (rad/s; ratio dimensionless)."""
    if not records:
        return {"impacts": 0}
    last = records[-tail:]
    vm = np.array([r.vminus for r in last])
    vp = np.array([r.vplus for r in last])
    ratio = np.array([r.ratio for r in records[1:]] or [records[0].ratio])
    return {
        "impacts": len(records),
        "vminus_limit": float(vm.mean()),
        "vminus_spread": float(vm.max() - vm.min()),
        "vplus_limit": float(vp.mean()),
        "ratio_mean": float(ratio.mean()),
        "ratio_max_dev": float(np.max(np.abs(ratio - ratio.mean()))),
    }
