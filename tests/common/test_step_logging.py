"""Logging for runs that never end: step-scheduled windows in stdout, progress.csv, TensorBoard."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from stable_baselines3 import SAC
from toy_envs import CountingEnv

from sb3_continuing import ContinuingMetricsCallback, ContinuingSAC, make_env
from sb3_continuing.common.step_metrics import StepMetrics

KEYS = [
    "continuing/avg_reward",
    "continuing/avg_task_reward",
    "continuing/avg_original_reward",
    "continuing/r_bar",
    "continuing/state_variance",
    "continuing/state_resets",
    "continuing/time_resets",
    "continuing/goal_reaches",
    "train/ent_coef",
    "time/fps",
]


@pytest.fixture(scope="module")
def noreset_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[ContinuingSAC, Path]:
    log_dir = tmp_path_factory.mktemp("runs")
    model = ContinuingSAC(
        "MlpPolicy",
        make_env("ContinuingReacher-noreset"),
        learning_starts=100,
        batch_size=16,
        policy_kwargs=dict(net_arch=[16, 16]),
        log_interval_steps=100,
        tensorboard_log=str(log_dir),
        seed=0,
    )
    model.learn(500)
    return model, Path(model.logger.get_dir())


def test_progress_csv_of_a_no_reset_run_has_every_key(noreset_run) -> None:
    _, run_dir = noreset_run
    progress = pd.read_csv(run_dir / "progress.csv")
    for key in KEYS:
        assert key in progress.columns, key
    # one row per window of 100 steps, although no episode ever ended
    assert progress["time/total_timesteps"].tolist() == [100, 200, 300, 400, 500]
    assert (progress["continuing/time_resets"] == 0).all()
    assert (progress["continuing/state_variance"] > 0).all()
    # no reset, so no return between resets
    assert progress.get("continuing/return_original", pd.Series(dtype=float)).isna().all()


def test_tensorboard_file_holds_the_curves(noreset_run) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, run_dir = noreset_run
    events = EventAccumulator(str(run_dir))
    events.Reload()
    tags = events.Tags()["scalars"]
    assert "continuing/avg_reward" in tags
    assert "continuing/r_bar" in tags
    assert [e.step for e in events.Scalars("continuing/r_bar")] == [100, 200, 300, 400, 500]


def test_hyperparameters_are_recorded_with_the_run(noreset_run) -> None:
    _, run_dir = noreset_run
    params = json.loads((run_dir / "hyperparameters.json").read_text())
    assert params["algorithm"] == "ContinuingSAC"
    assert params["env"] == "ContinuingReacher-noreset"
    assert params["r_bar_step_size"] == 3e-4
    assert params["log_interval_steps"] == 100
    assert params["batch_size"] == 16


def test_window_averages_are_computed_by_hand() -> None:
    metrics = StepMetrics(n_envs=1)
    obs = [np.array([[0.0, 1.0]]), np.array([[2.0, 1.0]]), np.array([[4.0, 4.0]])]
    rewards = [1.0, 2.0, 6.0]
    dones = [False, True, False]
    infos = [
        {"original_reward": 10.0},
        {"original_reward": 20.0, "TimeLimit.truncated": True},
        {"original_reward": 30.0, "goal_reached": True},
    ]
    for o, r, d, info in zip(obs, rewards, dones, infos, strict=True):
        metrics.observe(np.array([r]), o, np.array([d]), [info])
    summary = metrics.window_summary()
    assert summary["continuing/avg_reward"] == pytest.approx(3.0)
    assert summary["continuing/avg_task_reward"] == pytest.approx(3.0)  # no penalty given
    assert summary["continuing/avg_original_reward"] == pytest.approx(20.0)
    # variance of (0, 2, 4) is 8/3, of (1, 1, 4) is 2: summed 14/3
    assert summary["continuing/state_variance"] == pytest.approx(14 / 3)
    assert summary["continuing/time_resets"] == 1
    assert summary["continuing/state_resets"] == 0
    assert summary["continuing/goal_reaches"] == 1
    assert summary["continuing/return_original"] == pytest.approx(30.0)  # 10 + 20 before the reset
    assert metrics.online_average_reward == pytest.approx(3.0)


def test_task_rewards_before_the_penalties_have_their_own_column() -> None:
    metrics = StepMetrics(n_envs=1)
    for learning, task in ((0.5, 1.0), (-1.0, 0.0), (99.0, 100.0)):
        metrics.observe(
            np.array([learning]), np.zeros((1, 2)), np.array([False]), [{}], np.array([task])
        )
    summary = metrics.window_summary()
    assert summary["continuing/avg_reward"] == pytest.approx(98.5 / 3)
    assert summary["continuing/avg_task_reward"] == pytest.approx(101.0 / 3)
    # a StepMetrics pickled before the column existed: its open window's task sum is the
    # learning one
    state = metrics.__dict__.copy()
    del state["_w_task"]
    old = StepMetrics.__new__(StepMetrics)
    old.__setstate__(state)
    assert old.window_summary()["continuing/avg_task_reward"] == pytest.approx(98.5 / 3)


def test_return_between_state_based_resets_and_counts() -> None:
    env = gym.wrappers.TimeLimit(CountingEnv(reward=1.0, terminate_every=4), max_episode_steps=1000)
    model = ContinuingSAC(
        "MlpPolicy",
        env,
        learning_starts=10**6,
        log_interval_steps=10,
        policy_kwargs=dict(net_arch=[8]),
        batch_size=4,
    )
    model.learn(20)
    # 20 steps, a state-based reset every 4 steps: 5 resets, each return = 4 · original reward 2
    assert model.step_metrics.state_resets == 5
    assert model.last_window["continuing/return_original"] == pytest.approx(8.0)
    assert model.last_window["step"] == 20.0


def test_no_episode_end_dumps_interleave(tmp_path: Path) -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        gym.wrappers.TimeLimit(CountingEnv(), max_episode_steps=5),
        learning_starts=10**6,
        log_interval_steps=50,
        tensorboard_log=str(tmp_path),
        policy_kwargs=dict(net_arch=[8]),
        batch_size=4,
    )
    model.learn(100)  # 20 episodes end; SB3 would dump every 4 of them
    progress = pd.read_csv(Path(model.logger.get_dir()) / "progress.csv")
    assert progress["time/total_timesteps"].tolist() == [50, 100]


def test_callback_gives_plain_sac_the_same_logging(tmp_path: Path) -> None:
    model = SAC(
        "MlpPolicy",
        make_env("ContinuingReacher-noreset"),
        learning_starts=10**6,
        policy_kwargs=dict(net_arch=[8]),
        tensorboard_log=str(tmp_path),
    )
    callback = ContinuingMetricsCallback(log_interval_steps=50)
    model.learn(100, callback=callback, log_interval=None)
    assert callback.last_window["step"] == 100.0
    assert "continuing/state_variance" in callback.last_window
    assert np.isfinite(callback.online_average_reward)


def _logging_only_model(tmp_path: Path) -> ContinuingSAC:
    """Logs to TensorBoard and progress.csv every 10 steps; never trains."""
    return ContinuingSAC(
        "MlpPolicy",
        CountingEnv(),
        learning_starts=10**6,
        log_interval_steps=10,
        tensorboard_log=str(tmp_path),
        policy_kwargs=dict(net_arch=[8]),
        batch_size=4,
    )


def test_a_continued_learn_appends_to_progress_csv(tmp_path: Path) -> None:
    model = _logging_only_model(tmp_path)
    model.learn(30)
    model.learn(20, reset_num_timesteps=False)
    progress = pd.read_csv(Path(model.logger.get_dir()) / "progress.csv")
    assert progress["time/total_timesteps"].tolist() == [10, 20, 30, 40, 50]


def test_learn_in_chunks_keeps_one_tensorboard_writer_open(tmp_path: Path) -> None:
    """SB3 makes a new logger in every learn; the one it replaces is closed (a run of many
    chunks held a writer thread, and its files, per chunk)."""
    threads = set(threading.enumerate())
    model = _logging_only_model(tmp_path)
    for _ in range(4):
        model.learn(10, reset_num_timesteps=False)
        assert len(set(threading.enumerate()) - threads) == 1  # this learn's writer
    model.logger.record("custom/after_learn", 1.0)  # the newest logger still works
    model.logger.dump(model.num_timesteps)
    model.logger.close()
    assert set(threading.enumerate()) - threads == set()
    progress = pd.read_csv(Path(model.logger.get_dir()) / "progress.csv")
    assert progress["time/total_timesteps"].tolist()[:4] == [10, 20, 30, 40]
    assert progress["custom/after_learn"].tolist()[-1] == 1.0


def test_the_monitor_keeps_constant_memory_without_resets() -> None:
    from sb3_continuing.common.monitor import ContinuingMonitor, RewardSum

    model = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(reward=0.5),
        learning_starts=10**6,
        policy_kwargs=dict(net_arch=[8]),
    )
    model.learn(200)
    monitor = model.env.envs[0]
    assert isinstance(monitor, ContinuingMonitor)
    assert isinstance(monitor.rewards, RewardSum)
    assert (sum(monitor.rewards), len(monitor.rewards)) == (100.0, 200)


def test_the_monitor_reports_the_same_episodes_as_sb3s() -> None:
    env = gym.wrappers.TimeLimit(CountingEnv(reward=0.25, terminate_every=7), max_episode_steps=5)
    model = ContinuingSAC(
        "MlpPolicy", env, learning_starts=10**6, policy_kwargs=dict(net_arch=[8]), batch_size=4
    )
    model.learn(23)
    assert [e["r"] for e in model.ep_info_buffer] == [1.25] * 4
    assert [e["l"] for e in model.ep_info_buffer] == [5] * 4
