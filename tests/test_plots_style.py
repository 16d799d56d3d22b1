"""Figures that read (plots/style.py): no offset notation, a unit on every axis, no empty axes
(a run that ended early gets a note figure), one style; the validate figures pass the checks."""

from __future__ import annotations

import json
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from ballwalk_sim import plots
from ballwalk_sim.plots import style
from ballwalk_sim.plots.ball_walker import fig4_cost, fig5_energy, walk_figure
from ballwalk_sim.plots.ball_walker_mujoco import plot_runs
from ballwalk_sim.plots.biped import plot_fig8
from ballwalk_sim.plots.rimless_wheel import plot_fig4, plot_fig5
from ballwalk_sim.theory.ball_walker.linear_walk import LinearStepRecord


@pytest.fixture
def strict():
    """Any FigureWarning fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", style.FigureWarning)
        yield


def test_no_offset_notation_on_a_tiny_range():
    """y = 0.1000091 +- 1e-8 (issue 14's '1e-8+1.00009e-1'): the ticks carry the values."""
    fig, ax = plots.new_figure()
    y = 0.1000091 + 1e-8 * np.sin(np.linspace(0, 6, 50))
    ax.plot(np.arange(50), y)
    ax.set_xlabel("step k (-)")
    ax.set_ylabel("roll per step (rad)")
    assert style.problems(fig) == []
    assert ax.yaxis.get_offset_text().get_text() == ""
    labels = [t.get_text().replace("\u2212", "-") for t in ax.get_yticklabels()]
    assert all(lab.startswith("0.10000") for lab in labels if lab), labels
    plots.plt.close(fig)


def test_save_figure_warns_about_a_forced_offset(tmp_path):
    """The offset check after savefig sees the offset a figure asked for itself."""
    fig, ax = plots.new_figure()
    ax.plot(np.arange(50), 0.1000091 + 1e-8 * np.sin(np.linspace(0, 6, 50)))
    ax.ticklabel_format(axis="y", useOffset=True)
    ax.set_xlabel("step k (-)")
    ax.set_ylabel("roll per step (rad)")
    with pytest.warns(style.FigureWarning, match="y axis uses an offset"):
        plots.save_figure(fig, tmp_path / "offset.png", {})
    assert (tmp_path / "offset.png").is_file()  # saved all the same


def test_problems_name_what_does_not_read():
    fig, (a, b, c) = plots.subplots(1, 3)
    a.plot([0.0], [1.0], "o")  # one point: a walk that fell in step 0
    a.set_xlabel("step k (-)")
    a.set_ylabel("roll (rad)")
    b.plot([0, 1, 2], [1, 2, 3])
    b.set_xlabel("time")  # no unit
    b.set_ylabel("speed (rad/s)")
    c.axhline(0.5)  # a reference line alone is not data
    c.set_xlabel("x (m)")
    c.set_ylabel("y (m)")
    c.set_title("only a line")
    found = style.problems(fig)
    assert found == [
        "roll (rad): fewer than two data points (empty axes)",
        "speed (rad/s): x axis 'time' has no unit in (...) or [...]",
        "only a line: fewer than two data points (empty axes)",
    ], found
    with pytest.warns(style.FigureWarning) as caught:
        style.warn_problems(fig, "bad.png")
    assert [str(w.message) for w in caught] == [f"figure bad.png: {p}" for p in found]
    plots.plt.close(fig)


def test_inner_panel_of_a_shared_axis_needs_no_unit():
    """The upper panel of a sharex pair shows no x tick labels: its unit is the lower panel's.
    An unlabelled axis that does show ticks still needs one."""
    fig, (top, bottom) = plots.subplots(2, 1, sharex=True)
    for ax in (top, bottom):
        ax.plot([0, 1, 2], [1, 2, 3])
        ax.set_ylabel("rate (-)")
    bottom.set_xlabel("sigma (N m)")
    assert style.problems(fig) == []
    bottom.set_xlabel("")
    assert style.problems(fig) == ["rate (-): x axis '' has no unit in (...) or [...]"]
    plots.plt.close(fig)


def test_one_style_for_every_figure():
    assert plots.matplotlib.rcParams["axes.formatter.useoffset"] is False
    fig, ax = plots.new_figure()
    assert fig.dpi == style.RC["figure.dpi"] and ax.xaxis._major_tick_kw.get("gridOn", True)
    plots.plt.close(fig)


def _walk(n: int, status: str = "ok"):
    steps = [LinearStepRecord(0.1, np.zeros(8), -0.1, 0.12) for _ in range(n)]
    return SimpleNamespace(
        steps=steps,
        status=status,
        message="contact point off the sole" if n < 2 else "",
        summary={"sole_limits": [-0.2, 0.25]},
    )


def test_walk_that_ended_early_gets_a_note(tmp_path, strict):
    png = walk_figure(_walk(1, "fall"), tmp_path / "walk.png", "case (a) bounded")
    data = json.loads(png.with_suffix(".json").read_text())
    assert (
        data["status"] == "fall" and "after 1 step(s): contact point off the sole" in (data["note"])
    )
    assert walk_figure(_walk(5), tmp_path / "walk5.png", "nominal").is_file()
    assert "note" not in json.loads((tmp_path / "walk5.json").read_text())


def _run(label: str, swing: str, n: int, status: str) -> dict:
    steps = [{"roll": 0.1 + 1e-5 * k, "x_plus_error": 1e-3 * (k + 1)} for k in range(n)]
    return {
        "label": label,
        "swing": swing,
        "mujoco": {"steps": steps, "status": status} | ({"message": "why"} if n < 2 else {}),
        "linear": {"steps": steps, "status": "ok"},
    }


def test_mujoco_run_figures_never_empty(tmp_path, strict):
    runs = [
        _run("nominal", "kinematic", 10, "ok"),
        _run("bounded", "kinematic", 1, "fall"),
        _run("contact nominal", "contact", 0, "no_gait"),
    ]
    figs = plot_runs(runs, tmp_path)
    assert [f.name for f in figs] == [
        "mujoco_roll_contact.png",
        "mujoco_post_impact_contact.png",
        "mujoco_roll_kinematic.png",
        "mujoco_post_impact_kinematic.png",
    ]
    contact = json.loads((tmp_path / "mujoco_roll_contact.json").read_text())
    assert "contact nominal: MuJoCo no_gait after 0 step(s) (why)" in contact["note"]
    kin = json.loads((tmp_path / "mujoco_roll_kinematic.json").read_text())
    assert kin["short"] == ["bounded: MuJoCo fall after 1 step(s) (why), no curve"]


def test_paper_figures_read(tmp_path, strict):
    tsets = [0.4, 0.7, 1.0]
    rows = [
        {
            "tset": t,
            "qbar_analytic": 0.5 - t / 2,
            "qbar_linear": 0.5 - t / 2,
            "qbar_nonlinear": 0.49 - t / 2,
            "qbar_mujoco": 0.48 - t / 2,
            "qbar_analytic_linear_inertia": 0.5 - t / 2,
            "vminus_eq_analytic": 1 + t,
            "vminus_eq_linear": 1 + t,
            "vminus_eq_nonlinear": 1 + t,
            "vminus_eq_mujoco": 1.01 + t,
        }
        for t in tsets
    ]
    extras = [{"qbar34_linear": 0.5 - t / 2, "qbar34_mujoco": 0.47 - t / 2} for t in tsets]
    for fn in (plot_fig4, plot_fig5, plot_fig8):
        assert fn(rows, extras, tmp_path / f"{fn.__name__}.png").is_file()
    rng = np.random.default_rng(0)
    optima = [
        SimpleNamespace(x0=rng.normal(size=6), cost=10.0 ** -rng.uniform(4, 14), energy=e)
        for e in rng.uniform(1, 5, 12)
    ]
    for o in optima:
        o.exact = o.cost < 1e-10
    plan = SimpleNamespace(optima=optima, speed=0.2, step_time=0.5, bounded=False)
    assert fig4_cost(plan, tmp_path / "fig4.png").is_file()
    assert fig5_energy(plan, tmp_path / "fig5.png").is_file()
    rows = [
        {"walker": "w", "quantity": "a", "error_over_tolerance": 0.3, "passed": True},
        {"walker": "w", "quantity": "b", "error_over_tolerance": 3.0, "passed": False},
    ]
    assert plots.error_overview(rows, tmp_path / "overview.png").is_file()
