"""Choose MuJoCo's OpenGL backend (``MUJOCO_GL``) before ``mujoco`` is first imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``import mujoco`` runs, and binds its offscreen
``GLContext`` class then. On a headless Linux machine its default (GLFW) cannot open a window, so
the choice has to be made before any module imports mujoco. How this project makes it:

* ``cli.py`` imports this module as its very first project import. Importing it calls
  ``select_for_argv(sys.argv[1:])``, which only acts when the command line asks for pixels
  (``ballwalk render``, ``ballwalk validate``, ``--video``): it probes EGL, then OSMesa, each in a
  short subprocess (a broken driver cannot crash this process), and sets ``MUJOCO_GL`` to the
  first that creates a context. A value the user already set is always kept.
* Scripts and notebooks call ``select_gl()`` before importing mujoco (or anything that does).
* If mujoco was imported first anyway, ``render.py`` swaps the headless context class in at
  render time (``headless_context_class``), so rendering still works; it never needs a display.

No mujoco import happens here. The chosen backend (or ``None``) is also kept in
``BALLWALK_GL`` in the environment, so child processes skip the probe.
"""

from __future__ import annotations

import os
import subprocess
import sys

BACKENDS = ("egl", "osmesa")
HOW_TO_GET_ONE = (
    "no OpenGL backend for offscreen rendering (tried MUJOCO_GL=egl and osmesa): install one, "
    "e.g. `apt-get install libegl1 libgl1-mesa-dri` (EGL, GPU or Mesa) or `apt-get install "
    "libosmesa6` (OSMesa), or set MUJOCO_GL yourself"
)
_RENDER_COMMANDS = ("render", "validate")
_ENV_RESULT = "BALLWALK_GL"
_NONE = "none"

# Each probe creates and frees a tiny context exactly the way mujoco.Renderer will.
_PROBE = {
    "egl": "from mujoco.egl import GLContext as C; c = C(16, 16); c.make_current(); c.free()",
    "osmesa": (
        "from mujoco.osmesa import GLContext as C; import OpenGL.arrays.nones as n; "
        "n.NoneHandler().register([type(None)]); c = C(16, 16); c.make_current(); c.free()"
    ),
}


def probe(backend: str, timeout_s: float = 30.0) -> bool:
    """True when an offscreen context of ``backend`` ('egl' or 'osmesa') can be created."""
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE[backend]],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            timeout=timeout_s,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def select_gl(candidates: tuple[str, ...] = BACKENDS) -> str | None:
    """Set ``MUJOCO_GL`` to the first working headless backend; return it (None: none works).

    A ``MUJOCO_GL`` already in the environment is returned unchanged (the user's choice wins).
    Call this before mujoco is imported; afterwards it only reports (mujoco has already bound
    its context class, see ``render.headless_context_class``).
    """
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    if user:
        return user
    cached = os.environ.get(_ENV_RESULT)
    if cached is None:
        cached = next((b for b in candidates if probe(b)), None) or _NONE
        os.environ[_ENV_RESULT] = cached
    if cached == _NONE:
        return None
    if "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = cached
    return cached


def chosen_backend() -> str | None:
    """The backend in effect or selected for this process (None if none is known to work)."""
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    if user:
        return user
    cached = os.environ.get(_ENV_RESULT)
    if cached is None:
        return select_gl()
    return None if cached == _NONE else cached


def wants_rendering(argv: list[str]) -> bool:
    """Does this ``ballwalk`` command line produce pixels (render, validate or --video)?"""
    positional = [a for a in argv if not a.startswith("-")]
    return bool(positional and positional[0] in _RENDER_COMMANDS) or any(
        a == "--video" or a.startswith("--video=") for a in argv
    )


def select_for_argv(argv: list[str]) -> str | None:
    """Select a backend only when the command line renders and mujoco is not loaded yet."""
    if "mujoco" in sys.modules or not wants_rendering(argv):
        return None
    return select_gl()


select_for_argv(sys.argv[1:])
