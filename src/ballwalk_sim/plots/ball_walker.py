"""Ball-walker figures: the paper's Fig. 4 (optima coloured by cost) and Fig. 5 (by energy),
and the per-step roll / contact range of a linear-model walk (cf. Fig. 7-9)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ballwalk_sim.plots import note_figure, plt, save_figure, subplots


def _scatter(plan, values: np.ndarray, label: str, title: str, path: Path, log: bool) -> Path:
    x0 = np.array([o.x0 for o in plan.optima])
    fig = plt.figure(figsize=(9.6, 4.2))
    c = np.log10(np.maximum(values, 1e-30)) if log else values
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    sc = ax.scatter(x0[:, 0], x0[:, 1], x0[:, 2], c=c, cmap="coolwarm", s=14)
    ax.set_xlabel("theta0 (rad)")
    ax.set_ylabel("theta1 (rad)")
    ax.set_zlabel("theta2 (rad)")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.scatter(x0[:, 4], x0[:, 5], c=c, cmap="coolwarm", s=14)
    ax2.set_xlabel("theta0dot (rad/s)")
    ax2.set_ylabel("theta1dot (rad/s)")
    fig.colorbar(sc, ax=[ax, ax2], label=("log10 " if log else "") + label, shrink=0.8)
    fig.suptitle(title)
    data = {
        "x0": x0,
        label: values,
        "exact": [o.exact for o in plan.optima],
        "speed": plan.speed,
        "step_time": plan.step_time,
        "bounded": plan.bounded,
    }
    return save_figure(fig, path, data)


def fig4_cost(plan, path: Path) -> Path:
    """Fig. 4: optimal initial states coloured by the cost E of (30)."""
    cost = np.array([o.cost if np.isfinite(o.cost) else 1.0 for o in plan.optima])
    mode = "bounded" if plan.bounded else "unbounded"
    return _scatter(plan, cost, "cost E", f"Fig. 4: optima by cost ({mode})", path, True)


def fig5_energy(plan, path: Path) -> Path:
    """Fig. 5: optimal initial states (exact ones) coloured by the step's ankle energy."""
    energy = np.array([o.energy for o in plan.optima])
    mode = "bounded" if plan.bounded else "unbounded"
    return _scatter(
        plan, energy, "energy (N^2 m^2 s)", f"Fig. 5: optima by energy ({mode})", path, False
    )


def walk_figure(result, path: Path, title: str) -> Path:
    """Roll per step and the theta1 range per step of a walk; a walk that ended before its
    second step gets a note (its status and where it ended) instead of empty axes."""
    steps = result.steps
    k = np.arange(len(steps))
    roll = np.array([s.roll for s in steps])
    lo = np.array([s.theta1_min for s in steps])
    hi = np.array([s.theta1_max for s in steps])
    data = {"roll": roll, "theta1_min": lo, "theta1_max": hi, "status": result.status}
    if len(steps) < 2:
        message = getattr(result, "message", "") or ""
        note = (
            f"The walk ended with status '{result.status}' after {len(steps)} step(s)"
            + (f": {message}" if message else "")
            + "; no per-step curve to draw."
        )
        return note_figure(path, title, note, data)
    fig, (a1, a2) = subplots(1, 2, 9.6, 3.6)
    a1.plot(k, roll, ".-")
    a1.set_xlabel("step k (-)")
    a1.set_ylabel("roll per step (rad)")
    a2.fill_between(k, lo, hi, alpha=0.4)
    lims = result.summary.get("sole_limits", [np.nan, np.nan])
    a2.axhline(lims[0], color="r", lw=0.8)
    a2.axhline(lims[1], color="r", lw=0.8)
    a2.set_xlabel("step k (-)")
    a2.set_ylabel("theta1 range (rad)")
    fig.suptitle(title)
    return save_figure(fig, path, data)
