"""What the video tests share: skip where MuJoCo cannot render headless, read an mp4's frames."""

from __future__ import annotations

import os
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest


def egl_or_skip() -> None:
    if os.environ.get("MUJOCO_GL", "") != "egl":
        pytest.skip("set MUJOCO_GL=egl to render MuJoCo headless (tests/conftest.py does)")
    try:
        from mujoco.egl import GLContext

        context = GLContext(16, 16)
        context.make_current()
        context.free()
    except Exception as error:  # no EGL device or library on this machine
        pytest.skip(f"EGL rendering is unavailable here: {error!r}")


def frames(path: str | Path) -> list[np.ndarray]:
    reader = imageio.get_reader(str(path))
    try:
        return [np.asarray(frame) for frame in reader]
    finally:
        reader.close()
