"""Headless MuJoCo rendering, detected once.

MuJoCo picks its OpenGL backend when ``mujoco`` is first imported, from ``MUJOCO_GL``.
On a machine with no display and no GPU only OSMesa works (EGL needs a GPU driver,
GLFW a display), so :func:`configure_headless_gl` chooses it before that import when
``libOSMesa`` is installed and nothing else was asked for. ``tamprl/__init__`` calls it.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

INSTALL_HINT = (
    "install Debian's libosmesa6 (apt-get install -y libosmesa6) and run with MUJOCO_GL=osmesa "
    "set before anything imports mujoco"
)


def osmesa_available() -> bool:
    return ctypes.util.find_library("OSMesa") is not None


def configure_headless_gl() -> None:
    if "MUJOCO_GL" in os.environ or "mujoco" in sys.modules:
        return
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and osmesa_available():
        os.environ["MUJOCO_GL"] = "osmesa"


class RenderUnavailable(RuntimeError):
    pass


def _switch_to_osmesa(mujoco) -> None:
    """mujoco was imported before tamprl (``import torchrl.envs`` imports it) and chose
    GLFW, which cannot work without a display: point its renderer at the OSMesa context
    instead. Only possible while PyOpenGL is not yet loaded for another platform."""
    gl_context = getattr(sys.modules[mujoco.Renderer.__module__], "gl_context", None)
    if gl_context is None or getattr(gl_context, "GLContext", None) is None:
        return
    if not gl_context.GLContext.__module__.endswith("glfw"):
        return
    if "OpenGL" in sys.modules and os.environ.get("PYOPENGL_PLATFORM", "").lower() != "osmesa":
        return
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    from mujoco.osmesa import GLContext

    gl_context.GLContext = GLContext


def make_renderer(model, height: int, width: int):
    """A ``mujoco.Renderer``, or an error that says what to install."""
    import mujoco

    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and osmesa_available():
        _switch_to_osmesa(mujoco)
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001 - every backend failure means the same fix
        backend = os.environ.get("MUJOCO_GL", "(unset: GLFW, needs a display)")
        raise RenderUnavailable(f"MuJoCo cannot render offscreen with MUJOCO_GL={backend}: {exc}; {INSTALL_HINT}") from None
