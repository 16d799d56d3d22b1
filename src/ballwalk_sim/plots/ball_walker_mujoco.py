"""Figures of the MuJoCo ball-walker validation: per-step roll and theta1 range, MuJoCo against
the linear model, and the post-impact state error to the plan."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ballwalk_sim.plots import new_figure, note_figure, save_figure


def _series(steps: list[dict[str, Any]], key: str) -> list[float | None]:
    return [s.get(key) for s in steps]


def _note_short(run: dict[str, Any], why: bool = True) -> str:
    """'label: MuJoCo fall after 1 step(s) (why), no curve' for a run too short to draw
    (``why``: with the run's message; the legend leaves it out, the data and notes keep it)."""
    mj = run["mujoco"]
    reason = f" ({mj['message']})" if why and mj.get("message") else ""
    n = len(mj["steps"])
    return f"{run['label']}: MuJoCo {mj['status']} after {n} step(s){reason}, no curve"


def plot_runs(runs: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """One PNG per swing mode (roll per step and theta1 range, MuJoCo solid, linear dashed)
    and one of the post-impact error to the plan's x0; each with its data as JSON. A run with
    fewer than two steps is named in the legend without a curve; a mode where no run has two
    steps gets a note figure instead of empty axes."""
    out_dir = Path(out_dir)
    figures: list[Path] = []
    for swing in sorted({r["swing"] for r in runs}):
        sel = [r for r in runs if r["swing"] == swing]
        walked = [r for r in sel if len(r["mujoco"]["steps"]) >= 2]
        too_short = [r for r in sel if len(r["mujoco"]["steps"]) < 2]
        short = [_note_short(r) for r in too_short]
        in_legend = [_note_short(r, why=False) for r in too_short]
        variants = ", ".join(sorted({str(r.get("variant", "paper")) for r in sel}))
        speeds = ", ".join(f"{v:g}" for v in sorted({r["speed"] for r in sel if "speed" in r}))
        title = f"ball walker ({variants}; plan {speeds} rad/s), {swing} swing"
        if not walked:
            data = {"runs": [r["label"] for r in sel], "short": short}
            note = "No MuJoCo run of this swing mode walked two steps: " + "; ".join(short)
            for name in ("roll", "post_impact"):
                figures.append(
                    note_figure(out_dir / f"mujoco_{name}_{swing}.png", title, note, data)
                )
            continue
        fig, ax = new_figure(7.5, 4.5)
        data: dict[str, Any] = {"short": short}
        for i, r in enumerate(walked):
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
        for text in in_legend:
            ax.plot([], [], " ", label=text)
        ax.set_xlabel("step k (-)")
        ax.set_ylabel("cylinder roll per step (rad)")
        ax.set_title(f"{title}\nMuJoCo (solid) vs linear model (dashed)")
        ax.legend(fontsize=6, loc="best")
        figures.append(save_figure(fig, out_dir / f"mujoco_roll_{swing}.png", data))

        fig, ax = new_figure(7.5, 4.5)
        data = {"short": short}
        for i, r in enumerate(walked):
            err = _series(r["mujoco"]["steps"], "x_plus_error")
            ax.semilogy(
                range(len(err)),
                [e if e else None for e in err],
                "-",
                color=f"C{i % 10}",
                lw=1.2,
                label=r["label"],
            )
            data[r["label"]] = {"post_impact_error": err}
        for text in in_legend:
            ax.plot([], [], " ", label=text)
        ax.set_xlabel("step k (-)")
        ax.set_ylabel("max |x+ - x0*| (rad, rad/s)")
        ax.set_title(f"{title}\npost-impact state vs the plan's x0")
        ax.legend(fontsize=6, loc="best")
        figures.append(save_figure(fig, out_dir / f"mujoco_post_impact_{swing}.png", data))
    return figures
