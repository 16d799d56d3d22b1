"""The paper's Fig. 8 (biped Q-bar vs T_set) and Fig. 7 (energy over a few steps)."""

from __future__ import annotations

from pathlib import Path

from ballwalk_sim.plots import new_figure, save_figure
from ballwalk_sim.theory import semicircular_biped_energy as sb_energy
from ballwalk_sim.theory import semicircular_biped_reference as ref


def _series(rows: list[dict], extras: list[dict], key: str, source: str = "rows"):
    xs, ys = [], []
    for r, e in zip(rows, extras):
        v = r.get(key) if source == "rows" else e.get(key)
        if v is not None:
            xs.append(r["tset"])
            ys.append(v)
    return xs, ys


def plot_fig8(rows: list[dict], extras: list[dict], path: Path) -> Path:
    """Q-bar vs T_set: analytic (33) with both inertias, LTI and nonlinear finite differences
    and (34)-(35), MuJoCo finite differences."""
    fig, ax = new_figure()
    styles = [
        ("qbar_analytic", "rows", "analytic (33), I' = 1^T M(alpha) 1", dict(color="k", lw=1.8)),
        (
            "qbar_analytic_linear_inertia",
            "rows",
            "analytic (33), 1^T M0 1",
            dict(color="0.4", lw=1.2, ls=":"),
        ),
        ("qbar_linear", "rows", "LTI + switching, finite diff.", dict(color="C0", ls="--")),
        ("qbar_nonlinear", "rows", "nonlinear (36), finite diff.", dict(color="C1", ls="-.")),
        (
            "qbar34_linear",
            "extras",
            "LTI + switching, (34)-(35)",
            dict(color="C0", ls="none", marker="x"),
        ),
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
    data = {}
    for key, src, label, st in styles:
        xs, ys = _series(rows, extras, key, src)
        data[key] = {"tset": xs, "value": ys}
        if xs:
            ax.plot(xs, ys, label=label, **st)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("T_set (s)")
    ax.set_ylabel("Q-bar (-)")
    ax.set_title("Fig. 8: Q-bar vs T_set (semicircular-foot biped)")
    ax.legend(fontsize=7)
    return save_figure(fig, path, data)


def plot_fig7(p, tset: float, path: Path, steps: int = 4) -> Path:
    """Total mechanical energy of the nonlinear model and E(x) (8) of the linearized model over
    a few steps from each model's own fixed point (level ground, T_set = tset)."""

    fig, ax = new_figure()
    data = {"tset": tset}
    for model, label, st in (
        ("nonlinear", "nonlinear model (36)", dict(color="C1")),
        ("linear", "linearized model, E(x) (8)", dict(color="C0", ls="--")),
    ):
        guess = sb_energy.predict(p, tset, "paper" if model == "nonlinear" else "linear").vminus_eq
        r = ref.reference(p, tset, model, v_guess=guess)
        if not r.valid:
            continue
        tr = ref.energy_trace(p, tset, r.vminus_eq, steps, model)
        data[model] = tr
        ax.plot(tr["time"], tr["energy"], label=label, **st)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("energy (J)")
    ax.set_title(f"Fig. 7: mechanical energy, T_set = {tset:g} s, alpha = {p.alpha:g} rad")
    ax.legend(fontsize=8)
    return save_figure(fig, path, data)
