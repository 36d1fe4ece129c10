"""Videos of the training stream: see what a robot that is never reset is doing.

:class:`VideoRecorderCallback` records, every ``every_steps`` environment steps, the next
``video_length`` frames of the **training** env itself and writes them as an mp4 under the
run's folder (``<run>/videos/step_000010000.mp4``).

Why the training env and not a separate copy: in a run without resets the interesting thing is
the state the learner has driven its robot into (pressed against a wall, folded on its back,
the ball lying below the line); a copy of the task starts fresh and shows none of it, and
resetting the training env to record would be an embodiment reset the run must not have. The
callback only *renders* the training env (``env_method("render")``), which reads the simulator
and changes nothing, so a run with videos follows the same trajectory as one without (tested
for this package's MuJoCo tasks).

The training env must be built with ``render_mode="rgb_array"``, e.g.
``make_env("CorridorAnt-noreset", render_mode="rgb_array")``; headless machines need
``MUJOCO_GL=egl`` (or ``osmesa``) for the MuJoCo tasks.

>>> from stable_baselines3 import SAC
>>> from wrappers import make_env
>>> from sb3_continuing.video import VideoRecorderCallback
>>> model = SAC("MlpPolicy", make_env("ContinuingReacher-noreset", render_mode="rgb_array"))
>>> callback = VideoRecorderCallback(every_steps=10_000, video_length=200, video_dir="runs/videos")
>>> # model.learn(100_000, callback=callback)  # writes runs/videos/step_000010000.mp4, ...
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["VideoRecorderCallback", "write_mp4"]


def write_mp4(path: str, frames: list[np.ndarray], fps: int = 30) -> str:
    """Write RGB ``uint8`` frames (H, W, 3) to an H.264 mp4 (yuv420p, playable everywhere).

    Odd frame sizes are padded by one edge pixel (yuv420p needs even sizes) rather than
    rescaled.

    :param path: file to write; its folder is created.
    :param frames: the frames, all of one size.
    :param fps: frames per second.
    :return: ``path``.
    """
    import imageio.v2 as imageio

    if not frames:
        raise ValueError("write_mp4 needs at least one frame")
    first = np.asarray(frames[0])
    if first.ndim != 3 or first.shape[2] != 3:
        raise ValueError(f"frames must be RGB arrays of shape (H, W, 3), got {first.shape}")
    pad = ((0, first.shape[0] % 2), (0, first.shape[1] % 2), (0, 0))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    writer = imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=2)
    try:
        for frame in frames:
            frame = np.asarray(frame, dtype=np.uint8)
            if frame.shape != first.shape:
                raise ValueError(f"all frames must have shape {first.shape}, got {frame.shape}")
            writer.append_data(np.pad(frame, pad, mode="edge") if any(p[1] for p in pad) else frame)
    finally:
        writer.close()
    return path


class VideoRecorderCallback(BaseCallback):
    """Every ``every_steps`` steps, record the next ``video_length`` frames of the training env.

    A recording starts at the first step whose ``num_timesteps`` reaches the next multiple of
    ``every_steps`` and is written to ``video_dir/step_<that step, 9 digits>.mp4`` once it has
    ``video_length`` frames (or when training ends, with the frames it has). Each frame is
    rendered after an environment step, so the video shows the run as it happens, time-based
    resets of a ``-reset`` task included.

    :param every_steps: steps between the starts of two recordings.
    :param video_length: frames per video.
    :param video_dir: folder of the videos; ``None`` uses ``<logger folder>/videos`` (the run's
        TensorBoard folder when ``tensorboard_log`` is set), else ``./videos``.
    :param fps: frames per second of the mp4.
    :param env_index: which of a vectorized env's copies to record.
    :param verbose: 1 prints each file written.
    """

    def __init__(
        self,
        every_steps: int,
        video_length: int = 200,
        video_dir: str | None = None,
        fps: int = 30,
        env_index: int = 0,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose=verbose)
        for name, value in (
            ("every_steps", every_steps),
            ("video_length", video_length),
            ("fps", fps),
        ):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if isinstance(env_index, bool) or not isinstance(env_index, (int, np.integer)):
            raise TypeError(f"env_index must be an integer, got {env_index!r}")
        if env_index < 0:
            raise ValueError(f"env_index must be >= 0, got {env_index!r}")
        self.every_steps = int(every_steps)
        self.video_length = int(video_length)
        self.video_dir = video_dir
        self.fps = int(fps)
        self.env_index = int(env_index)
        #: Paths of the videos written so far.
        self.video_paths: list[str] = []
        self._frames: list[np.ndarray] = []
        self._recording_since: int | None = None
        self._next_start = self.every_steps

    # ------------------------------------------------------------------ SB3 hooks
    def _on_training_start(self) -> None:
        env = self.training_env
        if self.env_index >= env.num_envs:
            raise ValueError(f"env_index {self.env_index} is out of range for {env.num_envs} envs")
        mode = env.get_attr("render_mode", indices=[self.env_index])[0]
        if mode != "rgb_array":
            raise ValueError(
                "VideoRecorderCallback records the training env's own frames: build it with "
                f"render_mode='rgb_array' (e.g. make_env(name, render_mode='rgb_array')), "
                f"got render_mode={mode!r}"
            )
        if self.video_dir is None:
            log_dir = self.logger.get_dir() if self.logger is not None else None
            self.video_dir = os.path.join(log_dir or ".", "videos")
        # A resumed run (num_timesteps > 0) records at the next multiple, not at once.
        steps = self.num_timesteps
        self._next_start = (steps // self.every_steps + 1) * self.every_steps

    def _on_step(self) -> bool:
        if self._recording_since is None and self.num_timesteps >= self._next_start:
            self._recording_since = self.num_timesteps
            self._frames = []
            while self._next_start <= self.num_timesteps:
                self._next_start += self.every_steps
        if self._recording_since is not None:
            self._frames.append(self._render())
            if len(self._frames) >= self.video_length:
                self._write()
        return True

    def _on_training_end(self) -> None:
        if self._recording_since is not None and self._frames:
            self._write()

    # ------------------------------------------------------------------ helpers
    def _render(self) -> np.ndarray:
        frame: Any = self.training_env.env_method("render", indices=[self.env_index])[0]
        if frame is None:
            raise RuntimeError("the training env's render() returned None (no rgb_array mode)")
        return np.asarray(frame, dtype=np.uint8)

    def _write(self) -> None:
        assert self.video_dir is not None
        assert self._recording_since is not None
        path = os.path.join(self.video_dir, f"step_{self._recording_since:09d}.mp4")
        write_mp4(path, self._frames, fps=self.fps)
        self.video_paths.append(path)
        if self.verbose >= 1:
            print(f"VideoRecorderCallback: wrote {len(self._frames)} frames to {path}")
        self._frames = []
        self._recording_since = None
