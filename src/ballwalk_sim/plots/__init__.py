"""Headless matplotlib figures; every figure is saved with the data behind it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt

from ballwalk_sim.jsonio import write_json_atomic


def new_figure(width: float = 6.4, height: float = 4.2):
    """A figure and axes with the project's defaults."""
    fig, ax = plt.subplots(figsize=(width, height), dpi=110)
    ax.grid(True, alpha=0.3)
    return fig, ax


def save_figure(fig, path: Path, data: dict[str, Any]) -> Path:
    """Save ``fig`` as PNG at ``path`` and ``data`` (the numbers plotted) beside it as JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    write_json_atomic(path.with_suffix(".json"), data)
    return path
