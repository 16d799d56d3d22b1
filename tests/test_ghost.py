"""The prediction ghost in videos: drawn where the prediction puts the walker, posed by the
prediction's state, captioned; the walkers' predictions against their own MuJoCo runs; WebM."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import mediapy
import mujoco
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import report_toy

from ballwalk_sim import render, walkers
from ballwalk_sim.cli import main
from ballwalk_sim.render.scene import GHOST_SHIFT
from ballwalk_sim.sim.prediction import Prediction
from ballwalk_sim.sim.result import Trace
from ballwalk_sim.sim.rundir import save_run
from ballwalk_sim.sim.scenario import Scenario

BARE = render.RenderOptions(160, 120, 10.0, caption=False, hold_s=0.0, markers=None)


def project(scene, point: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel (column, row) of a world point through the scene's (left) GL camera."""
    cam = scene.camera[0]
    forward, up = np.array(cam.forward), np.array(cam.up)
    right = np.cross(forward, up)
    v = np.asarray(point) - np.array(cam.pos)
    depth = v @ forward
    x, y = (v @ right) * cam.frustum_near / depth, (v @ up) * cam.frustum_near / depth
    # frustum_width 0: the viewport's aspect ratio sets it (mjr_render)
    half = cam.frustum_width or 0.5 * (cam.frustum_top - cam.frustum_bottom) * width / height
    col = (x - (cam.frustum_center - half)) / (2 * half) * width
    row = (cam.frustum_top - y) / (cam.frustum_top - cam.frustum_bottom) * height
    return np.array([col, row])


def _segment_distance(pixels: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    s = np.clip(((pixels - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(pixels - (a + s[:, None] * ab), axis=1)


def test_ghost_is_drawn_where_the_prediction_puts_the_walker(toy_run):
    """The pendulum at +0.6 rad, its ghost mirrored at -0.6 rad: the frame changes only along
    the ghost's rod and bob (projected through the scene's own camera)."""
    scenario, _ = toy_run
    model = report_toy.make_plant(scenario).model
    data = mujoco.MjData(model)
    data.qpos[0] = report_toy.THETA0
    mujoco.mj_forward(model, data)
    ghost = render.GhostLayer(model)
    ghost.pose(-data.qpos)
    with render.FrameRenderer(model, BARE) as fr:
        fr.frame_camera(data, model.body("bob").id)
        bare = fr.render(data).astype(int)
        with_ghost = fr.render(data, ghost=ghost).astype(int)
        scene = fr.scene
        shift = fr.towards_camera(GHOST_SHIFT)
        pivot = project(scene, ghost.data.xpos[model.body("arm").id] + shift, 160, 120)
        bob = project(scene, ghost.data.xpos[model.body("bob").id] + shift, 160, 120)
        real_bob = project(scene, data.xpos[model.body("bob").id], 160, 120)
        bob_px = np.linalg.norm(
            project(scene, ghost.data.xpos[model.body("bob").id] + shift + [0, 0, 0.1], 160, 120)
            - bob
        )
    # the projection is right: the real (red) bob is where it says
    r, c = int(real_bob[1]), int(real_bob[0])
    assert bare[r, c, 0] > 150 and bare[r, c, 1] < 100
    changed = np.argwhere(np.abs(with_ghost - bare).max(axis=2) > 8)[:, ::-1].astype(float)
    assert len(changed) > 50, "the ghost is not visible"
    near = _segment_distance(changed + 0.5, pivot, bob) <= bob_px + 2.0
    assert near.mean() > 0.98, f"{(~near).sum()} changed pixels away from the ghost"
    # and the ghost is on the mirrored side: its bob left of the pivot, the real one right
    assert (bob[0] - pivot[0]) * (real_bob[0] - pivot[0]) < 0


def test_ghost_pose_is_the_predictions_state(toy_run):
    """Read back from the rendered scene: the ghost bob's centre is the pendulum at the
    predicted angle, pivot + L (-sin theta, 0, -cos theta) (rotation about +y), every frame."""
    scenario, result = toy_run
    model = report_toy.make_plant(scenario).model
    times = result.trace.time[::9]
    pred = report_toy.prediction(scenario, "nonlinear", times)
    qpos, _ = pred.at(times)
    pivot, length = model.body("arm").pos, -model.body("bob").pos[2]
    bob_geom = model.geom("bob").id
    data = mujoco.MjData(model)
    ghost = render.GhostLayer(model)
    with render.FrameRenderer(model, BARE) as fr:
        fr.frame_camera(data, model.body("bob").id)
        for q, t in zip(qpos, times):
            data.qpos[:] = result.trace.qpos[np.searchsorted(result.trace.time, t)]
            mujoco.mj_forward(model, data)
            ghost.pose(q)
            fr.render(data, ghost=ghost)
            geoms = [
                fr.scene.geoms[i] for i in fr.ghost_geoms if fr.scene.geoms[i].objid == bob_geom
            ]
            assert len(geoms) == 1
            theta = float(q[0])
            want = pivot + length * np.array([-math.sin(theta), 0.0, -math.cos(theta)])
            got = np.array(geoms[0].pos) - fr.towards_camera(GHOST_SHIFT)
            np.testing.assert_allclose(got, want, atol=1e-6)
    # the exact pendulum model predicts MuJoCo's RK4 run (the "nonlinear" ghost coincides)
    sim = np.interp(times, result.trace.time, result.trace.qpos[:, 0])
    assert np.max(np.abs(qpos[:, 0] - sim)) < 2e-3


def test_ghost_frames_differ_from_plain_frames_only_with_a_ghost(toy_registry, toy_run):
    scenario, result = toy_run
    picks = [0, len(result.trace.time) // 3]
    plant = report_toy.make_plant(scenario)
    mirror = Prediction(
        "linear", "mirror", Trace(result.trace.time, -result.trace.qpos, result.trace.step_index)
    )
    plain = render.render_samples(plant, result.trace, picks, BARE, "bob")
    again = render.render_samples(plant, result.trace, picks, BARE, "bob")
    ghosted = render.render_samples(plant, result.trace, picks, BARE, "bob", prediction=mirror)
    assert np.array_equal(plain, again)  # rendering is deterministic
    for a, b in zip(plain, ghosted):
        assert np.abs(a.astype(int) - b.astype(int)).max() > 50


def test_caption_has_step_phase_and_the_ghosts_model(toy_run):
    _, result = toy_run
    trace = result.trace
    short = Prediction(
        "linear",
        "small-angle model",
        Trace(trace.time[:30], trace.qpos[:30], trace.step_index[:30]),
        status="fall",
    )
    film = render.Film(
        walker="toy",
        status="ok",
        total_steps=2,
        phase=lambda step, t: f"swing {step} at {t:.2f} s",
        prediction=short,
    )
    opts = render.RenderOptions(fps=10.0).validated()
    idx, captions = render.trace_plan(trace, opts, film)
    first = captions[0].splitlines()
    assert first[0].startswith("toy   t =   0.00 s   step 0/2   running")
    assert first[1] == "phase: swing 0 at 0.00 s"
    assert first[2] == "magenta ghost: small-angle model; step 0"
    late = captions[-1].splitlines()
    assert late[0].endswith(f"step {trace.step_index[-1]}/2   ok")
    assert f"prediction ended (fall) at {short.end_time:.2f} s" in late[2]
    # a step change restarts the phase clock
    k = next(i for i, j in enumerate(idx) if trace.step_index[j] == 1)
    t_step = trace.time[np.argmax(trace.step_index == 1)]
    assert captions[k].splitlines()[1] == f"phase: swing 1 at {trace.time[idx[k]] - t_step:.2f} s"


def test_long_caption_lines_wrap_inside_the_frame():
    img = np.zeros((240, 320, 3), dtype=np.uint8)
    long = "magenta ghost: " + "a rather long model name " * 4
    out = render.draw_caption(img, long)
    band = np.argwhere(out.max(axis=2) > 0)
    assert band[:, 1].max() < 320 and band[:, 0].max() > 2 * (240 // 30)  # wrapped: 2+ lines


def test_default_video_is_640x480(tmp_path, toy_registry, toy_run):
    scenario, result = toy_run
    assert (render.RenderOptions().width, render.RenderOptions().height) == (640, 480)
    n = np.searchsorted(result.trace.time, 0.2)
    short = Trace(result.trace.time[:n], result.trace.qpos[:n], result.trace.step_index[:n])
    video = render.write_scenario_video(report_toy, scenario, short, "ok", tmp_path / "v.webm")[0]
    assert mediapy.read_video(video).shape[1:] == (480, 640, 3)


def test_webm_is_vp9_and_reads_back(tmp_path, toy_registry, toy_run):
    scenario, result = toy_run
    frames = render.render_scenario_trace(report_toy, scenario, result.trace, "ok", BARE)
    path = render.write_video(frames, tmp_path / "v.webm", fps=10)
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-show_entries", "stream=codec_name", "-of", "json", str(path)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(probe.stdout)["streams"][0]["codec_name"] == "vp9"
    back = mediapy.read_video(path)
    assert back.shape == frames.shape
    mid = len(frames) // 2
    assert np.mean(np.abs(back[mid].astype(float) - frames[mid])) < 8.0


def test_render_cli_ghost_option(tmp_path, toy_registry, toy_run, capsys):
    scenario, result = toy_run
    run_dir = save_run(tmp_path / "run", scenario, result)
    size = ["--width", "160", "--height", "120", "--fps", "10", "--no-caption"]
    for ghost in ("none", "linear"):
        out = tmp_path / f"{ghost}.webm"
        assert main(["render", str(run_dir), "--out", str(out), "--ghost", ghost, *size]) == 0
    a, b = (mediapy.read_video(tmp_path / f"{g}.webm") for g in ("none", "linear"))
    assert a.shape == b.shape
    assert np.abs(a[-1].astype(int) - b[-1].astype(int)).max() > 50  # the ghost lags by then


def test_ghost_needs_a_video_and_a_walker_prediction(capsys, toy_run):
    code = main(["rollout", "rimless-wheel", "--steps", "1", "--ghost", "linear"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--video" in err[0]

    class NoPrediction:
        TRACK_BODY = None

    scenario, _ = toy_run
    with pytest.raises(render.BallwalkError, match="no prediction"):
        render.predict(NoPrediction(), scenario, "linear", np.zeros(1))
    with pytest.raises(render.BallwalkError, match="ghost must be one of"):
        render.predict(report_toy, scenario, "quadratic", np.zeros(1))


@pytest.mark.parametrize("name", ["rimless-wheel", "biped"])
def test_asano_predictions_against_their_mujoco_runs(name):
    """The nonlinear model of what MuJoCo simulates, integrated from the run's v+, stays on the
    MuJoCo walker (measured: 1-2 mm, 2 mrad over 3 steps); the paper's linear model drifts
    off it (measured: ~0.04-0.1 m by the third step), and both count the same impacts."""
    module = walkers.get(name)
    scenario = Scenario(walker=name, steps=3)
    result = module.run_scenario(scenario, record_trace=True)
    trace = result.trace
    nonlinear = module.prediction(scenario, "nonlinear", trace.time)
    linear = module.prediction(scenario, "linear", trace.time)
    assert np.array_equal(nonlinear.trace.time, trace.time)
    dev_nl = np.abs(nonlinear.trace.qpos - trace.qpos).max(axis=0)
    dev_lin = np.abs(linear.trace.qpos - trace.qpos).max(axis=0)
    assert dev_nl[:3].max() < 5e-3, dev_nl
    assert dev_lin[:3].max() > 5 * dev_nl[:3].max(), (dev_lin, dev_nl)
    # the predicted impacts happen within 2 samples (1/60 s each) of MuJoCo's
    changes = [np.flatnonzero(np.diff(s)) for s in (trace.step_index, nonlinear.trace.step_index)]
    assert len(changes[0]) == len(changes[1]) >= 2
    assert np.max(np.abs(changes[0] - changes[1])) <= 2
    assert module.video_phase(scenario)(0, 0.1).startswith("stance")


@pytest.mark.slow
def test_ball_walker_linear_prediction_against_mujoco():
    """The linear walk drawn as the ghost of the filmed MuJoCo run (kinematic swing): the
    cylinder and the torso within 1 cm of MuJoCo over 2 steps (measured 1-3 mm), and the ghost's
    cylinder at each step start at r0 times the linear walk's own summed rolls."""
    module = walkers.get("ball-walker")
    scenario = module.video_scenario(True).with_(steps=2)
    result = module.run_scenario(scenario, record_trace=True)
    trace = result.trace
    pred = module.prediction(scenario, "linear", trace.time)
    dev = np.abs(pred.trace.qpos - trace.qpos).max(axis=0)
    assert dev[:6].max() < 1e-2, dev  # cylinder x, z, rotation; torso x, z, pitch
    from ballwalk_sim.sim.ball_walker_setup import linear_prediction

    walk = linear_prediction(scenario)  # the same linear walk, its per-step records
    plant = module.make_plant(scenario)
    r0, T = plant.param("r0"), 0.5
    ends = module.prediction(scenario, "linear", np.array([0.0, T, 2 * T]))
    rolls = np.concatenate([[0.0], np.cumsum([s.roll for s in walk.steps])])
    x_world = ends.trace.qpos[:, 0] + plant.model.body("cylinder").pos[0]
    np.testing.assert_allclose(x_world, r0 * rolls, atol=1e-9)
    np.testing.assert_allclose(ends.trace.qpos[:, 2], rolls, atol=1e-9)
    assert pred.hidden(0) == ("foot_b",) and pred.hidden(1) == ("foot_a",)


def test_caption_says_what_the_prediction_leaves_out(toy_run):
    from ballwalk_sim.sim.scenario import parse_push

    scenario, _ = toy_run
    t = np.linspace(0.0, 0.5, 6)
    assert render.predict(report_toy, scenario, "linear", t).label == "linear pendulum model"
    noisy = scenario.with_(noise_sigma=0.1, push=parse_push("0:0.5"))
    label = render.predict(report_toy, noisy, "linear", t).label
    assert label == "linear pendulum model; noise and push not modelled"
