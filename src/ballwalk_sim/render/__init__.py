"""Offscreen rendering of recorded runs: frames, captions, a predicted ghost and video files.

A rollout is simulated once with a qpos ``Trace`` recorded at display rate
(``sim.result.TraceRecorder``); rendering replays the trace kinematically (no physics) through
``mujoco.Renderer``. The modules, one job each:

* ``render.gl``: the headless OpenGL context (EGL or OSMesa, see ``ballwalk_sim.glselect``);
* ``render.scene``: one frame: options, tracking camera, floor ticks, contact points, the
  translucent ghost, the caption band;
* ``render.frames``: trace -> frames: frame times, captions (step, phase, ghost), the loop;
* ``render.video``: encoding (webm/mp4/gif), stills, and the scenario-level entry points.

This package namespace re-exports the names callers use.
"""

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.render.frames import (
    STATS,
    Film,
    RenderStats,
    frame_indices,
    iter_samples,
    iter_trace_frames,
    render_samples,
    render_trace,
    trace_plan,
)
from ballwalk_sim.render.gl import RenderUnavailable, headless_context_class, is_software_renderer
from ballwalk_sim.render.scene import FrameRenderer, GhostLayer, RenderOptions, draw_caption
from ballwalk_sim.render.video import (
    VIDEO_SUFFIXES,
    Filmable,
    check_video_path,
    iter_scenario_frames,
    predict,
    render_result_video,
    render_scenario_trace,
    save_frame,
    write_scenario_video,
    write_video,
)

__all__ = [
    "STATS",
    "VIDEO_SUFFIXES",
    "BallwalkError",
    "Film",
    "Filmable",
    "FrameRenderer",
    "GhostLayer",
    "RenderOptions",
    "RenderStats",
    "RenderUnavailable",
    "check_video_path",
    "draw_caption",
    "frame_indices",
    "headless_context_class",
    "is_software_renderer",
    "iter_samples",
    "iter_scenario_frames",
    "iter_trace_frames",
    "predict",
    "render_result_video",
    "render_samples",
    "render_scenario_trace",
    "render_trace",
    "save_frame",
    "trace_plan",
    "write_scenario_video",
    "write_video",
]
