"""Video files of recorded runs: encoding (WebM/VP9, MP4/H.264 or GIF, by suffix), stills, and
the scenario-level entry points (a walker's plant, camera body, phase text and, on request,
its predicted ghost).

WebM with VP9 is what ``ballwalk validate`` writes: it plays in every Chromium build (open-source
Chromium may lack the proprietary H.264 decoder) and in Firefox; ffmpeg's libvpx-vp9 encodes it,
in its realtime mode so a 10 s clip costs about as much as the rendering itself.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.render.frames import STATS, Film, iter_trace_frames, trace_plan
from ballwalk_sim.render.gl import RenderUnavailable
from ballwalk_sim.render.scene import RenderOptions
from ballwalk_sim.sim.prediction import Prediction, check_ghost_kind
from ballwalk_sim.sim.result import RolloutResult, Trace
from ballwalk_sim.sim.scenario import Scenario

if TYPE_CHECKING:  # plant imports mujoco, which must wait for glselect
    from ballwalk_sim.plant import Plant

VIDEO_SUFFIXES = (".webm", ".mp4", ".gif")
# ffmpeg encoder and options per suffix: VP9 realtime (cpu-used 8, constant quality), H.264
_CODECS: dict[str, tuple[str, list[str]]] = {
    ".webm": (
        "libvpx-vp9",
        ["-b:v", "0", "-crf", "36", "-deadline", "realtime", "-cpu-used", "8", "-row-mt", "1"],
    ),
    ".mp4": ("h264", []),
    ".gif": ("gif", []),
}


def check_video_path(path: Path, flag: str = "video") -> Path:
    """``path`` if its suffix names a video format, else a one-line error."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise BallwalkError(f"{flag} file must end in .webm, .mp4 or .gif, got '{path.name}'")
    return path


def write_video(frames: Iterable[np.ndarray], path: Path, fps: float = 30.0) -> Path:
    """Write frames (an array or any iterable, streamed) as webm (VP9), mp4 (H.264) or gif."""
    import mediapy

    path = check_video_path(path, "video")
    codec, args = _CODECS[path.suffix.lower()]
    frames = iter(frames)
    try:
        first = next(frames)
    except StopIteration:
        raise BallwalkError("no frames to write") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs: dict[str, Any] = {"fps": fps, "codec": codec}
    if args:
        kwargs["ffmpeg_args"] = args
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
    """What rendering needs of a walker (walkers.protocol.Walker has both). Optional members,
    used when present: ``video_phase(scenario)`` -> (step, s into the step) -> phase text, and
    ``prediction(scenario, kind, times)`` -> ``sim.prediction.Prediction`` (the ghost)."""

    TRACK_BODY: str | None

    def make_plant(self, scenario: Scenario) -> Plant: ...


def predict(walker: Filmable, scenario: Scenario, ghost: str, times: np.ndarray) -> Prediction:
    """The walker's ``ghost`` ('linear' | 'nonlinear') prediction of the scenario, sampled at
    ``times`` (s); a one-line error when the walker has none."""
    check_ghost_kind(ghost)
    fn = getattr(walker, "prediction", None)
    if fn is None:
        raise BallwalkError(f"walker {scenario.walker} has no prediction to draw as a ghost")
    prediction = fn(scenario, ghost, np.asarray(times, dtype=float))
    missing = [
        what
        for what, present in (("noise", scenario.noise_sigma > 0), ("push", scenario.push))
        if present and what not in prediction.label
    ]
    if missing:  # the caption says what the run had that the model does not
        label = f"{prediction.label}; {' and '.join(missing)} not modelled"
        prediction = dataclasses.replace(prediction, label=label)
    return prediction


def scenario_film(
    walker: Filmable, scenario: Scenario, trace: Trace, status: str, ghost: str = "none"
) -> Film:
    """The Film of a scenario's trace: walker name, status, steps, phase text, ghost."""
    phase = getattr(walker, "video_phase", None)
    prediction = None
    if ghost != "none":
        prediction = predict(walker, scenario, ghost, trace.time)
    return Film(
        walker=scenario.walker,
        status=status,
        total_steps=scenario.steps,
        phase=phase(scenario) if phase is not None else None,
        prediction=prediction,
    )


def iter_scenario_frames(
    walker: Filmable,
    scenario: Scenario,
    trace: Trace,
    status: str = "",
    options: RenderOptions | None = None,
    ghost: str = "none",
) -> Iterator[np.ndarray]:
    """Frames of a trace recorded for ``scenario``, on that scenario's (perturbed) plant."""
    film = scenario_film(walker, scenario, trace, status, ghost)
    return iter_trace_frames(walker.make_plant(scenario), trace, options, walker.TRACK_BODY, film)


def render_scenario_trace(
    walker: Filmable,
    scenario: Scenario,
    trace: Trace,
    status: str = "",
    options: RenderOptions | None = None,
    ghost: str = "none",
) -> np.ndarray:
    """All frames (F, H, W, 3) of ``iter_scenario_frames`` as one array."""
    return np.stack(list(iter_scenario_frames(walker, scenario, trace, status, options, ghost)))


def write_scenario_video(
    walker: Filmable,
    scenario: Scenario,
    trace: Trace,
    status: str,
    path: Path,
    options: RenderOptions | None = None,
    poster: Path | None = None,
    ghost: str = "none",
) -> tuple[Path, int]:
    """Stream a scenario's trace into a video file; optionally save the middle frame as PNG.

    Returns (path, number of frames). Raises RenderUnavailable without a GL backend (before
    any file is created).
    """
    options = (options or RenderOptions()).validated()
    n_frames = len(trace_plan(trace, options, Film(status=status))[0])
    middle = n_frames // 2
    count = 0

    def frames() -> Iterator[np.ndarray]:
        nonlocal count
        for frame in iter_scenario_frames(walker, scenario, trace, status, options, ghost):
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
    ghost: str = "none",
) -> Path | None:
    """Render a rollout's recorded trace to ``path`` (webm/mp4/gif); None (with one line on
    stderr) when there is no trace or no GL backend, so the caller still writes everything
    else."""
    path = check_video_path(path, "--video")
    if result.trace is None or len(result.trace.time) == 0:
        print(
            f"ballwalk: warning: no trace recorded for this run; {path} not written",
            file=sys.stderr,
        )
        return None
    try:
        return write_scenario_video(
            walker, scenario, result.trace, result.status, path, options, ghost=ghost
        )[0]
    except RenderUnavailable as exc:
        print(f"ballwalk: warning: {exc}; {path} not written", file=sys.stderr)
        return None
