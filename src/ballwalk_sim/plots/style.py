"""One look for every figure of the project, and the checks that a figure reads.

``RC`` is applied when ``ballwalk_sim.plots`` is imported (every figure module imports it):
no offset notation (an axis never shows "1e-8+1.00009e-1"; its ticks carry the values), a light
grid, one size for titles, labels, ticks and legends.

``problems(fig)`` lists what makes a figure not read: an axis without a unit in ``(...)`` or
``[...]`` (``(-)`` for a pure number), an axes with fewer than two data points (a run that ended
early gets a note figure instead, ``note_figure``), a tick formatter that uses an offset.
``plots.save_figure`` warns (``FigureWarning``) with them; the report lists them.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
from matplotlib.ticker import FixedFormatter, FuncFormatter, NullFormatter, ScalarFormatter

RC = {
    "figure.dpi": 110,
    "savefig.dpi": 110,
    "figure.figsize": (6.4, 4.2),
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 7,
    "legend.framealpha": 0.8,
    "lines.linewidth": 1.4,
    "lines.markersize": 4,
    "axes.formatter.useoffset": False,  # the value on the tick, never an offset
    "axes.formatter.limits": (-4, 5),  # scientific ticks only outside 1e-4 .. 1e5
}

_UNIT = re.compile(r"[(\[][^()\[\]]+[)\]]")


class FigureWarning(UserWarning):
    """A figure that does not read (see ``problems``)."""


def _has_unit(label: str) -> bool:
    return bool(_UNIT.search(label))


def _categorical(axis) -> bool:
    """Ticks that name things (bar labels) rather than values: no unit applies."""
    return isinstance(axis.get_major_formatter(), FixedFormatter | FuncFormatter | NullFormatter)


def _unlabelled_ticks(axis) -> bool:
    """No tick label shows (the inner panel of a shared axis): the scale, and its unit, are
    read from the panel that shows them."""
    return not any(t.get_visible() and t.get_text() for t in axis.get_ticklabels())


def _points(ax) -> int:
    """How many finite data points the axes draws (the most any one artist draws); reference
    lines (axhline/axvline: not in data coordinates) do not count."""
    best = 0
    for line in ax.get_lines():
        if line.get_transform() is not ax.transData:
            continue
        xy = np.asarray(line.get_xydata(), dtype=float)
        if xy.size:
            best = max(best, int(np.isfinite(xy).all(axis=1).sum()))
    for coll in ax.collections:
        offsets = np.asarray(coll.get_offsets(), dtype=float)
        if offsets.ndim == 2 and len(offsets) > 1:  # a scatter: one point per offset
            best = max(best, int(np.isfinite(offsets).all(axis=1).sum()))
            continue
        verts = [p.vertices for p in coll.get_paths() if len(p.vertices)]
        if verts:  # a filled band: its distinct x values
            xs = np.concatenate(verts)[:, 0]
            best = max(best, len(np.unique(xs[np.isfinite(xs)])))
    return max(best, len(ax.patches), 2 * len(ax.images))


def problems(fig, draw: bool = True) -> list[str]:
    """What keeps ``fig`` from reading; empty when it reads. ``draw``: draw the figure first
    (ticks and offsets exist only once drawn; False right after ``savefig``, which drew it)."""
    if draw:
        fig.canvas.draw()
    out: list[str] = []
    for i, ax in enumerate(fig.axes):
        if not ax.axison:
            continue  # a note figure, or an axes turned off on purpose
        name = ax.get_title() or ax.get_ylabel() or f"axes {i}"
        if hasattr(ax, "_colorbar"):
            if not ax.get_ylabel() and not ax.get_xlabel():
                out.append(f"{name}: colour bar without a label")
            continue
        axes = [("x", ax.xaxis, ax.get_xlabel()), ("y", ax.yaxis, ax.get_ylabel())]
        if hasattr(ax, "zaxis"):
            axes.append(("z", ax.zaxis, ax.get_zlabel()))
        for which, axis, label in axes:
            if _categorical(axis) or (not label and _unlabelled_ticks(axis)):
                continue
            if not _has_unit(label):
                out.append(f"{name}: {which} axis '{label}' has no unit in (...) or [...]")
            fmt = axis.get_major_formatter()
            if isinstance(fmt, ScalarFormatter) and fmt.offset != 0:
                out.append(f"{name}: {which} axis uses an offset ({axis.get_offset_text()})")
        if _points(ax) < 2:
            out.append(f"{name}: fewer than two data points (empty axes)")
    return out


def warn_problems(fig, name: str, draw: bool = True) -> list[str]:
    """``problems(fig, draw)``, each also warned as a FigureWarning naming the figure."""
    found = problems(fig, draw)
    for p in found:
        warnings.warn(f"figure {name}: {p}", FigureWarning, stacklevel=3)
    return found
