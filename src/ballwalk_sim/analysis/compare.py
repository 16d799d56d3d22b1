"""Comparison rows (one predicted-vs-measured quantity, its tolerance and verdict) and a
walker's validation section (its rows, figures, videos and notes)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

# what a row compares (issue 14's kinds): MuJoCo against a prediction, two theories (or two
# numeric methods) against each other, or a figure only reported (no tolerance)
MUJOCO_VS_PREDICTION = "mujoco-vs-prediction"
THEORY_VS_THEORY = "theory-vs-theory"
REPORTED = "reported"
KINDS = (MUJOCO_VS_PREDICTION, THEORY_VS_THEORY, REPORTED)


@dataclass(kw_only=True)
class ComparisonRow:
    """A prediction set against a measurement.

    tolerance is absolute when ``tolerance_kind == 'abs'`` and relative otherwise.
    ``passed`` is None when no tolerance applies (a reported, not asserted, figure).
    ``kind`` (KINDS): 'reported' whenever there is no tolerance; else as given, by default
    'mujoco-vs-prediction' (a row comparing two theories must say 'theory-vs-theory').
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
    kind: str | None = None
    figure: str = ""  # the figure that shows this row (path), set by ValidationSection.link
    passed: bool | None = None
    abs_error: float | None = None
    rel_error: float | None = None

    def __post_init__(self) -> None:
        if self.tolerance is None:  # nothing asserted: reported, whatever it compares
            self.kind = REPORTED
        elif self.kind is None:
            self.kind = MUJOCO_VS_PREDICTION
        if self.kind not in KINDS:
            raise ValueError(f"unknown comparison kind {self.kind!r} (one of {KINDS})")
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


@dataclass
class ValidationSection:
    """One walker's part of the `validate` report."""

    walker: str
    title: str
    rows: list[ComparisonRow] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)
    notes: str = ""  # markdown
    wall_s: float = 0.0
    key_figure: Path | None = None  # the one figure of the report's walker card (else figures[0])
    data: Path | None = None  # the walker's data file (rows without a figure link it)

    def link(self, figure: Path | str | None, match: Callable[[ComparisonRow], bool]) -> None:
        """Let every row ``match`` accepts (and no figure has yet) link ``figure``."""
        if figure is None:
            return
        for row in self.rows:
            if not row.figure and match(row):
                row.figure = str(figure)
