"""Recorded traces -> frames: which trace sample each video frame shows, the caption of each
frame (walker, time, step, phase, status, the ghost's model), and the frame loop that replays
the trace kinematically (no physics) with an optional predicted ghost beside the walker.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.render.scene import FrameRenderer, GhostLayer, RenderOptions, draw_caption
from ballwalk_sim.sim.prediction import Prediction
from ballwalk_sim.sim.result import Trace

# (step index, seconds since the step began) -> what the walker is doing, e.g. 'stance leg a'
PhaseText = Callable[[int, float], str]


@dataclass
class RenderStats:
    """Wall time spent rendering in this process (for the report's rendering fraction)."""

    seconds: float = 0.0
    frames: int = 0

    def reset(self) -> None:
        self.seconds, self.frames = 0.0, 0


STATS = RenderStats()


@dataclass(frozen=True)
class Film:
    """What a video shows beside the trace: walker name, the run's final status, the number
    of steps asked for, the phase description and the predicted ghost (None: no ghost)."""

    walker: str = ""
    status: str = ""
    total_steps: int | None = None
    phase: PhaseText | None = None
    prediction: Prediction | None = None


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


def check_trace(model, trace: Trace) -> np.ndarray:
    """The trace's qpos rows, checked against ``model`` (one-line errors)."""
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
    prediction: Prediction | None = None,
) -> Iterator[np.ndarray]:
    """Yield one frame (H, W, 3) uint8 per trace sample in ``indices`` (camera framed on the
    first), so a long video streams to the encoder instead of sitting in memory.

    ``captions`` (one per index, None for none) are drawn when ``options.caption`` is set;
    ``prediction``: its pose at each sample's time is drawn as a translucent ghost.
    """
    import mujoco

    options = (options or RenderOptions()).validated()
    model = plant.model
    qpos = check_trace(model, trace)
    body = _body_id(model, track_body)
    indices = np.asarray(indices, dtype=int)
    ghost_q = ghost_steps = None
    if prediction is not None:
        ghost_q, ghost_steps = prediction.at(np.asarray(trace.time)[indices])
        check_trace(model, Trace(np.zeros(len(ghost_q)), ghost_q, ghost_steps))
    start = time.perf_counter()
    data = mujoco.MjData(model)
    fr = FrameRenderer(model, options)
    ghost = GhostLayer(model) if prediction is not None else None
    try:
        last, raw = None, None
        for k, i in enumerate(indices):
            if i != last:  # a repeated index (held frame) reuses the picture
                data.qpos[:] = qpos[i]
                mujoco.mj_forward(model, data)
                if k == 0:
                    fr.frame_camera(data, body)
                if ghost is not None:
                    ghost.show(prediction.hidden(int(ghost_steps[k])))
                    ghost.pose(ghost_q[k])
                raw, last = fr.render(data, ghost=ghost), i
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
    prediction: Prediction | None = None,
) -> np.ndarray:
    """Frames (F, H, W, 3) uint8 of the trace samples ``indices`` (see ``iter_samples``)."""
    frames = iter_samples(plant, trace, indices, options, track_body, captions, prediction)
    return np.stack(list(frames))


def step_starts(trace: Trace) -> np.ndarray:
    """Time (s) at which the step of each sample began (the first sample for step 0)."""
    t = np.asarray(trace.time, dtype=float)
    n = len(t)
    steps = np.asarray(trace.step_index) if len(trace.step_index) == n else np.zeros(n, int)
    begin = np.empty(n)
    current = t[0] if n else 0.0
    for i in range(n):
        if i > 0 and steps[i] != steps[i - 1]:
            current = t[i]
        begin[i] = current
    return begin


def trace_plan(trace: Trace, options: RenderOptions, film: Film) -> tuple[list[int], list[str]]:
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
    begins = step_starts(trace)
    times = np.asarray(trace.time, dtype=float)
    ghost_steps = film.prediction.at(times[idx])[1] if film.prediction is not None else None
    captions = []
    for k, i in enumerate(idx):
        if i == end:
            state = film.status or "end"
        elif hold and k >= len(idx) - hold:
            state = f"video ends here; run {film.status or 'continues'}"
        else:
            state = "running"
        t = float(times[i])
        lines = [caption_line(film.walker, t, int(steps[i]), film.total_steps, state)]
        if film.phase is not None:
            lines.append(f"phase: {film.phase(int(steps[i]), t - float(begins[i]))}")
        if film.prediction is not None:
            lines.append(ghost_line(film.prediction, t, int(ghost_steps[k])))
        captions.append("\n".join(lines))
    return idx, captions


def caption_line(walker: str, t: float, step: int, total: int | None, status: str) -> str:
    """First caption line: walker, time (s), impacts so far (of total) and the status."""
    steps = f"{step}/{total}" if total else f"{step}"
    head = f"{walker}   " if walker else ""
    return f"{head}t = {t:6.2f} s   step {steps}   {status}"


def ghost_line(prediction: Prediction, t: float, step: int) -> str:
    """Caption line of the ghost: its colour, model and predicted step (and how it ended)."""
    ended = (
        f"; prediction ended ({prediction.status}) at {prediction.end_time:.2f} s"
        if t > prediction.end_time + 1e-9
        else ""
    )
    return f"magenta ghost: {prediction.label}; step {step}{ended}"


def iter_trace_frames(
    plant,
    trace: Trace,
    options: RenderOptions | None = None,
    track_body: str | None = None,
    film: Film | None = None,
) -> Iterator[np.ndarray]:
    """Yield the frames of ``render_trace`` one at a time."""
    options = (options or RenderOptions()).validated()
    film = film or Film()
    check_trace(plant.model, trace)
    idx, captions = trace_plan(trace, options, film)
    return iter_samples(plant, trace, idx, options, track_body, captions, film.prediction)


def render_trace(
    plant,
    trace: Trace,
    options: RenderOptions | None = None,
    track_body: str | None = None,
    film: Film | None = None,
) -> np.ndarray:
    """Replay ``trace`` on ``plant.model`` at ``options.fps``: frames (F, H, W, 3) uint8.

    The caption shows walker, time (s), impacts so far (of ``film.total_steps``) and the
    status: 'running' until the last sample, then the run's final status; the phase and the
    ghost's model when given; the last frame is held ``options.hold_s`` seconds.
    """
    return np.stack(list(iter_trace_frames(plant, trace, options, track_body, film)))
