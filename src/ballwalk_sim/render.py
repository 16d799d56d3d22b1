"""Offscreen rendering of recorded runs: frames, captions and video (mp4 or gif).

A rollout is simulated once with a qpos ``Trace`` recorded at display rate
(``sim.result.TraceRecorder``); this module replays the trace kinematically (no physics) through
``mujoco.Renderer``. The camera is a free camera looking along +y at the sagittal (x-z) plane,
so +x (walking direction) points right and +z up; its look-at point follows the x coordinate of
the walker's ``TRACK_BODY`` while its height and distance stay fixed (framed from the first
frame), so the floor visibly moves past a walker that progresses.

GL backend: see ``ballwalk_sim.glselect`` (EGL, falling back to OSMesa, chosen before mujoco is
imported; swapped in here if mujoco was imported first on a machine without a display).
Shadows and reflections cost most of a frame on a software (CPU) renderer: by default they are
on only when the GL renderer is a hardware one.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ballwalk_sim import glselect
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.result import RolloutResult, Trace
from ballwalk_sim.sim.scenario import Scenario

if TYPE_CHECKING:  # plant imports mujoco, which must wait for glselect (see above)
    from ballwalk_sim.plant import Plant

VIDEO_SUFFIXES = (".mp4", ".gif")
_SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software", "lavapipe")


class RenderUnavailable(BallwalkError):
    """No OpenGL context can be created (the message says how to get one, in one line)."""


MAX_FRAME_SIDE = 8192  # px: 4x 4K; larger offscreen framebuffers fail on common GL backends


@dataclass(frozen=True)
class RenderOptions:
    """How a trace becomes frames.

    width, height: pixels (even numbers, as h264 needs). fps: video frames per second.
    speed: simulated seconds per video second (0.5 = slow motion). shadows, reflections:
    None = automatic (on for a hardware GPU, off for a software renderer). caption: overlay
    walker, time, step count and status. distance (m), elevation (deg, negative looks down),
    azimuth (deg; 90 looks along +y): camera; distance None frames the walker automatically.
    max_seconds: render only the first this-many simulated seconds. hold_s: seconds the last
    frame (with the final status) is held. markers: spacing (m) of distance ticks drawn on the
    floor (z = 0) across the walking direction, so progress is visible even on an untextured
    floor (every 4th tick longer); None for none.
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    speed: float = 1.0
    shadows: bool | None = None
    reflections: bool | None = None
    caption: bool = True
    distance: float | None = None
    elevation: float = -12.0
    azimuth: float = 90.0
    max_seconds: float | None = None
    hold_s: float = 0.5
    markers: float | None = 0.5

    def validated(self) -> RenderOptions:
        if self.width < 16 or self.height < 16:
            raise BallwalkError(
                f"frame size must be at least 16x16, got {self.width}x{self.height}"
            )
        if max(self.width, self.height) > MAX_FRAME_SIDE:
            raise BallwalkError(
                f"frame size {self.width}x{self.height} is too large: at most {MAX_FRAME_SIDE} "
                "pixels a side"
            )
        if not (self.fps > 0 and self.speed > 0):
            raise BallwalkError("fps and speed must be positive")
        # h264 (yuv420p) needs even sizes
        return replace(self, width=self.width // 2 * 2, height=self.height // 2 * 2)


@dataclass
class RenderStats:
    """Wall time spent rendering in this process (for the report's rendering fraction)."""

    seconds: float = 0.0
    frames: int = 0

    def reset(self) -> None:
        self.seconds, self.frames = 0.0, 0


STATS = RenderStats()


# --- GL context --------------------------------------------------------------------------


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def headless_context_class() -> type | None:
    """The GLContext class mujoco.Renderer will use, made headless if it has to be.

    If mujoco was imported without ``MUJOCO_GL`` on a machine without a display it bound its GLFW
    context, which cannot open a window; this swaps in the EGL or OSMesa context instead (the
    classic renderer looks the class up on its ``gl_context`` module at construction time).
    """
    import mujoco  # noqa: F401  (after glselect had its chance to set MUJOCO_GL)
    from mujoco.rendering.classic import gl_context

    cls = getattr(gl_context, "GLContext", None)
    module = getattr(cls, "__module__", "") or ""
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    needs_swap = cls is None or (module.startswith("mujoco.glfw") and not _has_display())
    if env in ("egl", "osmesa"):
        backend = env
        needs_swap = needs_swap or not module.startswith(f"mujoco.{env}")
    else:
        backend = glselect.chosen_backend() if needs_swap else None
    if needs_swap:
        if backend not in ("egl", "osmesa"):
            raise RenderUnavailable(glselect.HOW_TO_GET_ONE)
        try:
            if backend == "egl":
                from mujoco.egl import GLContext as cls
            else:
                from mujoco.osmesa import GLContext as cls
        except Exception as exc:  # ImportError, or PYOPENGL_PLATFORM set to another platform
            raise RenderUnavailable(f"{glselect.HOW_TO_GET_ONE} ({backend}: {exc})") from None
        gl_context.GLContext = cls
    if "osmesa" in (getattr(cls, "__module__", "") or ""):
        _fix_osmesa_free()
    return cls


def _fix_osmesa_free() -> None:
    """mujoco.osmesa frees its context with OSMesaMakeCurrent(None, ...), which PyOpenGL rejects
    unless a None array handler is registered; register it once."""
    try:
        import OpenGL.arrays.nones as nones

        nones.NoneHandler().register([type(None)])
    except Exception:  # only affects cleanup
        pass


def _gl_renderer_name() -> str:
    try:
        from OpenGL import GL

        name = GL.glGetString(GL.GL_RENDERER)
        return name.decode() if isinstance(name, bytes) else str(name)
    except Exception:
        return "unknown"


def is_software_renderer(name: str) -> bool:
    """True for Mesa's CPU rasterisers (llvmpipe, softpipe, ...) and unknown renderers."""
    low = name.lower()
    return low == "unknown" or any(s in low for s in _SOFTWARE_RENDERERS)


class FrameRenderer:
    """A ``mujoco.Renderer`` with this project's camera, flags and caption; use as a context."""

    def __init__(self, model, options: RenderOptions | None = None) -> None:
        import mujoco

        self.options = (options or RenderOptions()).validated()
        self.model = model
        headless_context_class()
        gl = model.vis.global_
        gl.offwidth = max(int(gl.offwidth), self.options.width)
        gl.offheight = max(int(gl.offheight), self.options.height)
        try:
            self._renderer = mujoco.Renderer(model, self.options.height, self.options.width)
        except RenderUnavailable:
            raise
        except Exception as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            if "framebuffer is not complete" in first.lower():  # a GL context, but not this size
                raise BallwalkError(
                    f"the GL backend cannot render a {self.options.width}x"
                    f"{self.options.height} frame offscreen ({first}); use a smaller "
                    "--width/--height"
                ) from None
            raise RenderUnavailable(f"{glselect.HOW_TO_GET_ONE} ({first})") from None
        self.gl_renderer = _gl_renderer_name()
        software = is_software_renderer(self.gl_renderer)
        shadows = (not software) if self.options.shadows is None else self.options.shadows
        reflections = (
            (not software) if self.options.reflections is None else self.options.reflections
        )
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(reflections)
        self.shadows, self.reflections = bool(shadows), bool(reflections)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth = self.options.azimuth
        self.camera.elevation = self.options.elevation
        self.camera.distance = self.options.distance or 3.0
        self.track_body, self.lookat_z = -1, 0.5  # until frame_camera() is called

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def frame_camera(self, data, track_body: int) -> None:
        """Fix look-at height and distance so the walker (geoms of bodies > 0) fills the view."""
        m = self.model
        movable = [
            g
            for g in range(m.ngeom)
            if m.geom_bodyid[g] > 0 and m.geom_rgba[g, 3] > 0 and m.geom_group[g] < 3
        ]
        if movable:
            pos = data.geom_xpos[movable]
            rb = np.minimum(m.geom_rbound[movable], 5.0)
            zlo, zhi = float(np.min(pos[:, 2] - rb)), float(np.max(pos[:, 2] + rb))
            xlo, xhi = float(np.min(pos[:, 0] - rb)), float(np.max(pos[:, 0] + rb))
        else:
            zlo, zhi, xlo, xhi = 0.0, 1.0, -0.5, 0.5
        zlo = min(zlo, 0.0)  # keep the floor (z = 0) in view
        height, width = max(zhi - zlo, 0.2), max(xhi - xlo, 0.2)
        self.lookat_z = 0.5 * (zlo + zhi)
        if self.options.distance is not None:
            self.camera.distance = self.options.distance
        else:
            tan_half = math.tan(math.radians(float(m.vis.global_.fovy)) / 2)
            aspect = self.options.width / self.options.height
            d_vertical = 1.7 * height / (2 * tan_half)
            d_horizontal = 2.2 * width / (2 * tan_half * aspect)
            self.camera.distance = max(d_vertical, d_horizontal)
        self.track_body = track_body

    def render(self, data, caption: str | None = None) -> np.ndarray:
        """One RGB frame (H, W, 3) uint8 of ``data`` (kinematics already computed)."""
        x = float(data.xpos[self.track_body, 0]) if self.track_body >= 0 else 0.0
        y = float(data.xpos[self.track_body, 1]) if self.track_body >= 0 else 0.0
        self.camera.lookat[:] = (x, y, self.lookat_z)
        self._renderer.update_scene(data, camera=self.camera)
        if self.options.markers:
            self._add_markers(x)
        image = self._renderer.render()
        if caption:
            image = draw_caption(image, caption)
        return image

    def _add_markers(self, x_center: float) -> None:
        """Distance ticks on the floor (z = 0): thin boxes across the walking direction."""
        import mujoco

        scene = self._renderer.scene
        step = float(self.options.markers)
        half = 1.2 * self.camera.distance + 2 * step
        first = math.ceil((x_center - half) / step)
        last = math.floor((x_center + half) / step)
        eye = np.eye(3).ravel()
        for k in range(first, last + 1):
            if scene.ngeom >= scene.maxgeom:
                break
            major = k % 4 == 0
            size = np.array([0.02 if major else 0.01, 0.5 if major else 0.3, 0.0015])
            rgba = np.array([1.0, 0.45, 0.05, 1.0] if major else [0.95, 0.6, 0.2, 1.0])
            pos = np.array([k * step, 0.0, 0.0015])
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                mujoco.mjtGeom.mjGEOM_BOX,
                size,
                pos,
                eye,
                rgba.astype(np.float32),
            )
            scene.ngeom += 1


def draw_caption(image: np.ndarray, text: str) -> np.ndarray:
    """Draw ``text`` (one or more lines) on a dark band at the top-left of ``image``."""
    from PIL import Image, ImageDraw, ImageFont

    h = image.shape[0]
    size = max(10, h // 28)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizes
        font = ImageFont.load_default()
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil, "RGBA")
    box = draw.multiline_textbbox((0, 0), text, font=font)
    pad = max(3, size // 3)
    draw.rectangle((0, 0, box[2] + 2 * pad, box[3] + 2 * pad), fill=(0, 0, 0, 150))
    draw.multiline_text((pad, pad), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(pil)


# --- traces -> frames -----------------------------------------------------------------------


def frame_indices(
    time_s: np.ndarray, fps: float, speed: float = 1.0, max_seconds: float | None = None
) -> np.ndarray:
    """Trace sample shown at each video frame: the latest sample at or before the frame time."""
    if len(time_s) == 0:
        return np.zeros(0, dtype=int)
    t0, t1 = float(time_s[0]), float(time_s[-1])
    if max_seconds is not None:
        t1 = min(t1, t0 + max_seconds)
    n = math.floor((t1 - t0) * fps / speed + 1e-9) + 1
    times = t0 + np.arange(n) * speed / fps
    idx = np.searchsorted(time_s, times + 1e-12, side="right") - 1
    return np.clip(idx, 0, len(time_s) - 1)


def _check_trace(model, trace: Trace) -> np.ndarray:
    qpos = np.asarray(trace.qpos, dtype=float)
    if qpos.ndim != 2 or len(qpos) == 0:
        raise BallwalkError("the trace is empty: nothing to render")
    if qpos.shape[1] != model.nq:
        raise BallwalkError(
            f"trace has {qpos.shape[1]} coordinates per sample but the model has nq={model.nq} "
            "(rendered with a different model?)"
        )
    return qpos


def _body_id(model, track_body: str | None) -> int:
    import mujoco

    if not track_body:
        return -1
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, track_body)
    if body < 0:
        raise BallwalkError(f"track body '{track_body}' not in the model")
    return body


def iter_samples(
    plant,
    trace: Trace,
    indices,
    options: RenderOptions | None = None,
    track_body: str | None = None,
    captions: list[str | None] | None = None,
) -> Iterator[np.ndarray]:
    """Yield one frame (H, W, 3) uint8 per trace sample in ``indices`` (camera framed on the
    first), so a long video streams to the encoder instead of sitting in memory.

    ``captions`` (one per index, None for none) are drawn when ``options.caption`` is set.
    """
    import mujoco

    options = (options or RenderOptions()).validated()
    model = plant.model
    qpos = _check_trace(model, trace)
    body = _body_id(model, track_body)
    indices = np.asarray(indices, dtype=int)
    start = time.perf_counter()
    data = mujoco.MjData(model)
    fr = FrameRenderer(model, options)
    try:
        last, raw = None, None
        for k, i in enumerate(indices):
            if i != last:  # a repeated index (held frame) reuses the picture
                data.qpos[:] = qpos[i]
                mujoco.mj_forward(model, data)
                if k == 0:
                    fr.frame_camera(data, body)
                raw, last = fr.render(data), i
            caption = captions[k] if (captions and options.caption) else None
            frame = draw_caption(raw, caption) if caption else raw
            STATS.seconds += time.perf_counter() - start
            STATS.frames += 1
            yield frame
            start = time.perf_counter()
    finally:
        fr.close()
        STATS.seconds += time.perf_counter() - start


def render_samples(
    plant,
    trace: Trace,
    indices,
    options: RenderOptions | None = None,
    track_body: str | None = None,
    captions: list[str | None] | None = None,
) -> np.ndarray:
    """Frames (F, H, W, 3) uint8 of the trace samples ``indices`` (see ``iter_samples``)."""
    return np.stack(list(iter_samples(plant, trace, indices, options, track_body, captions)))


def _trace_plan(
    trace: Trace, options: RenderOptions, walker: str, status: str, total_steps: int | None
) -> tuple[list[int], list[str]]:
    """Sample index and caption of every video frame (display rate, then the held last frame)."""
    idx = list(frame_indices(trace.time, options.fps, options.speed, options.max_seconds))
    if not idx:
        raise BallwalkError("the trace is empty: nothing to render")
    end = len(trace.time) - 1
    duration = float(trace.time[-1] - trace.time[0])
    if idx[-1] != end and (options.max_seconds is None or duration <= options.max_seconds):
        idx.append(end)  # the video always shows the run's final state, with its status
    hold = max(0, round(options.hold_s * options.fps))
    idx += [idx[-1]] * hold
    n = len(trace.time)
    steps = np.asarray(trace.step_index) if len(trace.step_index) == n else np.zeros(n, int)
    captions = []
    for k, i in enumerate(idx):
        if i == end:
            state = status or "end"
        elif hold and k >= len(idx) - hold:
            state = f"video ends here; run {status or 'continues'}"
        else:
            state = "running"
        captions.append(_caption(walker, float(trace.time[i]), int(steps[i]), total_steps, state))
    return idx, captions


def iter_trace_frames(
    plant,
    trace: Trace,
    options: RenderOptions | None = None,
    track_body: str | None = None,
    walker: str = "",
    status: str = "",
    total_steps: int | None = None,
) -> Iterator[np.ndarray]:
    """Yield the frames of ``render_trace`` one at a time."""
    options = (options or RenderOptions()).validated()
    _check_trace(plant.model, trace)
    idx, captions = _trace_plan(trace, options, walker, status, total_steps)
    return iter_samples(plant, trace, idx, options, track_body, captions)


def render_trace(
    plant,
    trace: Trace,
    options: RenderOptions | None = None,
    track_body: str | None = None,
    walker: str = "",
    status: str = "",
    total_steps: int | None = None,
) -> np.ndarray:
    """Replay ``trace`` on ``plant.model`` at ``options.fps``: frames (F, H, W, 3) uint8.

    The caption shows walker, time (s), impacts so far (of ``total_steps``) and the status:
    'running' until the last sample, then the run's final ``status``; the last frame is held
    ``options.hold_s`` seconds.
    """
    frames = iter_trace_frames(plant, trace, options, track_body, walker, status, total_steps)
    return np.stack(list(frames))


def _caption(walker: str, t: float, step: int, total: int | None, status: str) -> str:
    steps = f"{step}/{total}" if total else f"{step}"
    head = f"{walker}   " if walker else ""
    return f"{head}t = {t:6.2f} s   step {steps}   {status}"


# --- video files -------------------------------------------------------------------------


def write_video(frames: Iterable[np.ndarray], path: Path, fps: float = 30.0) -> Path:
    """Write frames (an array or any iterable, streamed) as mp4 (h264) or gif, by suffix."""
    import mediapy

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise BallwalkError(f"video file must end in .mp4 or .gif, got '{path.name}'")
    frames = iter(frames)
    try:
        first = next(frames)
    except StopIteration:
        raise BallwalkError("no frames to write") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs: dict[str, Any] = {"fps": fps}
    if suffix == ".gif":
        kwargs["codec"] = "gif"
    seconds0, start = STATS.seconds, time.perf_counter()
    try:
        with mediapy.VideoWriter(path, shape=first.shape[:2], **kwargs) as writer:
            writer.add_image(first)
            for frame in frames:
                writer.add_image(frame)
    except (RuntimeError, OSError) as exc:
        first_line = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise BallwalkError(
            f"cannot write {path} ({first_line}); is ffmpeg installed? (apt-get install ffmpeg)"
        ) from None
    finally:  # rendering inside the loop is already counted: count the whole loop once
        STATS.seconds = seconds0 + (time.perf_counter() - start)
    return path


def save_frame(frame: np.ndarray, path: Path) -> Path:
    """Write one frame as PNG."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(frame).save(path)
    return path


class Filmable(Protocol):
    """What rendering needs of a walker (walkers.protocol.Walker has both)."""

    TRACK_BODY: str | None

    def make_plant(self, scenario: Scenario) -> Plant: ...


def iter_scenario_frames(
    walker: Filmable,
    scenario: Scenario,
    trace: Trace,
    status: str = "",
    options: RenderOptions | None = None,
) -> Iterator[np.ndarray]:
    """Frames of a trace recorded for ``scenario``, on that scenario's (perturbed) plant."""
    return iter_trace_frames(
        walker.make_plant(scenario),
        trace,
        options,
        track_body=walker.TRACK_BODY,
        walker=scenario.walker,
        status=status,
        total_steps=scenario.steps,
    )


def render_scenario_trace(
    walker: Filmable,
    scenario: Scenario,
    trace: Trace,
    status: str = "",
    options: RenderOptions | None = None,
) -> np.ndarray:
    """All frames (F, H, W, 3) of ``iter_scenario_frames`` as one array."""
    return np.stack(list(iter_scenario_frames(walker, scenario, trace, status, options)))


def write_scenario_video(
    walker: Filmable,
    scenario: Scenario,
    trace: Trace,
    status: str,
    path: Path,
    options: RenderOptions | None = None,
    poster: Path | None = None,
) -> tuple[Path, int]:
    """Stream a scenario's trace into a video file; optionally save the middle frame as PNG.

    Returns (path, number of frames). Raises RenderUnavailable without a GL backend (before
    any file is created).
    """
    options = (options or RenderOptions()).validated()
    n_frames = len(_trace_plan(trace, options, "", status, None)[0])
    middle = n_frames // 2
    count = 0

    def frames() -> Iterator[np.ndarray]:
        nonlocal count
        for frame in iter_scenario_frames(walker, scenario, trace, status, options):
            if poster is not None and count == middle:
                save_frame(frame, poster)
            count += 1
            yield frame

    write_video(frames(), path, options.fps)
    return Path(path), count


def render_result_video(
    walker: Filmable,
    scenario: Scenario,
    result: RolloutResult,
    path: Path,
    options: RenderOptions | None = None,
) -> Path | None:
    """Render a rollout's recorded trace to ``path`` (mp4/gif); None (with one line on stderr)
    when there is no trace or no GL backend, so the caller still writes everything else."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise BallwalkError(f"--video file must end in .mp4 or .gif, got '{path.name}'")
    if result.trace is None or len(result.trace.time) == 0:
        print(
            f"ballwalk: warning: no trace recorded for this run; {path} not written",
            file=sys.stderr,
        )
        return None
    try:
        return write_scenario_video(walker, scenario, result.trace, result.status, path, options)[0]
    except RenderUnavailable as exc:
        print(f"ballwalk: warning: {exc}; {path} not written", file=sys.stderr)
        return None
