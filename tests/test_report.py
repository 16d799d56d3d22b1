"""`ballwalk validate`: report files from the actual runs, failure isolation, HTML in Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import report_toy

from ballwalk_sim import report, report_pages, walkers
from ballwalk_sim.cli import main

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = Path(__file__).parent / "artifacts"
ROW_KEYS = {
    "walker",
    "quantity",
    "predicted",
    "measured",
    "rel_error",
    "abs_error",
    "tolerance",
    "tolerance_kind",
    "passed",
    "unit",
    "source",
}


def _broken_walker() -> types.ModuleType:
    mod = types.ModuleType("broken_walker")
    mod.NAME = "broken"

    def validate(out_dir, quick):
        raise ZeroDivisionError("broken on purpose")

    mod.validate = validate
    mod.register_cli = lambda commands: None
    return mod


@pytest.fixture(scope="module")
def registry():
    mp = pytest.MonkeyPatch()
    fake = {"broken": _broken_walker(), report_toy.NAME: report_toy}
    mp.setattr(walkers, "available", lambda: dict(fake))
    yield fake
    mp.undo()


@pytest.fixture(scope="module")
def quick_report(registry, tmp_path_factory):
    out = tmp_path_factory.mktemp("validate")
    rep = report.validate_all(out, quick=True)
    return out, rep, json.loads((out / "summary.json").read_text())


def test_summary_rows_from_the_runs(quick_report):
    _out, _rep, summary = quick_report
    rows = {r["quantity"]: r for r in summary["rows"]}
    assert set(rows) == {
        "period",
        "period (small angle)",
        "period: elliptic K vs quadrature",
        "length",
    }
    for r in summary["rows"]:
        assert ROW_KEYS <= set(r)
    exact = rows["period"]
    assert exact["passed"] is True and exact["rel_error"] < 1e-4
    # the measurement is MuJoCo's, and the elliptic-integral period is right to ~1e-9
    assert exact["measured"] == pytest.approx(exact["predicted"], rel=1e-7)
    small = rows["period (small angle)"]
    assert small["passed"] is False and 0.015 < small["rel_error"] < 0.03
    assert rows["length"]["passed"] is None
    # the headline counts MuJoCo against a prediction only; the theory self-check and the
    # reported figure are counted apart
    assert summary["headline_kind"] == "mujoco-vs-prediction"
    assert (summary["confirmed"], summary["checked"], summary["not_confirmed"]) == (1, 2, 1)
    kinds = summary["by_kind"]
    assert kinds["theory-vs-theory"] == {
        "rows": 1,
        "checked": 1,
        "confirmed": 1,
        "not_confirmed": 0,
    }
    assert kinds["reported"]["rows"] == summary["reported"] == 1
    assert [rows[q]["kind"] for q in ("period", "period: elliptic K vs quadrature", "length")] == [
        "mujoco-vs-prediction",
        "theory-vs-theory",
        "reported",
    ]
    # the two period predictions agree with each other to quadrature accuracy
    quad = rows["period: elliptic K vs quadrature"]
    assert quad["rel_error"] < 1e-10
    # each row links its figure and a data file inside the report folder
    assert rows["period"]["figure"] == "toy-pendulum/angle.png"
    assert rows["period"]["data"] == "toy-pendulum/angle.json"
    assert rows["length"]["figure"] is None and rows["length"]["data"] == "toy-pendulum/toy.json"
    toy = next(w for w in summary["walkers"] if w["walker"] == report_toy.NAME)
    assert toy["key_figure"] == "toy-pendulum/angle.png"
    assert toy["by_kind"]["mujoco-vs-prediction"]["not_confirmed"] == 1
    assert summary["quick"] is True and summary["wall_s"] > 0
    assert 0 < summary["render_fraction"] < 1 and summary["render_frames"] > 0


def test_failing_walker_recorded_not_fatal(quick_report):
    out, _rep, summary = quick_report
    by = {w["walker"]: w for w in summary["walkers"]}
    assert by["broken"]["status"] == "error"
    assert "ZeroDivisionError: broken on purpose" in by["broken"]["error"]
    assert by[report_toy.NAME]["status"] == "ok"
    html = (out / "index.html").read_text()
    assert "broken: validate() failed" in html
    assert "broken: validate() failed" in (out / "summary.md").read_text()


def test_first_screen_verdict_and_files(quick_report):
    out, _rep, summary = quick_report
    html = (out / "index.html").read_text()
    verdict = re.search(r"<p id='verdict'>(.*?)</p>", html).group(1)
    assert "MuJoCo confirmed 1 of 2 predictions" in verdict and "wall time" in verdict
    assert "Theory vs theory" in verdict and "1 of 1 agree" in verdict
    # the walker's card comes before any table: verdict with numbers, figure, video and the
    # not-confirmed row with how far off it is and its cause
    head = html[: html.index("<table")]
    card = re.search(r"<section class='card bad' id='card-toy-pendulum'>(.*?)</section>", head)
    assert card, head[:2000]
    card = card.group(1)
    assert "MuJoCo confirmed 1 of 2 predictions" in card and "contradicted 1" in card
    assert "src='toy-pendulum/angle.png'" in card and "<video" in card
    assert "period (small angle)" in card and "x tolerance" in card and "Cause:" in card
    # the full tables are folded, each row links its figure and data
    assert re.search(r"<details id='rows-toy-pendulum'><summary>", html)
    assert "<a href='toy-pendulum/angle.png'>fig</a>" in html
    assert "<a href='toy-pendulum/toy.json'>json</a>" in html
    toy = next(w for w in summary["walkers"] if w["walker"] == report_toy.NAME)
    assert toy["videos"] and (out / toy["videos"][0]).stat().st_size > 1000
    assert all((out / f).is_file() for f in toy["figures"])
    assert (out / "overview.png").is_file() and (out / "overview.json").is_file()
    md = (out / "summary.md").read_text()
    assert md.startswith("# ballwalk validate") and "| period |" in md


def test_parameter_change_changes_the_row(registry, quick_report, tmp_path, monkeypatch):
    _, _, before = quick_report
    monkeypatch.setattr(report_toy, "VALIDATE_PARAMS", {"length": 0.6})
    report.validate_all(tmp_path, quick=True, only=[report_toy.NAME], video=False)
    after = json.loads((tmp_path / "summary.json").read_text())
    old = {r["quantity"]: r for r in before["rows"]}
    new = {r["quantity"]: r for r in after["rows"]}
    assert new["length"]["measured"] == pytest.approx(0.6)
    # a shorter pendulum swings faster; prediction and MuJoCo both move, and still agree
    assert new["period"]["measured"] < 0.85 * old["period"]["measured"]
    assert new["period"]["predicted"] < 0.85 * old["period"]["predicted"]
    assert new["period"]["passed"] is True


def test_walker_video_gets_a_poster(registry, tmp_path, monkeypatch):
    monkeypatch.setattr(report_toy, "OWN_VIDEO", True)
    rep = report.validate_all(tmp_path, quick=True, only=[report_toy.NAME])
    (outcome,) = rep.outcomes
    assert [Path(v).name for v in outcome.section.videos] == ["own.mp4"]  # not re-rendered
    assert Path(next(iter(outcome.posters.values()))).is_file()
    html = (tmp_path / "index.html").read_text()
    assert "poster='toy-pendulum/own.poster.png'" in html


def test_cli_json_stdout_clean(registry, tmp_path, capsys):
    rc = main(
        [
            "validate",
            "--quick",
            "--out",
            str(tmp_path),
            "--walker",
            report_toy.NAME,
            "--no-video",
            "--json",
        ]
    )
    assert rc == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)  # stdout is exactly one JSON object
    assert summary["checked"] == 2 and summary["walkers"][0]["videos"] == []
    assert "[validate]" in captured.err
    assert main(["validate", "--out", str(tmp_path), "--walker", "nope"]) == 2
    assert "unknown walker" in capsys.readouterr().err


def test_cli_terminal_line_counts_mujoco_apart(registry, tmp_path, capsys):
    argv = ["validate", "--quick", "--out", str(tmp_path), "--walker", report_toy.NAME]
    assert main([*argv, "--no-video"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[0]
    assert line.startswith("validate: MuJoCo confirmed 1 of 2 predictions"), line
    assert "Theory vs theory" in line and "1 of 1 agree" in line
    md = (tmp_path / "summary.md").read_text()
    assert "MuJoCo confirmed 1 of 2 predictions" in md
    assert "| MuJoCo vs prediction | 2 | 2 | 1 | 1 |" in md
    assert "| theory vs theory | 1 | 1 | 1 | 0 |" in md


def test_cli_exit_1_when_a_walker_crashes(registry, tmp_path, capsys):
    rc = main(["validate", "--quick", "--out", str(tmp_path), "--walker", "broken"])
    assert rc == 1
    assert "broken failed" in capsys.readouterr().out


def test_markdown_notes():
    out = report_pages.markdown_to_html(
        "# Head\n\nsome **bold** `x<1`\n\n- a\n- b\n\n|q|v|\n|-|-|\n|1|2|"
    )
    assert "<h3>Head</h3>" in out and "<b>bold</b>" in out and "<code>x&lt;1</code>" in out
    assert "<ul><li>a</li><li>b</li></ul>" in out
    assert "<table><tr><td>q</td><td>v</td></tr><tr><td>1</td><td>2</td></tr></table>" in out


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="chromium not installed")
def test_report_in_headless_chromium(quick_report, tmp_path):
    """Chromium (DevTools pipe) loads index.html: every image decodes, every video plays in its
    own decoder, nothing fails to load; the walker card's verdict, figure and video are on the
    1280x800 first screen; screenshots of it and of each card are kept in tests/artifacts."""
    from ballwalk_sim import report_browser

    out, _, _ = quick_report
    ARTIFACTS.mkdir(exist_ok=True)
    with report_browser.Chromium() as browser:
        check = browser.check_page(out / "index.html", ARTIFACTS / "validate_report")
        # a missing image and a missing video prove the checks can fail
        probe = out / "probe.html"
        probe.write_text(
            (out / "index.html")
            .read_text()
            .replace(
                "</body>",
                "<img src='missing.png'><video><source src='missing.mp4' type='video/mp4'>"
                "</video></body>",
            )
        )
        planted = browser.check_page(probe)
    assert check.problems() == [], check.to_dict()
    assert len(check.images) >= 3 and len(check.videos) >= 1
    assert all(v["duration"] > 1.0 and v["played"] > 0 for v in check.videos), check.videos
    cards = {c["id"]: c for c in check.cards}
    assert set(cards) == {"card-broken", "card-toy-pendulum"}  # the failed walker has one too
    card = cards["card-toy-pendulum"]
    assert card["verdict_on_first_screen"] and card["figure_on_first_screen"]
    assert card["video_on_first_screen"], card
    assert check.first_table_top > max(c["y"] + c["height"] for c in check.cards)
    shots = {p.name: p for p in check.screenshots}
    assert set(shots) == {"first_screen.png", "card-broken.png", "card-toy-pendulum.png"}
    assert all(p.stat().st_size > 10_000 for p in shots.values())
    assert planted.broken_images == ["missing.png"]
    assert [Path(v).name for v in planted.unplayable_videos] == ["missing.mp4"]
    failed = sorted(Path(u.split()[0]).name for u in planted.failed_requests)
    assert failed == ["missing.mp4", "missing.png"], planted.failed_requests


def test_browser_check_errors_are_one_line(tmp_path):
    """No Chromium, or no report: a BrowserError naming it; the script exits 2, one line."""
    from ballwalk_sim import report_browser

    with pytest.raises(report_browser.BrowserError, match="no Chromium at /nonexistent"):
        report_browser.Chromium("/nonexistent/chromium")
    with pytest.raises(report_browser.BrowserError, match="no report at"):
        report_browser.check_report(tmp_path)
    script = Path(__file__).parents[1] / "scripts" / "check_report_in_chromium.py"
    done = subprocess.run(
        [sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "no report at" in done.stderr


def test_generic_plot_helpers(tmp_path):
    from ballwalk_sim import plots

    colors = plots.step_colors(6, last=2)
    assert colors[0] == "tab:red" and set(colors[-2:]) == {"tab:blue", "tab:green"}
    assert colors[1:4] == ["0.75"] * 3
    fig, ax = plots.new_figure()
    plots.plot_per_step(
        ax, {"linear": [0.2, 0.21], "MuJoCo": [0.19, None]}, target=0.2, ylabel="speed (rad/s)"
    )
    png = plots.save_figure(fig, tmp_path / "speed.png", {"speed": [0.2, 0.21]})
    assert png.stat().st_size > 1000
    assert json.loads(png.with_suffix(".json").read_text()) == {"speed": [0.2, 0.21]}
    csv = plots.save_csv(tmp_path / "d.csv", {"k": [1, 2], "v": [0.5, float("nan")]})
    assert csv.read_text().splitlines() == ["k,v", "1,0.5", "2,"]


SCRIPTS = [
    Path(__file__).parents[1] / "scripts" / f"{name}.py"
    for name in (
        "rollout_rimless_wheel",
        "rollout_biped",
        "rollout_ball_walker",
        "reproduce_asano",
        "reproduce_zheng_yamane",
        "make_readme_figures",
        "check_report_in_chromium",
        "walk_near_gait",
    )
]


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_scripts_run_help(script):
    """Every script parses its arguments and imports what it calls (no work with --help)."""
    done = subprocess.run(
        [sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-1500:]
    assert "usage:" in done.stdout


def test_report_without_gl_writes_everything_else(registry, tmp_path, monkeypatch, capsys):
    from ballwalk_sim import glselect, render

    def unavailable():
        raise render.RenderUnavailable(glselect.HOW_TO_GET_ONE)

    monkeypatch.setattr(render.scene, "headless_context_class", unavailable)
    rep = report.validate_all(tmp_path, quick=True, only=[report_toy.NAME])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["checked"] == 2 and summary["walkers"][0]["videos"] == []
    assert "apt-get install" in summary["walkers"][0]["video_note"]
    assert (tmp_path / "index.html").is_file() and rep.outcomes[0].section.figures
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if "apt-get" in ln]
    assert len(warnings) == 1


def test_walker_picks_its_video_scenario(registry, tmp_path, monkeypatch):
    from ballwalk_sim.sim.scenario import Scenario

    picked = []

    def video_scenario(quick):
        picked.append(quick)
        return Scenario(walker=report_toy.NAME, steps=1)

    monkeypatch.setattr(report_toy, "video_scenario", video_scenario, raising=False)
    rep = report.validate_all(tmp_path, quick=True, only=[report_toy.NAME])
    assert picked == [True]
    run = json.loads((tmp_path / report_toy.NAME / "video_run" / "scenario.json").read_text())
    assert run["steps"] == 1 and rep.outcomes[0].section.videos


def test_trace_phase_portrait_from_a_run(tmp_path):
    """One curve per step (zero crossings of the toy), rate by finite differences ~ exact."""
    import numpy as np

    from ballwalk_sim import plots
    from ballwalk_sim.sim.scenario import Scenario

    scenario = Scenario(walker=report_toy.NAME, steps=3)
    result = report_toy.run_scenario(scenario, record_trace=True)
    model = report_toy.make_plant(scenario).model
    png = plots.trace_phase_portrait(
        model, result.trace, "hinge", tmp_path / "pp.png", rezero=False
    )
    data = json.loads(png.with_suffix(".json").read_text())
    assert [s["step"] for s in data["steps"]] == [0, 1, 2]  # the run ends at the 3rd crossing
    # energy: qdot^2 = 2 omega0^2 (cos q - cos q0), omega0 from the small-angle period
    _, small = report_toy.predicted_period(model, report_toy.THETA0)
    omega0 = 2 * np.pi / small
    q = np.array(data["steps"][1]["q"])
    qd = np.array(data["steps"][1]["qdot"])
    expected = np.sqrt(2 * omega0**2 * (np.cos(q) - np.cos(report_toy.THETA0)))
    inner = slice(1, -1)  # one-sided differences at the ends
    assert np.max(np.abs(np.abs(qd[inner]) - expected[inner])) < 0.02 * expected.max()


def test_embed_inlines_the_pngs(registry, tmp_path):
    import base64

    report.validate_all(tmp_path, quick=True, only=[report_toy.NAME], embed=True)
    page = (tmp_path / "index.html").read_text()
    uris = re.findall(r"(?:src|poster)='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)
    assert len(uris) >= 3  # overview, the angle figure, the video poster
    assert all(base64.b64decode(u)[:8] == b"\x89PNG\r\n\x1a\n" for u in uris)
    assert "<img class='fig' src='toy-pendulum/" not in page


def test_swing_mass_goes_only_to_a_walker_that_takes_it(tmp_path, monkeypatch):
    """``validate --swing-mass`` (the ball walker's option) reaches a walker whose validate has
    a swing_mass parameter and no other (the toy runs as without it)."""
    seen: list[str] = []
    taker = types.ModuleType("taker_walker")
    taker.NAME = "taker"

    def validate(out_dir, quick, swing_mass="none"):
        seen.append(swing_mass)
        raise ZeroDivisionError("stop here")

    taker.validate = validate
    taker.register_cli = lambda commands: None
    monkeypatch.setattr(walkers, "available", lambda: {"taker": taker, report_toy.NAME: report_toy})
    rep = report.validate_all(tmp_path, quick=True, video=False, swing_mass="lumped")
    assert seen == ["lumped"]
    by = {o.name: o for o in rep.outcomes}
    assert by[report_toy.NAME].error is None and by["taker"].error is not None
