"""Figures of the MuJoCo ball-walker validation: per-step roll and theta1 range, MuJoCo against
the linear model, and the post-impact state error to the plan."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ballwalk_sim.plots import new_figure, save_figure


def _series(steps: list[dict[str, Any]], key: str) -> list[float | None]:
    return [s.get(key) for s in steps]


def plot_runs(runs: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """One PNG per swing mode (roll per step and theta1 range, MuJoCo solid, linear dashed)
    and one of the post-impact error to the plan's x0; each with its data as JSON."""
    out_dir = Path(out_dir)
    figures: list[Path] = []
    for swing in sorted({r["swing"] for r in runs}):
        sel = [r for r in runs if r["swing"] == swing]
        fig, ax = new_figure(7.5, 4.5)
        data: dict[str, Any] = {}
        for i, r in enumerate(sel):
            color = f"C{i % 10}"
            mj, lin = r["mujoco"]["steps"], r["linear"]["steps"]
            ax.plot(
                range(len(mj)),
                _series(mj, "roll"),
                "-",
                color=color,
                lw=1.2,
                label=f"{r['label']} (MuJoCo {r['mujoco']['status']})",
            )
            ax.plot(range(len(lin)), _series(lin, "roll"), "--", color=color, lw=0.9)
            data[r["label"]] = {
                "mujoco_roll": _series(mj, "roll"),
                "linear_roll": _series(lin, "roll"),
            }
        ax.set_xlabel("step")
        ax.set_ylabel("cylinder roll per step (rad)")
        ax.set_title(f"ball walker, {swing} swing: MuJoCo (solid) vs linear model (dashed)")
        ax.legend(fontsize=6, loc="best")
        figures.append(save_figure(fig, out_dir / f"mujoco_roll_{swing}.png", data))

        fig, ax = new_figure(7.5, 4.5)
        data = {}
        for i, r in enumerate(sel):
            mj = r["mujoco"]["steps"]
            err = _series(mj, "x_plus_error")
            ax.semilogy(
                range(len(err)),
                [e if e else None for e in err],
                "-",
                color=f"C{i % 10}",
                lw=1.2,
                label=r["label"],
            )
            data[r["label"]] = {"post_impact_error": err}
        ax.set_xlabel("step")
        ax.set_ylabel("max |x+ - x0*| (rad, rad/s)")
        ax.set_title(f"ball walker, {swing} swing: post-impact state vs the plan's x0")
        ax.legend(fontsize=6, loc="best")
        figures.append(save_figure(fig, out_dir / f"mujoco_post_impact_{swing}.png", data))
    return figures
