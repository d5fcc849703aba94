"""MuJoCo itself, imported with a headless OpenGL backend chosen first.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when it is first imported, so the
choice is made here, before any part of the plugin imports it. With a display the default
(GLFW) is kept; without one, EGL if Debian's ``libegl1`` (with Mesa's ``libegl-mesa0``) is
installed, else OSMesa (``libosmesa6``); with neither, pictures fall back to the report's
schematic. ``MUJOCO_GL`` set by the user always wins (``MUJOCO_GL=disable``: no rendering).
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from types import ModuleType

#: MuJoCo's backend name per shared library, in order of preference
HEADLESS = (("egl", "EGL"), ("osmesa", "OSMesa"))


def load() -> ModuleType:
    """The ``mujoco`` module (imported once, with ``MUJOCO_GL`` set if it was unset)."""
    if "mujoco" not in sys.modules and "MUJOCO_GL" not in os.environ:
        backend = headless_backend()
        if backend:
            os.environ["MUJOCO_GL"] = backend
    import mujoco

    module: ModuleType = mujoco
    return module


def headless_backend() -> str:
    """The GL backend MuJoCo should use here ('' for its default: there is a display, or no GL)."""
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return ""
    for backend, library in HEADLESS:
        if ctypes.util.find_library(library):
            return backend
    return ""
