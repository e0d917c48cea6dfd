"""Pick an OpenGL platform for MuJoCo before it is imported.

MuJoCo's default tries a window system and fails on a machine without a
display. With no DISPLAY or WAYLAND_DISPLAY we choose EGL (Mesa renders on
the CPU without a window). A value the user set is left alone.
"""

from __future__ import annotations

import os


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def choose_gl_backend() -> str:
    """Set MUJOCO_GL (and PyOpenGL's platform to match) unless already set; return it."""
    if "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "glfw" if has_display() else "egl"
    backend = os.environ["MUJOCO_GL"]
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend
