"""Frame cost of offscreen rendering at 640x480: ms per frame without and with shadows (and with
shadows + reflections, and with the translucent prediction ghost), on every bundled model,
through the FrameRenderer the videos use (scene update + render + pixel readback + caption).
Variants are interleaved in rounds on one renderer and the median and the minimum over rounds
are printed, with the ratio to the plain variant (no shadows, no reflections, no ghost), so a
loaded shared machine biases all variants alike.

    python bench/bench_render.py [--rounds 5] [--frames 10] [--width 640 --height 480]
"""

from __future__ import annotations

from ballwalk_sim import glselect

glselect.select_gl()  # before mujoco is imported

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402

from ballwalk_sim import render  # noqa: E402
from ballwalk_sim.resources import models_dir  # noqa: E402

VARIANTS = {  # (shadows, reflections, ghost)
    "plain": (False, False, False),
    "ghost": (False, False, True),
    "shadows": (True, False, False),
    "shadows+reflections": (True, True, False),
}


def bench_model(path, args) -> tuple[dict[str, list[float]], str]:
    """ms per frame of each variant, one entry per round."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    opts = render.RenderOptions(width=args.width, height=args.height)
    times: dict[str, list[float]] = {k: [] for k in VARIANTS}
    with render.FrameRenderer(model, opts) as fr:
        fr.frame_camera(data, 1 if model.nbody > 1 else -1)
        flags = fr._renderer.scene.flags
        fr.render(data, "warm-up")
        ghost = render.GhostLayer(model)  # the walker's own pose: every geom drawn twice
        ghost.pose(data.qpos)
        for _ in range(args.rounds):
            for name, (shadows, reflections, with_ghost) in VARIANTS.items():
                flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
                flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = reflections
                g = ghost if with_ghost else None
                fr.render(data, ghost=g)  # the first frame after a flag change is not timed
                start = time.perf_counter()
                for k in range(args.frames):
                    fr.render(data, f"t = {k / 30:6.2f} s   step {k}", ghost=g)
                times[name].append(1000 * (time.perf_counter() - start) / args.frames)
        return times, fr.gl_renderer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--frames", type=int, default=10, help="frames per variant per round")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    args = ap.parse_args()
    print(
        f"MUJOCO_GL={glselect.chosen_backend()}, {args.width}x{args.height}, "
        f"{args.rounds} rounds x {args.frames} frames per variant; ms/frame median (min)"
    )
    for path in sorted(models_dir().glob("*.xml")):
        times, gl_name = bench_model(path, args)
        base = statistics.median(times["plain"])
        cells = "  ".join(
            f"{k} {statistics.median(v):6.1f} ({min(v):5.1f}) {statistics.median(v) / base:4.2f}x"
            for k, v in times.items()
        )
        print(f"{path.stem:20s} {cells}")
    print(f"GL renderer: {gl_name}")


if __name__ == "__main__":
    main()
