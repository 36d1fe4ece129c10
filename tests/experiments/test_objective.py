"""The online objective of sweeps and tuning: the learning reward, or the task's own reward.

A reward penalty −τ‖a‖² is part of the learning reward, so a study that tunes τ on the learning
reward ranks each τ partly by its own penalty; ``--objective avg_task_reward`` ranks the runs by
the task's reward before the agent's penalties (``continuing/avg_task_reward``).
"""

from __future__ import annotations

import pickle
import uuid
from pathlib import Path

import numpy as np
import optuna
import pandas as pd
import pytest
import yaml

from sb3_continuing.cli.sweep import main as sweep_main
from sb3_continuing.common.step_metrics import ONLINE_OBJECTIVES, StepMetrics, online_objective
from sb3_continuing.experiments.sweep import SweepSpec, run_sweep
from sb3_continuing.experiments.tune import TuneSpec, run_tuning
from sb3_continuing.experiments.tune import main as tune_main

TINY = {
    "learning_starts": 50,
    "batch_size": 32,
    "buffer_size": 1000,
    "log_interval_steps": 100,
    "policy_kwargs": {"net_arch": [32]},
}
#: large enough that the two objectives differ by far more than float noise
PENALTY = 0.5


def _observe(metrics: StepMetrics, reward: float, task: float) -> None:
    obs = np.zeros((1, 2))
    metrics.observe(np.array([reward]), obs, np.array([False]), [{}], np.array([task]))


def test_the_two_objectives_by_hand() -> None:
    metrics = StepMetrics()
    _observe(metrics, -1.0, 0.5)  # task reward 0.5, learning reward 0.5 − 1.5 of penalty
    _observe(metrics, -0.5, 1.0)
    assert online_objective(metrics, "avg_reward") == pytest.approx(-0.75)
    assert online_objective(metrics, "avg_task_reward") == pytest.approx(0.75)
    assert sorted(ONLINE_OBJECTIVES) == ["avg_reward", "avg_task_reward"]
    with pytest.raises(ValueError, match=r"^unknown objective 'return'; choose one of avg_reward"):
        online_objective(metrics, "return")


def test_a_run_saved_before_the_task_total_takes_the_learning_one() -> None:
    metrics = StepMetrics()
    _observe(metrics, -1.0, 0.5)
    old = pickle.loads(pickle.dumps(metrics))
    del old.__dict__["total_task_reward"]  # what a checkpoint of an older version holds
    restored = pickle.loads(pickle.dumps(old))
    assert restored.online_average_task_reward == pytest.approx(-1.0)
    _observe(restored, -0.5, 1.0)  # from here on it adds the task's rewards
    assert restored.online_average_task_reward == pytest.approx((-1.0 + 1.0) / 2)


def _windows(trial: optuna.trial.FrozenTrial, column: str) -> np.ndarray:
    progress = pd.read_csv(Path(trial.user_attrs["run_dir"]) / "progress.csv")
    return progress[column].to_numpy()


@pytest.mark.parametrize("agents_per_process", [1, 2])
def test_tuning_on_the_task_reward_reports_and_returns_it(
    tmp_path: Path, agents_per_process: int
) -> None:
    spec = TuneSpec(
        env="ContinuingReacher-noreset",
        params=("r_bar_step_size",),
        storage=f"sqlite:///{tmp_path / 'tune.db'}",
        study_name=f"task-{uuid.uuid4().hex[:8]}",
        n_trials=2,
        n_timesteps=300,
        hyperparams={**TINY, "reward_action_penalty": PENALTY},
        log_dir=str(tmp_path / "runs"),
        agents_per_process=agents_per_process,
        objective="avg_task_reward",
    )
    run_tuning(spec, n_jobs=1)
    study = optuna.load_study(study_name=spec.study_name, storage=spec.storage)
    assert study.metric_names == ["avg_task_reward"]
    trials = study.get_trials(states=[optuna.trial.TrialState.COMPLETE])
    assert len(trials) == 2
    for trial in trials:
        task = _windows(trial, "continuing/avg_task_reward")
        learning = _windows(trial, "continuing/avg_reward")
        assert len(task) == 3
        assert trial.value == pytest.approx(task.mean())
        # the penalty, 0.5·‖a‖² with ‖a‖² of 0.1 or more once actions are random, lies between
        assert trial.value > learning.mean() + 0.01
        running = np.cumsum(task) / np.arange(1, 4)
        assert [trial.intermediate_values[s] for s in (100, 200, 300)] == pytest.approx(running)


def test_a_sweep_on_the_task_reward(tmp_path: Path) -> None:
    exp = tmp_path / "exp.yml"
    exp.write_text(
        yaml.safe_dump(
            {
                "figure": "fig:test",
                "conf": "continuing_sac.yml",
                "preset": "paper",
                "seeds": 2,
                "n_timesteps": 200,
                "budget": {"paper": {"hyperparams": {**TINY, "reward_action_penalty": PENALTY}}},
                "settings": [{"name": "penalized", "env": "ContinuingReacher-noreset"}],
            }
        )
    )
    spec = SweepSpec(
        experiment=str(exp),
        budget="paper",
        storage=f"sqlite:///{tmp_path / 's.db'}",
        study_name=f"task-{uuid.uuid4().hex[:8]}",
        log_dir=str(tmp_path / "runs"),
        agents_per_process=2,
        objective="avg_task_reward",
    )
    assert run_sweep(spec, n_jobs=1).done
    study = optuna.load_study(study_name=spec.study_name, storage=spec.storage)
    assert study.metric_names == ["avg_task_reward"]
    for trial in study.trials:
        assert trial.state == optuna.trial.TrialState.COMPLETE
        task = _windows(trial, "continuing/avg_task_reward")
        assert trial.value == pytest.approx(task.mean())
        assert trial.value > _windows(trial, "continuing/avg_reward").mean() + 0.01


def test_a_study_keeps_its_objective(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    storage = f"sqlite:///{tmp_path / 't.db'}"
    study = optuna.create_study(storage=storage, study_name="lambda", direction="maximize")
    study.set_metric_names(["avg_reward"])
    argv = ["--env", "ContinuingReacher-noreset", "--param", "policy_penalty", "-n", "100"]
    argv += ["--storage", storage, "--study-name", "lambda", "--log-dir", str(tmp_path / "r")]
    assert tune_main([*argv, "--objective", "avg_task_reward"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.strip().endswith(
        "study 'lambda' maximizes avg_reward, not avg_task_reward: run it with "
        "--objective avg_reward, or give this objective another --study-name"
    )
    assert not (tmp_path / "r").exists()  # refused before any trial ran
    assert len(optuna.load_study(study_name="lambda", storage=storage).trials) == 0


def test_an_unknown_objective_is_one_line(capsys: pytest.CaptureFixture) -> None:
    conf = "zoo_configs/experiments/penalties.yml"
    with pytest.raises(SystemExit) as info:
        sweep_main(["-conf", conf, "--storage", "sqlite://", "--objective", "return"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "argument --objective: invalid choice: 'return'" in err
