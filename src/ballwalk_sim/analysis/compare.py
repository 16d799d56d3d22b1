"""Comparison rows: one predicted-vs-measured quantity with its tolerance and verdict."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any


@dataclass
class ComparisonRow:
    """A prediction set against a measurement.

    tolerance is absolute when ``tolerance_kind == 'abs'`` and relative otherwise.
    ``passed`` is None when no tolerance applies (a reported, not asserted, figure).
    """

    walker: str
    quantity: str
    predicted: float | None
    measured: float | None
    tolerance: float | None
    tolerance_kind: str = "rel"  # 'rel' or 'abs'
    unit: str = ""
    source: str = ""  # what produced the prediction (analytic, linear, nonlinear reference...)
    note: str = ""
    passed: bool | None = None
    abs_error: float | None = None
    rel_error: float | None = None

    def __post_init__(self) -> None:
        p, m = self.predicted, self.measured
        if p is None or m is None or not (math.isfinite(p) and math.isfinite(m)):
            self.passed = False if self.tolerance is not None else None
            return
        self.abs_error = abs(m - p)
        self.rel_error = self.abs_error / abs(p) if p != 0 else (0.0 if m == 0 else math.inf)
        if self.tolerance is None:
            self.passed = None
        elif self.tolerance_kind == "abs":
            self.passed = self.abs_error <= self.tolerance
        else:
            self.passed = self.rel_error <= self.tolerance

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
