"""Gymnasium-only continuing tasks: every task of the paper as ``NAME-reset`` / ``NAME-noreset``.

>>> from wrappers import make_env
>>> env = make_env("ContinuingReacher-noreset")

This package imports neither Stable-Baselines3 nor torch, so it can be used on its own.
"""

# Task modules register themselves on import (one module per task family).
from wrappers import tasks  # noqa: F401  (imports every task module)
from wrappers.registry import (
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
