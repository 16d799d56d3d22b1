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
    assert set(rows) == {"period", "period (small angle)", "length"}
    for r in summary["rows"]:
        assert ROW_KEYS <= set(r)
    exact = rows["period"]
    assert exact["passed"] is True and exact["rel_error"] < 1e-4
    # the measurement is MuJoCo's, and the elliptic-integral period is right to ~1e-9
    assert exact["measured"] == pytest.approx(exact["predicted"], rel=1e-7)
    small = rows["period (small angle)"]
    assert small["passed"] is False and 0.015 < small["rel_error"] < 0.03
    assert rows["length"]["passed"] is None
    assert (summary["confirmed"], summary["checked"], summary["not_confirmed"]) == (1, 2, 1)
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
    assert "confirmed 1 of 2" in verdict and "wall time" in verdict
    # the not-confirmed prediction is named with how far off it is, before the table
    head = html[: html.index("<table id='summary'>")]
    assert "period (small angle)" in head and "x tolerance" in head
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


_MARK_BROKEN = """
<script>
window.addEventListener('load', () => {
  const bad = [...document.images].filter(i => !(i.complete && i.naturalWidth > 0))
    .map(i => i.getAttribute('src'));
  const p = document.createElement('pre');
  p.id = 'broken-images';
  p.textContent = JSON.stringify({bad: bad, total: document.images.length,
    table: !!document.querySelector('table#summary tr td')});
  document.body.appendChild(p);
});
</script>
"""


def _chromium(args: list[str], user_dir: Path) -> subprocess.CompletedProcess:
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={user_dir}",
        *args,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="chromium not installed")
def test_index_html_in_headless_chromium(quick_report, tmp_path):
    """Every image of index.html loads (checked in the browser) and the summary table exists."""
    out, _, _ = quick_report
    probe = out / "probe.html"
    page = (out / "index.html").read_text()
    # a deliberately broken image proves the check can fail
    page = page.replace("</body>", "<img id='x' src='missing.png'>" + _MARK_BROKEN + "</body>")
    probe.write_text(page)
    done = _chromium(
        ["--virtual-time-budget=10000", "--dump-dom", probe.as_uri()], tmp_path / "chrome1"
    )
    found = re.search(r"<pre id=\"broken-images\">(.*?)</pre>", done.stdout, re.S)
    assert found, done.stderr[-2000:]
    state = json.loads(found.group(1))
    assert state["bad"] == ["missing.png"], state  # only the planted one is broken
    assert state["total"] >= 3 and state["table"] is True
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "validate_report.png"
    done = _chromium(
        ["--window-size=1280,1600", f"--screenshot={shot}", (out / "index.html").as_uri()],
        tmp_path / "chrome2",
    )
    assert shot.is_file() and shot.stat().st_size > 10_000, done.stderr[-2000:]


def test_generic_plot_helpers(tmp_path):
    from ballwalk_sim import plots

    colors = plots.step_colors(6, last=2)
    assert colors[0] == "tab:red" and set(colors[-2:]) == {"tab:blue", "tab:green"}
    assert colors[1:4] == ["0.75"] * 3
    fig, ax = plots.new_figure()
    plots.plot_per_step(ax, {"linear": [0.2, 0.21], "MuJoCo": [0.19, None]}, target=0.2)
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
