"""Headless matplotlib figures; every figure is saved with the data behind it."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.plots.style import RC, FigureWarning, warn_problems

matplotlib.rcParams.update(RC)  # one style for every figure (plots/style.py)

__all__ = ["FigureWarning", "new_figure", "note_figure", "plt", "save_figure", "subplots"]


def subplots(nrows: int = 1, ncols: int = 1, width: float = 6.4, height: float = 4.2, **kw):
    """``plt.subplots`` in the project's style (plots/style.py); width and height in inches."""
    return plt.subplots(nrows, ncols, figsize=(width, height), **kw)


def new_figure(width: float = 6.4, height: float = 4.2):
    """A figure and one axes in the project's style."""
    return subplots(1, 1, width, height)


def save_figure(fig, path: Path, data: dict[str, Any]) -> Path:
    """Save ``fig`` as PNG at ``path`` and ``data`` (the numbers plotted) beside it as JSON.

    A figure that does not read (plots/style.py ``problems``: an axis without a unit, empty
    axes, offset notation) is still saved, with a FigureWarning naming the problem."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():  # colour bars etc. may not suit tight_layout: still fine
        warnings.simplefilter("ignore", UserWarning)
        fig.tight_layout()
    fig.savefig(path)
    warn_problems(fig, path.name, draw=False)  # savefig drew it: ticks and offsets are set
    plt.close(fig)
    write_json_atomic(path.with_suffix(".json"), data)
    return path


def note_figure(path: Path, title: str, note: str, data: dict[str, Any]) -> Path:
    """A figure that says why there is nothing to plot (a run that ended before its second
    step), in place of empty axes; ``data`` beside it as JSON as for any figure."""
    import textwrap

    fig, ax = new_figure(6.4, 2.4)
    ax.set_axis_off()
    ax.set_title(title)
    ax.text(0.5, 0.5, textwrap.fill(note, 70), ha="center", va="center", fontsize=9, wrap=True)
    return save_figure(fig, path, {**data, "note": note})


def save_csv(path: Path, columns: dict[str, Any]) -> Path:
    """Write equal-length columns (name -> sequence) as CSV; None/NaN become empty cells."""

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    n = max((len(columns[k]) for k in names), default=0)

    def cell(v: Any) -> Any:
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return ""
        return v

    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for i in range(n):
            writer.writerow([cell(columns[k][i]) if i < len(columns[k]) else "" for k in names])
    return path


# One look per prediction source, so every paper figure reads the same way.
SOURCE_STYLE: dict[str, dict[str, Any]] = {
    "analytic": {"color": "black", "linestyle": "-", "marker": None},
    "linear": {"color": "tab:blue", "linestyle": "--", "marker": None},
    "nonlinear": {"color": "tab:orange", "linestyle": "-.", "marker": None},
    "mujoco": {"color": "tab:red", "linestyle": "none", "marker": "o"},
}


def plot_sources(ax, x, series: dict[str, Any], **kwargs: Any) -> None:
    """Several sources of one quantity on one axis (None/NaN gaps allowed).

    ``series`` maps a label to y values; the label's first word picks the style in
    ``SOURCE_STYLE`` (e.g. 'analytic (33)', 'MuJoCo FD').
    """

    xs = np.asarray(x, dtype=float)
    for label, ys in series.items():
        y = np.array([np.nan if v is None else v for v in ys], dtype=float)
        style = dict(SOURCE_STYLE.get(label.split()[0].lower(), {}))
        if style.get("marker") and style.get("linestyle") == "none":
            style["markersize"] = 4
        ax.plot(xs, y, label=label, **{**style, **kwargs})
    ax.legend(fontsize=8)


def step_colors(n: int, last: int = 3) -> list[str]:
    """Colours per step for phase portraits (Zheng & Yamane Fig. 7-9): first step red, the last
    ``last`` steps blue/green alternating, the steps between light grey."""
    out = []
    for k in range(n):
        if k == 0:
            out.append("tab:red")
        elif k >= n - last:
            out.append("tab:blue" if (n - 1 - k) % 2 == 0 else "tab:green")
        else:
            out.append("0.75")
    return out


def phase_portrait(ax, cycles: list[tuple[Any, Any]], last: int = 3, label: str = "") -> None:
    """Draw one (q, qdot) curve per step, coloured by ``step_colors``; the highlighted steps
    (first, last ones) run from a dot (start) to a square (end), as in Zheng & Yamane Fig. 7."""
    colors = step_colors(len(cycles), last)
    for k, (q, qd) in enumerate(cycles):
        tag = None
        if k == 0:
            tag = f"{label} first step".strip()
        elif k == len(cycles) - 1:
            tag = f"{label} last steps".strip()
        grey = colors[k] == "0.75"
        ax.plot(q, qd, color=colors[k], lw=0.8 if grey else 1.6, zorder=1 if grey else 3, label=tag)
        if not grey and len(q):
            ax.plot(q[0], qd[0], "o", color=colors[k], ms=4, zorder=4)
            ax.plot(q[-1], qd[-1], "s", color=colors[k], ms=4, zorder=4)


def trace_phase_portrait(
    model, trace, joint: str, path: Path, title: str = "", rezero: bool = True, last: int = 3
) -> Path | None:
    """Phase portrait of one hinge or slide joint from a recorded qpos trace, one curve per step.

    Steps are the trace's ``step_index`` segments; the rate is the central finite difference of
    the sampled position within a step (s^-1, so it is as good as the trace's sample rate);
    with ``rezero`` the position is measured from the step's start (Zheng & Yamane re-zero
    theta0 at every step). Returns None when no step has three samples.
    """

    adr = int(model.jnt_qposadr[model.joint(joint).id])
    q_all, t_all = np.asarray(trace.qpos)[:, adr], np.asarray(trace.time)
    steps = np.asarray(trace.step_index)
    cycles, data = [], {"joint": joint, "steps": []}
    for s in np.unique(steps):
        sel = steps == s
        if sel.sum() < 3:
            continue
        q, t = q_all[sel], t_all[sel]
        qd = np.gradient(q, t)
        if rezero:
            q = q - q[0]
        cycles.append((q, qd))
        data["steps"].append({"step": int(s), "t": t, "q": q, "qdot": qd})
    if not cycles:
        return None
    fig, ax = new_figure()
    phase_portrait(ax, cycles, last, label="MuJoCo")
    unit = "m" if model.jnt_type[model.joint(joint).id] == 2 else "rad"
    ax.set_xlabel(f"{joint} {'from step start ' if rezero else ''}({unit})")
    ax.set_ylabel(f"d{joint}/dt ({unit}/s)")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    return save_figure(fig, path, data)


def error_overview(rows: list[dict[str, Any]], path: Path) -> Path:
    """Horizontal bars of error / tolerance per checked prediction (log x; <= 1 is confirmed)."""

    rows = [r for r in rows if r.get("error_over_tolerance") is not None]
    labels = [f"{r['walker']}: {r['quantity']}"[:60] for r in rows]
    ratio = np.clip([float(r["error_over_tolerance"]) for r in rows], 1e-6, 1e6)
    fig, ax = new_figure(7.5, max(2.0, 0.28 * len(rows) + 1.2))
    colors = ["tab:green" if r["passed"] else "tab:red" for r in rows]
    ypos = np.arange(len(rows))[::-1]
    ax.barh(ypos, ratio, color=colors, left=0)
    ax.set_xscale("log")
    ax.axvline(1.0, color="black", lw=1)
    ax.set_yticks(ypos, labels, fontsize=7)
    ax.set_xlabel("error / tolerance (-, log scale; <= 1: confirmed)")
    ax.set_title("Error over tolerance of every checked row")
    data = {
        "quantity": labels,
        "error_over_tolerance": ratio.tolist(),
        "passed": [bool(r["passed"]) for r in rows],
    }
    return save_figure(fig, path, data)


def plot_per_step(
    ax,
    series: dict[str, Any],
    target: float | None = None,
    target_label: str = "desired",
    ylabel: str = "",
) -> None:
    """One value per step for each labelled series (e.g. rolling speed per step, linear model
    beside MuJoCo), with an optional horizontal target line (e.g. the planned speed)."""

    for label, ys in series.items():
        y = np.array([np.nan if v is None else v for v in ys], dtype=float)
        style = dict(SOURCE_STYLE.get(label.split()[0].lower(), {}))
        style.pop("linestyle", None)
        style["marker"] = style.get("marker") or "."
        ax.plot(np.arange(1, len(y) + 1), y, label=label, lw=1.0, **style)
    if target is not None:
        ax.axhline(target, color="0.3", lw=1.0, ls=":", label=f"{target_label} {target:g}")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("step k (-)")
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
