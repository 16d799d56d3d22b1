"""The paper's Fig. 4 (Q-bar vs T_set) and Fig. 5 (pre-impact speed vs T_set), all sources."""

from __future__ import annotations

from pathlib import Path

from ballwalk_sim.plots import new_figure, save_figure


def _series(rows: list[dict], extras: list[dict], key: str, source: str = "rows"):
    xs, ys = [], []
    for r, e in zip(rows, extras):
        v = r.get(key) if source == "rows" else e.get(key)
        if v is not None:
            xs.append(r["tset"])
            ys.append(v)
    return xs, ys


def plot_fig4(rows: list[dict], extras: list[dict], path: Path) -> Path:
    """Q-bar vs T_set: analytic (33), linear/nonlinear finite differences and (34)-(35), MuJoCo."""
    fig, ax = new_figure()
    data = {}
    styles = [
        ("qbar_analytic", "rows", "analytic (33)", dict(color="k", lw=1.8)),
        ("qbar_linear", "rows", "linear (13), finite diff.", dict(color="C0", ls="--")),
        (
            "qbar_nonlinear",
            "rows",
            "nonlinear (1), MJCF geometry, finite diff.",
            dict(color="C1", ls="-."),
        ),
        ("qbar34_linear", "extras", "linear, (34)-(35)", dict(color="C0", ls="none", marker="x")),
        (
            "qbar34_nonlinear",
            "extras",
            "nonlinear, (34)-(35)",
            dict(color="C1", ls="none", marker="+"),
        ),
        ("qbar_mujoco", "rows", "MuJoCo, finite diff.", dict(color="C3", ls="none", marker="o")),
        (
            "qbar34_mujoco",
            "extras",
            "MuJoCo, (34)-(35)",
            dict(color="C3", ls="none", marker="s", mfc="none"),
        ),
    ]
    for key, src, label, st in styles:
        xs, ys = _series(rows, extras, key, src)
        data[key] = {"tset": xs, "value": ys}
        if xs:
            ax.plot(xs, ys, label=label, **st)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("T_set (s)")
    ax.set_ylabel("Q-bar (-)")
    ax.set_title("Fig. 4: Q-bar vs T_set (rimless wheel with torso)")
    ax.legend(fontsize=7)
    return save_figure(fig, path, data)


def plot_fig5(rows: list[dict], extras: list[dict], path: Path) -> Path:
    """Equilibrium pre-impact speed vs T_set: analytic (22), linear, nonlinear, MuJoCo."""
    fig, ax = new_figure()
    data = {}
    styles = [
        ("vminus_eq_analytic", "analytic (22)", dict(color="k", lw=1.8)),
        ("vminus_eq_linear", "linear (13)", dict(color="C0", ls="--")),
        ("vminus_eq_nonlinear", "nonlinear (1), MJCF geometry", dict(color="C1", ls="-.")),
        ("vminus_eq_mujoco", "MuJoCo", dict(color="C3", ls="none", marker="o")),
    ]
    for key, label, st in styles:
        xs, ys = _series(rows, extras, key)
        data[key] = {"tset": xs, "value": ys}
        if xs:
            ax.plot(xs, ys, label=label, **st)
    ax.set_xlabel("T_set (s)")
    ax.set_ylabel("pre-impact speed (rad/s)")
    ax.set_title("Fig. 5: equilibrium pre-impact speed vs T_set")
    ax.legend(fontsize=7)
    return save_figure(fig, path, data)
