"""One text form of a table value: None as '-', floats to 6 significant digits."""

from __future__ import annotations

from typing import Any

MISSING = "-"


def cell(v: Any, fmt: str = ".6g") -> str:
    """A table cell: '-' for None (no value), ``format(v, fmt)`` for a float, else str(v)."""
    if v is None:
        return MISSING
    if isinstance(v, float):
        return format(v, fmt)
    return str(v)
