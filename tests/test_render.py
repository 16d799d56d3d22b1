"""Offscreen rendering: headless frames of every walker, captions, videos, `ballwalk render`."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import mediapy
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import report_toy

from ballwalk_sim import glselect, render, walkers
from ballwalk_sim.cli import main
from ballwalk_sim.sim.result import Trace
from ballwalk_sim.sim.rundir import save_run
from ballwalk_sim.sim.scenario import Scenario

SMALL = render.RenderOptions(width=160, height=120, fps=10.0, hold_s=0.0)
REAL_WALKERS = list(walkers.available())


def _not_blank(img: np.ndarray) -> None:
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 10.0, "frame is (nearly) uniform"
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20, "too few colours"


def _moved(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.abs(a.astype(float) - b.astype(float))))


def test_frame_indices_pick_latest_sample_at_display_rate():
    t = np.arange(0, 1.0 + 1e-9, 0.01)  # 100 Hz trace, 1 s
    idx = render.frame_indices(t, fps=10)
    assert len(idx) == 11 and idx[0] == 0 and idx[-1] == 100
    assert np.all(np.diff(idx) == 10)
    slow = render.frame_indices(t, fps=10, speed=0.5)  # slow motion: twice the frames
    assert len(slow) == 21
    assert len(render.frame_indices(t, fps=10, max_seconds=0.5)) == 6


def test_video_ends_on_the_final_state_with_its_status(toy_run):
    _, result = toy_run
    opts = render.RenderOptions(fps=7.0).validated()
    idx, captions = render.trace_plan(result.trace, opts, render.Film("toy", "fall", 2))
    end = len(result.trace.time) - 1
    assert idx[-1] == end and idx.count(end) == 1 + round(0.5 * 7)
    assert captions[-1].endswith("fall") and "running" in captions[0]
    cut = render.trace_plan(
        result.trace, replace(opts, max_seconds=0.5), render.Film("toy", "fall", 2)
    )
    assert cut[0][-1] < end and "video ends here; run fall" in cut[1][-1]


def test_toy_frames_not_blank_and_moving(toy_registry, toy_run):
    scenario, result = toy_run
    frames = render.render_scenario_trace(
        toy_registry, scenario, result.trace, result.status, SMALL
    )
    assert frames.shape[1:] == (120, 160, 3)
    for f in (frames[0], frames[len(frames) // 2], frames[-1]):
        _not_blank(f)
    # the pendulum swings from +0.6 rad through 0: the picture changes
    assert _moved(frames[0], frames[len(frames) // 4]) > 1.0


def test_caption_drawn_and_optional(toy_registry, toy_run):
    scenario, result = toy_run
    short = Trace(result.trace.time[:2], result.trace.qpos[:2], result.trace.step_index[:2])
    with_cap = render.render_scenario_trace(toy_registry, scenario, short, "ok", SMALL)
    bare = render.render_scenario_trace(
        toy_registry,
        scenario,
        short,
        "ok",
        render.RenderOptions(160, 120, 10.0, caption=False, hold_s=0),
    )
    band = (slice(0, 12), slice(0, 80))  # the caption's top-left band
    assert _moved(with_cap[0][band], bare[0][band]) > 5.0
    rest = (slice(60, 120), slice(0, 160))
    assert _moved(with_cap[0][rest], bare[0][rest]) == 0.0


@pytest.mark.parametrize("name", REAL_WALKERS)
def test_walker_renders_headless_and_moves(name):
    """A short default rollout of each registered walker: frames not blank, the walker moves."""
    module = walkers.get(name)
    scenario = Scenario(walker=name, steps=2)
    result = module.run_scenario(scenario, record_trace=True)
    assert result.trace is not None and len(result.trace.time) >= 3
    trace = result.trace
    picks = [0, len(trace.time) // 2, len(trace.time) - 1]
    opts = render.RenderOptions(width=160, height=120, caption=False)
    plant = module.make_plant(scenario)
    frames = render.render_samples(plant, trace, picks, opts, track_body=module.TRACK_BODY)
    assert len(frames) == 3
    for f in frames:
        _not_blank(f)
    assert max(_moved(frames[0], frames[1]), _moved(frames[0], frames[2])) > 0.5


def test_mp4_and_gif_written_and_read_back(tmp_path, toy_registry, toy_run):
    scenario, result = toy_run
    frames = render.render_scenario_trace(
        toy_registry, scenario, result.trace, result.status, SMALL
    )
    mp4 = render.write_video(frames, tmp_path / "v.mp4", fps=10)
    back = mediapy.read_video(mp4)
    assert back.shape == frames.shape
    assert back.metadata.fps == pytest.approx(10.0)
    # lossy, but the same picture
    assert _moved(back[len(back) // 2], frames[len(frames) // 2]) < 8.0
    gif = render.write_video(frames[:5], tmp_path / "v.gif", fps=10)
    assert len(mediapy.read_video(gif)) == 5
    with pytest.raises(render.BallwalkError, match=r"\.webm, \.mp4 or \.gif"):
        render.write_video(frames, tmp_path / "v.avi")


def test_render_cli_renders_saved_run_without_simulating(
    tmp_path, toy_registry, toy_run, monkeypatch, capsys
):
    scenario, result = toy_run
    run_dir = save_run(tmp_path / "run", scenario, result)

    def no_sim(*a, **k):
        raise AssertionError("render must not re-simulate")

    monkeypatch.setattr(report_toy, "run_scenario", no_sim)
    out = tmp_path / "clip.mp4"
    rc = main(
        [
            "render",
            str(run_dir),
            "--out",
            str(out),
            "--width",
            "160",
            "--height",
            "120",
            "--fps",
            "12",
            "--still",
            str(tmp_path / "still.png"),
        ]
    )
    assert rc == 0 and out.is_file()
    video = mediapy.read_video(out)
    idx = render.frame_indices(result.trace.time, 12)
    # display-rate frames, the final sample if it falls between frames, the held last frame
    expected = len(idx) + int(idx[-1] != len(result.trace.time) - 1) + round(0.5 * 12)
    assert video.shape == (expected, 120, 160, 3)
    assert "wrote" in capsys.readouterr().out
    still = mediapy.read_image(tmp_path / "still.png")
    assert still.shape == (120, 160, 3)
    _not_blank(still)


def test_result_video_without_gl_writes_nothing_and_says_how(
    tmp_path, toy_registry, toy_run, monkeypatch, capsys
):
    scenario, result = toy_run

    def unavailable():
        raise render.RenderUnavailable(glselect.HOW_TO_GET_ONE)

    monkeypatch.setattr(render.scene, "headless_context_class", unavailable)
    assert render.render_result_video(toy_registry, scenario, result, tmp_path / "v.mp4") is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "apt-get install" in err[0]
    assert not (tmp_path / "v.mp4").exists()


def test_wants_rendering():
    assert glselect.wants_rendering(["render", "runs/x"])
    assert glselect.wants_rendering(["validate", "--quick"])
    assert glselect.wants_rendering(["rollout", "rimless-wheel", "--video", "a.mp4"])
    assert glselect.wants_rendering(["rollout", "biped", "--video=a.mp4"])
    assert not glselect.wants_rendering(["rollout", "biped", "--json"])
    assert not glselect.wants_rendering([])


def _clean_env(**extra: str) -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "BALLWALK_GL", "DISPLAY")
    }
    env.update(extra)
    return env


def test_cli_selects_headless_backend_before_mujoco_import():
    code = (
        "import sys; sys.argv = ['ballwalk', 'render', 'x']\n"
        "import ballwalk_sim.cli, os, mujoco\n"
        "from mujoco.rendering.classic import gl_context\n"
        "print(os.environ.get('MUJOCO_GL'), gl_context.GLContext.__module__)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout.split()
    assert out[0] in glselect.BACKENDS
    assert out[1] == f"mujoco.{out[0]}"


def test_late_mujoco_import_still_renders_headless(toy_registry, toy_run):
    """In this pytest process mujoco was imported before any selection: the swap makes it work."""
    cls = render.headless_context_class()
    assert cls.__module__.split(".")[1] in glselect.BACKENDS or os.environ.get("DISPLAY")


def test_no_gl_backend_is_one_line_and_exit_2(tmp_path, toy_run):
    scenario, result = toy_run
    run_dir = save_run(tmp_path / "run", scenario, result)
    code = (
        f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "import report_toy\n"
        "from ballwalk_sim import walkers\n"
        "walkers.available = lambda: {report_toy.NAME: report_toy}\n"
        "from ballwalk_sim.cli import main\n"
        f"sys.exit(main(['render', {str(run_dir)!r}]))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        env=_clean_env(BALLWALK_GL="none"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "apt-get install" in lines[0] and "libosmesa6" in lines[0]
