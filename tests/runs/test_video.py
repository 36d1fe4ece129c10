"""VideoRecorderCallback: mp4 files of the training stream, and rendering that changes nothing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import SAC
from video_frames import egl_or_skip as _egl_or_skip
from video_frames import frames as _frames

from sb3_continuing.runs.video import VideoRecorderCallback, write_mp4
from wrappers import make_env


def test_sac_run_writes_videos_of_the_training_stream(tmp_path: Path) -> None:
    _egl_or_skip()
    env = make_env("ContinuingReacher-noreset", render_mode="rgb_array")
    model = SAC(
        "MlpPolicy",
        env,
        policy_kwargs={"net_arch": [32]},
        learning_starts=100,
        batch_size=32,
        tensorboard_log=str(tmp_path),
        seed=0,
    )
    callback = VideoRecorderCallback(every_steps=100, video_length=10)
    model.learn(300, callback=callback)
    videos = tmp_path / "SAC_1" / "videos"  # the run's folder, as video_dir=None promises
    names = sorted(p.name for p in videos.iterdir())
    # Recordings start at steps 100, 200 and 300; the last one has only the final step's frame.
    assert names == ["step_000000100.mp4", "step_000000200.mp4", "step_000000300.mp4"]
    assert callback.video_paths == [str(videos / n) for n in names]
    lengths = [len(_frames(videos / n)) for n in names]
    assert lengths == [10, 10, 1]
    frames = _frames(videos / names[0])
    assert frames[0].shape == (480, 480, 3)
    # The arm moves during the clip (random-looking early actions): the frames differ.
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1
    env.close()


def test_training_env_must_render_rgb_array(tmp_path: Path) -> None:
    model = SAC("MlpPolicy", make_env("ContinuingReacher-noreset"), policy_kwargs={"net_arch": [8]})
    callback = VideoRecorderCallback(every_steps=10, video_dir=str(tmp_path))
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        model.learn(5, callback=callback)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"every_steps": 0}, ValueError, "every_steps must be a positive integer"),
        ({"every_steps": 10, "video_length": 0}, ValueError, "video_length must be a positive"),
        ({"every_steps": 10, "fps": 2.5}, ValueError, "fps must be a positive integer"),
        ({"every_steps": 10, "env_index": -1}, ValueError, "env_index must be >= 0"),
        ({"every_steps": 10, "env_index": "0"}, TypeError, "env_index must be an integer"),
    ],
)
def test_bad_arguments(kwargs: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        VideoRecorderCallback(**kwargs)


def test_write_mp4_pads_odd_sizes_and_keeps_every_frame(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    frames = [np.full((21, 33, 3), 40 * i, dtype=np.uint8) for i in range(5)]
    frames[2] = rng.integers(0, 255, size=(21, 33, 3), dtype=np.uint8)
    path = write_mp4(str(tmp_path / "sub" / "clip.mp4"), frames, fps=10)
    read = _frames(path)
    assert len(read) == 5
    assert read[0].shape == (22, 34, 3)
    assert abs(int(read[4][5, 5, 0]) - 160) <= 3  # lossy, but close to the grey level written
    with pytest.raises(ValueError, match="at least one frame"):
        write_mp4(str(tmp_path / "empty.mp4"), [])
    with pytest.raises(ValueError, match="all frames must have shape"):
        write_mp4(str(tmp_path / "mixed.mp4"), [frames[0], np.zeros((8, 8, 3), np.uint8)])


@pytest.mark.parametrize(
    "name",
    [
        "ContinuingReacher-noreset",
        "ContinuingFetchReach-noreset",
        "ContinuingPointMaze-noreset",
        "DMC-reacher-easy-noreset",
        "BallPullUp-noreset",
    ],
)
def test_rendering_does_not_change_the_trajectory(name: str) -> None:
    # The callback renders the training env itself, so rendering must be read-only.
    if name != "BallPullUp-noreset":
        _egl_or_skip()
    rendered, plain = make_env(name, render_mode="rgb_array"), make_env(name)
    rendered.reset(seed=0)
    plain.reset(seed=0)
    rng = np.random.default_rng(0)
    shape = rendered.action_space.shape
    for _ in range(15):
        action = rng.uniform(-1, 1, size=shape).astype(np.float32)
        a = rendered.step(action)
        frame = rendered.render()
        b = plain.step(action)
        assert frame is not None
        assert frame.dtype == np.uint8
        if isinstance(a[0], dict):
            for key in a[0]:
                np.testing.assert_array_equal(a[0][key], b[0][key])
        else:
            np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
    rendered.close()
    plain.close()
