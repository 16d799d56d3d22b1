"""Frame cost of offscreen rendering at 640x480: ms per frame without and with shadows
(and with shadows + reflections), on every bundled model, through the same FrameRenderer the
videos use. Prints ms/frame and the ratio to the default (no shadows, no reflections).

    python bench/bench_render.py [--frames 60] [--width 640 --height 480]
"""

from __future__ import annotations

from ballwalk_sim import glselect

glselect.select_gl()  # before mujoco is imported

import argparse  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402

from ballwalk_sim import render  # noqa: E402
from ballwalk_sim.resources import models_dir  # noqa: E402


def ms_per_frame(model, data, opts: render.RenderOptions, frames: int) -> tuple[float, str]:
    """Mean wall ms per rendered frame (scene update + render + readback + caption)."""
    with render.FrameRenderer(model, opts) as fr:
        fr.frame_camera(data, 1 if model.nbody > 1 else -1)
        fr.render(data, "warm-up")
        start = time.perf_counter()
        for k in range(frames):
            fr.render(data, f"t = {k / 30:6.2f} s   step {k}")
        return 1000 * (time.perf_counter() - start) / frames, fr.gl_renderer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    args = ap.parse_args()
    variants = {
        "plain": dict(shadows=False, reflections=False),
        "shadows": dict(shadows=True, reflections=False),
        "shadows+reflections": dict(shadows=True, reflections=True),
    }
    print(
        f"backend MUJOCO_GL={glselect.chosen_backend()}, {args.width}x{args.height}, "
        f"{args.frames} frames per variant"
    )
    for path in sorted(models_dir().glob("*.xml")):
        model = mujoco.MjModel.from_xml_path(str(path))
        data = mujoco.MjData(model)
        if model.nkey:
            mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_forward(model, data)
        times = {}
        for name, flags in variants.items():
            opts = render.RenderOptions(width=args.width, height=args.height, **flags)
            times[name], gl_name = ms_per_frame(model, data, opts, args.frames)
        base = times["plain"]
        cells = "  ".join(f"{k} {v:6.1f} ms ({v / base:4.2f}x)" for k, v in times.items())
        print(f"{path.stem:24s} {cells}   [{gl_name}]")


if __name__ == "__main__":
    main()
