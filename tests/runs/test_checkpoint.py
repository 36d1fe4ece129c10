"""Checkpoint folders: schedule, rotation, manifest, damage detection and fallback, what is
saved (replay buffer rows, generators, simulator, Monitor), the directory lock, log reopening."""

from __future__ import annotations

import csv
import hashlib
import json
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.runs.checkpoint import (
    BUFFER_FILE,
    MANIFEST,
    MODEL_FILE,
    STATE_FILE,
    CheckpointCallback,
    CheckpointWarning,
    CorruptCheckpointError,
    latest_checkpoint,
    list_checkpoints,
    verify_checkpoint,
    write_checkpoint,
)
from sb3_continuing.runs.resume import load_checkpoint, open_logger, trim_progress_csv

TINY = dict(
    learning_starts=20,
    batch_size=8,
    buffer_size=500,
    policy_kwargs=dict(net_arch=[4]),
    seed=0,
    log_interval_steps=50,
    device="cpu",
)


def _steps(directory: Path) -> list[int]:
    return [json.loads((p / MANIFEST).read_text())["step"] for p in list_checkpoints(directory)]


@pytest.fixture(scope="module")
def three_checkpoints(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run of 250 steps with checkpoints every 100 and keep=3: steps 100, 200, 250."""
    directory = tmp_path_factory.mktemp("ckpt") / "run"
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    model.learn(250, callback=CheckpointCallback(directory, interval_steps=100, keep=3))
    return directory


def _copy(src: Path, tmp_path: Path) -> Path:
    import shutil

    dst = tmp_path / "copy"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".lock"))
    return dst


def test_interval_end_and_rotation(tmp_path: Path, three_checkpoints: Path) -> None:
    assert _steps(three_checkpoints) == [100, 200, 250]
    assert [p.name for p in list_checkpoints(three_checkpoints)] == [
        "step_000000000100",
        "step_000000000200",
        "step_000000000250",
    ]
    # keep=2 (the default) deletes the oldest after each new one
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    model.learn(250, callback=CheckpointCallback(tmp_path / "k2", interval_steps=100))
    assert _steps(tmp_path / "k2") == [200, 250]
    assert not list((tmp_path / "k2").glob(".tmp-*"))


def test_manifest_holds_sizes_and_sha256(three_checkpoints: Path) -> None:
    folder = list_checkpoints(three_checkpoints)[-1]
    manifest = verify_checkpoint(folder)
    assert manifest["step"] == 250
    assert manifest["total_timesteps"] == 250
    assert manifest["algo"] == "sb3_continuing.sac.continuing_sac.ContinuingSAC"
    for name in (MODEL_FILE, BUFFER_FILE, STATE_FILE):
        data = (folder / name).read_bytes()
        assert manifest["files"][name] == {
            "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
        }


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _flip(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


DAMAGE = {
    "truncated model.zip": (MODEL_FILE, _truncate),
    "flipped byte in replay_buffer.pkl": (BUFFER_FILE, _flip),
    "deleted state.pkl": (STATE_FILE, lambda p: p.unlink()),
    "deleted manifest.json": (MANIFEST, lambda p: p.unlink()),
    "manifest.json not JSON": (MANIFEST, lambda p: p.write_text("{not json")),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_damaged_newest_is_skipped_with_a_warning_naming_the_file(
    tmp_path: Path, three_checkpoints: Path, damage: str
) -> None:
    directory = _copy(three_checkpoints, tmp_path)
    newest = list_checkpoints(directory)[-1]
    name, hurt = DAMAGE[damage]
    hurt(newest / name)
    with pytest.raises(CorruptCheckpointError, match=name.replace(".", r"\.")):
        verify_checkpoint(newest)
    with pytest.warns(CheckpointWarning, match=rf"step_000000000250.*{name}"):
        chosen = latest_checkpoint(directory)
    assert chosen.name == "step_000000000200"


def test_load_falls_back_to_the_previous_checkpoint(
    tmp_path: Path, three_checkpoints: Path
) -> None:
    directory = _copy(three_checkpoints, tmp_path)
    _flip(list_checkpoints(directory)[-1] / MODEL_FILE)
    with pytest.warns(CheckpointWarning, match="model.zip"):
        model = load_checkpoint(directory, env=CountingEnv())
    assert model.num_timesteps == 200
    assert model.replay_buffer.pos == 200


def test_every_checkpoint_damaged_or_none(tmp_path: Path, three_checkpoints: Path) -> None:
    directory = _copy(three_checkpoints, tmp_path)
    for folder in list_checkpoints(directory):
        (folder / MANIFEST).unlink()
    with (
        pytest.warns(CheckpointWarning),
        pytest.raises(CorruptCheckpointError, match="every checkpoint"),
    ):
        latest_checkpoint(directory)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        latest_checkpoint(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no checkpoint in"):
        latest_checkpoint(tmp_path / "empty")


def test_partial_write_is_invisible_and_cleaned(tmp_path: Path, three_checkpoints: Path) -> None:
    directory = _copy(three_checkpoints, tmp_path)
    partial = directory / ".tmp-step_000000000300-12345"
    partial.mkdir()
    (partial / MODEL_FILE).write_bytes(b"half a zip")
    assert latest_checkpoint(directory).name == "step_000000000250"
    model = load_checkpoint(directory, env=CountingEnv())
    model.learn(10, reset_num_timesteps=False, callback=CheckpointCallback(directory, None))
    assert not partial.exists()
    assert _steps(directory)[-1] == 260


class _StateFails(BaseCallback):
    """A callback whose checkpoint state cannot be taken (after model.zip and the buffer)."""

    def _on_step(self) -> bool:
        return True

    def get_checkpoint_state(self) -> dict:
        raise RuntimeError("no state today")


def test_a_failed_write_leaves_no_partial_folder(tmp_path: Path) -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    model.learn(30)
    with pytest.raises(RuntimeError, match="no state today"):
        write_checkpoint(model, tmp_path, callbacks=[_StateFails()])
    assert list(tmp_path.iterdir()) == []
    write_checkpoint(model, tmp_path)  # the next one is written as usual
    assert _steps(tmp_path) == [30]


def test_a_run_folder_with_checkpoints_inside_resolves(
    tmp_path: Path, three_checkpoints: Path
) -> None:
    run = tmp_path / "run"
    run.mkdir()
    _copy(three_checkpoints, tmp_path).rename(run / "checkpoints")
    assert latest_checkpoint(run).name == "step_000000000250"
    single = run / "checkpoints" / "step_000000000100"
    assert latest_checkpoint(single) == single  # a checkpoint folder itself: used as is


def test_replay_buffer_file_holds_only_the_filled_rows(tmp_path: Path) -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **{**TINY, "buffer_size": 200_000})
    model.learn(30)
    folder = write_checkpoint(model, tmp_path)
    # 200 000 rows of (2 obs + 1 action + 1 reward) float32 would be >3 MB
    assert (folder / BUFFER_FILE).stat().st_size < 100_000
    loaded = load_checkpoint(tmp_path, env=CountingEnv())
    for key in ("observations", "actions", "rewards"):
        saved, back = getattr(model.replay_buffer, key), getattr(loaded.replay_buffer, key)
        assert back.shape == saved.shape
        np.testing.assert_array_equal(back, saved)
    assert loaded.replay_buffer.pos == 30
    assert not loaded.replay_buffer.full


def _draws() -> tuple[float, float, float]:
    return random.random(), float(np.random.rand()), float(th.rand(1))  # noqa: NPY002


def test_generators_simulator_and_monitor_come_back(tmp_path: Path) -> None:
    model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-reset"), **TINY)
    model.learn(70)  # 70 steps: one time-based reset (period 50), 20 steps into the next
    write_checkpoint(model, tmp_path)
    states = random.getstate(), np.random.get_state(), th.get_rng_state()  # noqa: NPY002
    expected = _draws()
    expected_action = model.action_space.sample()
    random.setstate(states[0])
    np.random.set_state(states[1])  # noqa: NPY002
    th.set_rng_state(states[2])
    _draws()  # move every generator on: the load must put them back
    loaded = load_checkpoint(tmp_path)  # env=None: rebuilt from the saved spec
    assert _draws() == expected
    np.testing.assert_array_equal(loaded.action_space.sample(), expected_action)
    env = loaded.get_env().envs[0]
    monitor = env if isinstance(env, Monitor) else None
    assert monitor is not None
    assert not monitor.needs_reset
    assert monitor.total_steps == 70
    assert len(monitor.rewards) == 20
    assert env.get_wrapper_attr("_elapsed_steps") == 20
    original = model.get_env().envs[0].unwrapped
    np.testing.assert_array_equal(env.unwrapped.data.qpos, original.data.qpos)
    np.testing.assert_array_equal(loaded._last_obs, model._last_obs)


def test_bad_arguments_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="interval_steps must be a positive int"):
        CheckpointCallback(tmp_path, interval_steps=0)
    with pytest.raises(ValueError, match="keep must be an int >= 1"):
        CheckpointCallback(tmp_path, keep=0)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="is not a folder"):
        CheckpointCallback(tmp_path / "file")


def test_a_fresh_run_refuses_a_folder_of_another_run(
    tmp_path: Path, three_checkpoints: Path
) -> None:
    directory = _copy(three_checkpoints, tmp_path)
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    with pytest.raises(ValueError, match="holds checkpoints of another run"):
        model.learn(10, callback=CheckpointCallback(directory, interval_steps=5))


def test_one_process_per_directory(tmp_path: Path) -> None:
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
            "fcntl.flock(fd, fcntl.LOCK_EX); os.write(fd, b'4242'); print('locked', flush=True); "
            "time.sleep(60)",
            str(tmp_path / ".lock"),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None
        assert holder.stdout.readline().strip() == "locked"
        model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
        with pytest.raises(ValueError, match=r"in use by another process \(pid 4242\)"):
            model.learn(5, callback=CheckpointCallback(tmp_path))
    finally:
        holder.kill()
        holder.wait()
    time.sleep(0.05)
    model.learn(5, callback=CheckpointCallback(tmp_path))  # the lock died with its process
    assert _steps(tmp_path) == [5]


def test_logs_reopen_without_doubled_steps(tmp_path: Path) -> None:
    csv_path = tmp_path / "progress.csv"
    csv_path.write_text(
        "time/total_timesteps,continuing/avg_reward\n100,1.0\n200,2.0\n300,3.0\n400,4.0\n"
    )
    assert trim_progress_csv(csv_path, 250) == (
        ["time/total_timesteps", "continuing/avg_reward"],
        2,
    )
    logger = open_logger(tmp_path, ["csv"], resume_step=250)
    logger.record("time/total_timesteps", 300)
    logger.record("continuing/avg_reward", 3.5)
    logger.record("continuing/r_bar", 0.1)  # a new column: SB3 rewrites the header
    logger.dump(300)
    logger.close()
    lines = csv_path.read_text().splitlines()
    assert lines[1:3] == ["100,1.0,", "200,2.0,"]
    assert lines[0].split(",")[:2] == ["time/total_timesteps", "continuing/avg_reward"]
    assert lines[3].split(",")[:2] == ["300", "3.5"]
    assert len(lines) == 4


# ----------------------------------------------------------------------------- the CLI
def test_cli_resume_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from sb3_continuing.cli.train import main

    cases = {
        ("--resume", str(tmp_path / "gone")): "does not exist",
        ("--resume", str(tmp_path)): "has no config.yml (not a run folder)",
        ("--env", "ContinuingReacher-reset", "--checkpoint-interval-steps", "-1"): ">= 0",
        (): "--env is required (or --resume DIR",
    }
    for argv, expected in cases.items():
        assert main(list(argv)) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1
        assert expected in err


def test_run_experiment_resumes_a_run_folder(tmp_path: Path) -> None:
    from sb3_continuing.runs.config import load_run_config
    from sb3_continuing.runs.driver import load_run_dir_config, run_experiment

    hyper = {k: v for k, v in TINY.items() if k not in ("seed", "device")}
    config = load_run_config(
        "ContinuingReacher-noreset", n_timesteps=100, seed=0, hyperparams=hyper
    )
    first = run_experiment(config, run_dir=tmp_path / "run", checkpoint_interval_steps=50)
    assert _steps(tmp_path / "run" / "checkpoints") == [50, 100]
    config = load_run_dir_config(first.run_dir)
    config.n_timesteps = 150
    second = run_experiment(config, run_dir=tmp_path / "other", resume=first.run_dir)
    assert second.run_dir == first.run_dir  # continues in place
    assert second.num_timesteps == 150
    assert _steps(tmp_path / "run" / "checkpoints") == [100, 150]  # the interval carried over
    with (tmp_path / "run" / "progress.csv").open() as f:
        steps = [int(float(r["time/total_timesteps"])) for r in csv.DictReader(f)]
    assert steps == [50, 100, 150]
