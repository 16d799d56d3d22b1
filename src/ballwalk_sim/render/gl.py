"""The OpenGL context behind offscreen rendering: headless EGL or OSMesa, never a window.

``glselect`` chooses ``MUJOCO_GL`` before mujoco is imported; if mujoco was imported first on a
machine without a display, ``headless_context_class`` swaps the EGL or OSMesa context class in
at render time. ``is_software_renderer`` tells Mesa's CPU rasterisers from a GPU, so the frame
renderer can leave shadows and reflections off where they cost most of a frame.
"""

from __future__ import annotations

import os

from ballwalk_sim import glselect
from ballwalk_sim.errors import BallwalkError

_SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software", "lavapipe")


class RenderUnavailable(BallwalkError):
    """No OpenGL context can be created (the message says how to get one, in one line)."""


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


def gl_renderer_name() -> str:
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
