"""One frame of a MuJoCo state: render options, the tracking camera, floor distance ticks,
marked contact points, an optional translucent ghost (a second pose of the same walker) and
the caption band.

The camera is a free camera looking along +y at the sagittal (x-z) plane, so +x (walking
direction) points right and +z up; its look-at point follows the x coordinate of the walker's
``TRACK_BODY`` while its height and distance stay fixed (framed from the first frame), so the
floor visibly moves past a walker that progresses.

The ghost is the walker's own model with every moving geom recoloured (one translucent colour,
materials dropped) and posed by another qpos (a prediction); its geoms are added to the same
scene with ``mjv_addGeoms`` (dynamic category only: the floor is drawn once), so it is lit,
depth-sorted and framed exactly like the simulated walker.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ballwalk_sim import glselect
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.render.gl import (
    RenderUnavailable,
    gl_renderer_name,
    headless_context_class,
    is_software_renderer,
)

MAX_FRAME_SIDE = 8192  # px: 4x 4K; larger offscreen framebuffers fail on common GL backends
GHOST_RGBA = (1.0, 0.2, 0.85, 0.4)  # translucent magenta
CONTACT_RGBA = (1.0, 0.1, 0.1, 1.0)  # simulated contact points: red
GHOST_CONTACT_RGBA = (0.85, 0.0, 0.75, 0.9)  # the ghost's contact points: magenta
CONTACT_MARK = 0.012  # contact sphere radius per metre of camera distance
CAPTION_HEADROOM = 0.12  # fraction of the view height the walker sits lower (caption room)
GHOST_SHIFT = 0.01  # the ghost is drawn this fraction of the camera distance nearer the camera


@dataclass(frozen=True)
class RenderOptions:
    """How a trace becomes frames.

    width, height: pixels (even numbers, as the video codecs need). fps: video frames per
    second. speed: simulated seconds per video second (0.5 = slow motion). shadows,
    reflections: None = automatic (on for a hardware GPU, off for a software renderer).
    caption: overlay walker, time, step, phase and status. distance (m), elevation (deg,
    negative looks down), azimuth (deg; 90 looks along +y): camera; distance None frames the
    walker automatically. max_seconds: render only the first this-many simulated seconds.
    hold_s: seconds the last frame (with the final status) is held. markers: spacing (m) of
    distance ticks drawn on the floor (z = 0) across the walking direction, so progress is
    visible even on an untextured floor (every 4th tick longer); None for none. contacts:
    mark the active contact points (red; the ghost's magenta).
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
    contacts: bool = True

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
        # h264 and vp9 (yuv420p) need even sizes
        return replace(self, width=self.width // 2 * 2, height=self.height // 2 * 2)


def _subtree(model, roots: Iterable[int]) -> set[int]:
    """The bodies ``roots`` and all their descendants."""
    out = set(roots)
    for b in range(model.nbody):  # parents have lower ids than their children
        if model.body_parentid[b] in out and b > 0:
            out.add(b)
    return out


class GhostLayer:
    """A translucent second pose of the walker: the same model recoloured, its own MjData.

    ``show(hidden)`` chooses the bodies (with their subtrees, by name) the ghost does not draw,
    e.g. a leg the predicting model does not contain.
    """

    def __init__(self, model, rgba: tuple[float, ...] = GHOST_RGBA) -> None:
        import mujoco

        gm = copy.copy(model)  # a separate MjModel: recolouring leaves the walker's alone
        moving = gm.geom_bodyid > 0
        self._visible = moving & (gm.geom_rgba[:, 3] > 0) & (gm.geom_group < 3)
        self._rgba = np.asarray(rgba, dtype=np.float32)
        gm.geom_matid[:] = -1
        self.model = gm
        self.data = mujoco.MjData(gm)
        self.option = mujoco.MjvOption()
        self.perturb = mujoco.MjvPerturb()
        self._masks: dict[tuple[str, ...], np.ndarray] = {}
        self.drawn = self._visible.copy()  # geoms the ghost shows
        self.show(())

    def _mask(self, hidden: tuple[str, ...]) -> np.ndarray:
        import mujoco

        if hidden not in self._masks:
            ids = []
            for name in hidden:
                body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
                if body < 0:
                    raise BallwalkError(f"ghost: body '{name}' not in the model")
                ids.append(body)
            gone = np.isin(self.model.geom_bodyid, list(_subtree(self.model, ids)))
            self._masks[hidden] = self._visible & ~gone
        return self._masks[hidden]

    def show(self, hidden: tuple[str, ...]) -> None:
        """Draw every moving geom of the walker except those of the ``hidden`` bodies."""
        self.drawn = self._mask(tuple(hidden))
        self.model.geom_rgba[:] = 0.0
        self.model.geom_rgba[self.drawn] = self._rgba

    def pose(self, qpos: np.ndarray) -> None:
        """Put the ghost at ``qpos`` (kinematics and contacts computed)."""
        import mujoco

        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)

    def add_to(self, scene, shift: np.ndarray | None = None) -> range:
        """Append the ghost's geoms to ``scene``, moved by ``shift`` (m, world frame; e.g. a
        little towards the camera, so coincident surfaces do not z-fight); returns their scene
        indices."""
        import mujoco

        n0 = scene.ngeom
        mujoco.mjv_addGeoms(
            self.model,
            self.data,
            self.option,
            self.perturb,
            int(mujoco.mjtCatBit.mjCAT_DYNAMIC),
            scene,
        )
        if shift is not None:
            for i in range(n0, scene.ngeom):
                scene.geoms[i].pos += shift
        return range(n0, scene.ngeom)


def add_sphere(scene, pos: np.ndarray, radius: float, rgba: tuple[float, ...]) -> bool:
    """Append one sphere to ``scene`` (False when the scene is full)."""
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return False
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius, 0.0, 0.0]),
        np.asarray(pos, dtype=float),
        np.eye(3).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )
    scene.ngeom += 1
    return True


def contact_points(model, data, drawn: np.ndarray | None = None) -> list[np.ndarray]:
    """World positions (m) of the active contacts (distance <= 0) of ``data``; with ``drawn``
    (a per-geom mask) only contacts whose geoms are both drawn or static (the floor)."""
    points = []
    for i in range(data.ncon):
        c = data.contact[i]
        if c.dist > 0:
            continue
        if drawn is not None:
            g1, g2 = int(c.geom1), int(c.geom2)
            if not all(drawn[g] or model.geom_bodyid[g] == 0 for g in (g1, g2)):
                continue
        points.append(np.array(c.pos, dtype=float))
    return points


class FrameRenderer:
    """A ``mujoco.Renderer`` with this project's camera, flags, markers, optional ghost and
    caption; use as a context."""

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
        self.gl_renderer = gl_renderer_name()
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
        self.ghost_geoms: range = range(0)  # scene indices of the last frame's ghost

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    @property
    def scene(self):
        """The last frame's ``MjvScene`` (geoms as drawn)."""
        return self._renderer.scene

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
        tan_half = math.tan(math.radians(float(m.vis.global_.fovy)) / 2)
        if self.options.distance is not None:
            self.camera.distance = self.options.distance
        else:
            aspect = self.options.width / self.options.height
            d_vertical = 1.7 * height / (2 * tan_half)
            d_horizontal = 2.2 * width / (2 * tan_half * aspect)
            self.camera.distance = max(d_vertical, d_horizontal)
        # the walker sits below the caption band (the same framing with the caption off, so
        # the caption only ever changes its band): the view is raised by part of its height
        view_height = 2 * self.camera.distance * tan_half
        self.lookat_z = 0.5 * (zlo + zhi) + CAPTION_HEADROOM * view_height
        self.track_body = track_body

    def render(self, data, caption: str | None = None, ghost: GhostLayer | None = None):
        """One RGB frame (H, W, 3) uint8 of ``data`` (kinematics already computed), with
        ``ghost`` (already posed) drawn translucent in the same scene."""
        x = float(data.xpos[self.track_body, 0]) if self.track_body >= 0 else 0.0
        y = float(data.xpos[self.track_body, 1]) if self.track_body >= 0 else 0.0
        self.camera.lookat[:] = (x, y, self.lookat_z)
        self._renderer.update_scene(data, camera=self.camera)
        scene = self._renderer.scene
        if self.options.markers:
            self._add_markers(x)
        self.ghost_geoms = range(0)
        if ghost is not None:
            self.ghost_geoms = ghost.add_to(scene, self.towards_camera(GHOST_SHIFT))
        if self.options.contacts:
            radius = CONTACT_MARK * self.camera.distance
            for p in contact_points(self.model, data):
                add_sphere(scene, p, radius, CONTACT_RGBA)
            if ghost is not None:
                for p in contact_points(ghost.model, ghost.data, ghost.drawn):
                    add_sphere(scene, p, 0.8 * radius, GHOST_CONTACT_RGBA)
        image = self._renderer.render()
        if caption:
            image = draw_caption(image, caption)
        return image

    def towards_camera(self, fraction: float) -> np.ndarray:
        """The vector (m) from the look-at point towards the camera, ``fraction`` of the
        camera distance long."""
        az, el = math.radians(self.camera.azimuth), math.radians(self.camera.elevation)
        forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        return -fraction * self.camera.distance * forward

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


@functools.cache
def caption_font(size: int):
    """Pillow's default font at ``size`` px (loaded once per size: loading costs a frame's
    worth of time)."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizes
        return ImageFont.load_default()


def draw_caption(image: np.ndarray, text: str) -> np.ndarray:
    """Draw ``text`` (one or more lines) on a dark band at the top-left of ``image``."""
    from PIL import Image, ImageDraw

    size = max(10, image.shape[0] // 30)
    font = caption_font(size)
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil, "RGBA")
    pad = max(3, size // 3)
    text = wrap_lines(text, lambda s: draw.textlength(s, font=font), image.shape[1] - 2 * pad)
    box = draw.multiline_textbbox((0, 0), text, font=font)
    draw.rectangle((0, 0, box[2] + 2 * pad, box[3] + 2 * pad), fill=(0, 0, 0, 150))
    draw.multiline_text((pad, pad), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(pil)


def wrap_lines(text: str, width_of, max_width: float) -> str:
    """``text`` with each line broken at spaces so that ``width_of(line)`` (px) fits
    ``max_width``; continuation lines are indented two spaces."""
    out = []
    for line in text.splitlines():
        if width_of(line) <= max_width:
            out.append(line)
            continue
        words, current = line.split(" "), ""
        for word in words:
            trial = f"{current} {word}" if current else word
            if current and width_of(trial) > max_width:
                out.append(current)
                current = "  " + word
            else:
                current = trial
        out.append(current)
    return "\n".join(out)
