"""Named checks: a predicted quantity, its predictor, tolerance and kind, turned into rows."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ballwalk_sim.analysis.compare import (
    MUJOCO_VS_PREDICTION,
    REPORTED,
    THEORY_VS_THEORY,
    ComparisonRow,
)

__all__ = ["MUJOCO_VS_PREDICTION", "REPORTED", "THEORY_VS_THEORY", "Check", "Rows"]


@dataclass(frozen=True, kw_only=True)
class Check:
    """One named check of a walker's validation table.

    quantity: the row's name; source: what produced the prediction (paper equation, model);
    unit: of predicted and measured (all three are ``str.format`` templates filled by the
    row's fields, e.g. ``"Q-bar at T_set={tset:g}"``); tolerance: None for a
    reported (not asserted) figure (its kind is then REPORTED), else absolute
    (``tolerance_kind='abs'``) or relative; kind: MUJOCO_VS_PREDICTION or THEORY_VS_THEORY.
    """

    quantity: str
    source: str
    tolerance: float | None = None
    tolerance_kind: str = "rel"
    unit: str = ""
    kind: str = MUJOCO_VS_PREDICTION

    def row(
        self, walker: str, predicted: float | None, measured: float | None, **fields: Any
    ) -> ComparisonRow:
        """The row of this check for one predicted/measured pair (``fields`` fill the name)."""
        return ComparisonRow(
            walker=walker,
            quantity=self.quantity.format(**fields),
            predicted=predicted,
            measured=measured,
            tolerance=self.tolerance,
            tolerance_kind=self.tolerance_kind,
            unit=self.unit.format(**fields),
            source=self.source.format(**fields),
            kind=self.kind if self.tolerance is not None else REPORTED,
        )


class Rows(list):
    """A walker's rows in order: ``rows.add(CHECK, predicted, measured, tset=0.7)``."""

    def __init__(self, walker: str) -> None:
        super().__init__()
        self.walker = walker

    def add(
        self, check: Check, predicted: float | None, measured: float | None, **fields: Any
    ) -> None:
        self.append(check.row(self.walker, predicted, measured, **fields))
