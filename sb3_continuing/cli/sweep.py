"""``python -m sb3_continuing.sweep``: the command of :mod:`sb3_continuing.experiments.sweep`."""

from __future__ import annotations

import os
import sys
from typing import Any

from sb3_continuing.experiments.sweep import main

__all__ = ["main"]


def __getattr__(name: str) -> Any:
    """The other names of ``sb3_continuing.experiments.sweep`` as it was before the rooms."""
    import importlib

    return getattr(importlib.import_module("sb3_continuing.experiments.sweep"), name)


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
