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

:class:`RecordMp4` is the same for an evaluation (``python -m sb3_continuing.evaluate RUN_DIR
--video``): a wrapper that renders after every step and streams the frames to one mp4
(:class:`Mp4Writer`), so a long evaluation never holds its frames in memory.

The training env must be built with ``render_mode="rgb_array"``, e.g.
``make_env("CorridorAnt-noreset", render_mode="rgb_array")``; headless machines need
``MUJOCO_GL=egl`` (or ``osmesa``) for the MuJoCo tasks.

>>> from stable_baselines3 import SAC
>>> from wrappers import make_env
>>> from sb3_continuing.runs.video import VideoRecorderCallback
>>> model = SAC("MlpPolicy", make_env("ContinuingReacher-noreset", render_mode="rgb_array"))
>>> callback = VideoRecorderCallback(every_steps=10_000, video_length=200, video_dir="runs/videos")
>>> # model.learn(100_000, callback=callback)  # writes runs/videos/step_000010000.mp4, ...
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["Mp4Writer", "RecordMp4", "VideoRecorderCallback", "write_mp4"]


class Mp4Writer:
    """An H.264 mp4 (yuv420p, playable everywhere) written frame by frame, never held in memory.

    Frames are RGB ``uint8`` arrays (H, W, 3), all of the first frame's size; odd sizes are
    padded by one edge pixel (yuv420p needs even sizes) rather than rescaled. The file is
    opened at the first frame, so a writer that never gets one writes nothing.

    :param path: file to write; its folder is created.
    :param fps: frames per second.
    """

    def __init__(self, path: str, fps: int = 30) -> None:
        self.path = path
        self.fps = fps
        #: Frames written so far.
        self.n_frames = 0
        self._writer: Any = None
        self._shape: tuple[int, ...] | None = None
        self._pad: tuple[tuple[int, int], ...] = ()

    def append(self, frame: np.ndarray) -> None:
        """Write one frame."""
        frame = np.asarray(frame, dtype=np.uint8)
        if self._shape is None:
            if frame.ndim != 3 or frame.shape[2] != 3:
                raise ValueError(f"frames must be RGB arrays of shape (H, W, 3), got {frame.shape}")
            import imageio.v2 as imageio

            self._shape = frame.shape
            self._pad = ((0, frame.shape[0] % 2), (0, frame.shape[1] % 2), (0, 0))
            os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
            self._writer = imageio.get_writer(
                self.path, fps=self.fps, codec="libx264", macro_block_size=2
            )
        elif frame.shape != self._shape:
            raise ValueError(f"all frames must have shape {self._shape}, got {frame.shape}")
        padded = any(p[1] for p in self._pad)
        self._writer.append_data(np.pad(frame, self._pad, mode="edge") if padded else frame)
        self.n_frames += 1

    def close(self) -> None:
        """Finish the file (a second call does nothing)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def write_mp4(path: str, frames: list[np.ndarray], fps: int = 30) -> str:
    """Write RGB ``uint8`` frames (H, W, 3) to an H.264 mp4 (:class:`Mp4Writer`).

    :param path: file to write; its folder is created.
    :param frames: the frames, all of one size.
    :param fps: frames per second.
    :return: ``path``.
    """
    if not frames:
        raise ValueError("write_mp4 needs at least one frame")
    writer = Mp4Writer(path, fps=fps)
    try:
        for frame in frames:
            writer.append(frame)
    finally:
        writer.close()
    return path


class RecordMp4(gym.Wrapper[Any, Any, Any, Any]):
    """Render the env after every ``reset`` and ``step`` into an mp4, streamed to disk.

    For an evaluation of a task that never ends (``python -m sb3_continuing.evaluate
    RUN_DIR --video``): the whole stream, resets included, in one file, with at most
    ``max_frames`` frames (then it stops recording and the env goes on). The file is
    finished by :meth:`close`. The env must be built with ``render_mode="rgb_array"``.

    :param env: the env to record.
    :param path: the mp4 to write.
    :param fps: frames per second (default: the env's ``metadata["render_fps"]``, else 30,
        so the video plays in simulated real time).
    :param max_frames: stop recording after this many frames (``None``: never).
    """

    def __init__(
        self, env: gym.Env, path: str, fps: int | None = None, max_frames: int | None = None
    ) -> None:
        super().__init__(env)
        if env.render_mode != "rgb_array":
            raise ValueError(
                "RecordMp4 records rendered frames: build the env with render_mode='rgb_array' "
                f"(e.g. make_env(name, render_mode='rgb_array')), got {env.render_mode!r}"
            )
        if max_frames is not None and max_frames < 1:
            raise ValueError(f"max_frames must be a positive integer or None, got {max_frames!r}")
        fps = fps or int(env.metadata.get("render_fps") or 30)
        self.writer = Mp4Writer(path, fps=fps)
        self.max_frames = max_frames

    def _record(self) -> None:
        if self.max_frames is None or self.writer.n_frames < self.max_frames:
            self.writer.append(np.asarray(self.env.render()))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        out = self.env.reset(seed=seed, options=options)
        self._record()
        return out

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        self._record()
        return out

    def close(self) -> None:
        self.writer.close()
        super().close()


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
