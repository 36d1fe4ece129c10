"""Gymnasium-only continuing tasks: every task of the paper as ``NAME-reset`` / ``NAME-noreset``.

>>> from wrappers import make_env
>>> env = make_env("ContinuingReacher-noreset")

This package imports neither Stable-Baselines3 nor torch, so it can be used on its own.

On Linux without a display (no ``DISPLAY`` or ``WAYLAND_DISPLAY``) and with ``MUJOCO_GL``
unset, importing it sets ``MUJOCO_GL=egl``: MuJoCo then renders headless instead of trying GLFW,
which warns that ``DISPLAY`` is missing. Set ``MUJOCO_GL`` yourself to choose another backend.
"""

import os
import sys


def _headless_default() -> None:
    """``MUJOCO_GL=egl`` where nothing could open a window and nobody chose a backend."""
    no_display = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and no_display and "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "egl"


_headless_default()  # before any task module imports MuJoCo's renderers

# Task modules register themselves on import (one module per task family).
from wrappers import tasks  # noqa: F401, E402  (imports every task module)
from wrappers.registry import (  # noqa: E402
    TaskSpec,
    asset_path,
    get_spec,
    list_tasks,
    make_env,
    register_task,
    task_names,
)

__all__ = [
    "TaskSpec",
    "asset_path",
    "get_spec",
    "list_tasks",
    "make_env",
    "register_task",
    "task_names",
]
