"""Tuning: the study records the online average reward that the runs logged."""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import optuna
import pandas as pd
import pytest
import yaml

from sb3_continuing.experiments.tune import TUNE_PARAMS, TuneSpec, main, run_tuning, sampled_kwargs

TINY = {
    "learning_starts": 50,
    "batch_size": 32,
    "buffer_size": 1000,
    "log_interval_steps": 100,
    "policy_kwargs": {"net_arch": [32]},
}


def test_paper_grids() -> None:
    assert TUNE_PARAMS["reward_penalty"].grid == pytest.approx([1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0])
    assert TUNE_PARAMS["policy_penalty"].grid == pytest.approx([1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1])
    assert TUNE_PARAMS["c_int"].grid == (0.3, 1.0, 3.0)
    assert sampled_kwargs({"r_bar_step_size": 3e-4}) == {"r_bar_step_size": 3e-4}
    # the interventions' keywords come through the one switch table (sb3_continuing.runs.experiment)
    assert sampled_kwargs({"policy_penalty": 0.01}) == {"policy_action_penalty": 0.01}
    assert sampled_kwargs({"reward_penalty": 0.1}) == {"reward_action_penalty": 0.1}
    assert sampled_kwargs({"c_int": 3.0}) == {"rnd_coef": 3.0}


def test_two_trial_study_records_the_logged_objective(tmp_path: Path) -> None:
    spec = TuneSpec(
        env="ContinuingReacher-reset",
        params=("r_bar_step_size",),
        storage=f"sqlite:///{tmp_path / 'tune.db'}",
        study_name=f"test-{uuid.uuid4().hex[:8]}",
        sampler="grid",
        n_trials=2,
        n_timesteps=300,
        hyperparams=TINY,
        log_dir=str(tmp_path / "runs"),
    )
    run_tuning(spec, n_jobs=1)
    study = optuna.load_study(study_name=spec.study_name, storage=spec.storage)
    trials = study.get_trials(states=[optuna.trial.TrialState.COMPLETE])
    assert len(trials) == 2
    values = {t.params["r_bar_step_size"] for t in trials}
    assert len(values) == 2
    assert values <= set(TUNE_PARAMS["r_bar_step_size"].grid)
    for trial in trials:
        progress = pd.read_csv(Path(trial.user_attrs["run_dir"]) / "progress.csv")
        windows = progress["continuing/avg_reward"].to_numpy()
        assert len(windows) == 3
        # objective: the mean reward over the whole run = mean of the three equal windows
        assert trial.value == pytest.approx(windows.mean())
        # reported every window: the running online average at steps 100, 200, 300
        running = np.cumsum(windows) / np.arange(1, 4)
        assert sorted(trial.intermediate_values) == [100, 200, 300]
        assert [trial.intermediate_values[s] for s in (100, 200, 300)] == pytest.approx(running)
        cfg = (Path(trial.user_attrs["run_dir"]) / "config.yml").read_text()
        assert f"r_bar_step_size: {trial.params['r_bar_step_size']}" in cfg


def test_unreachable_storage_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    rc = main(
        [
            "--env",
            "ContinuingReacher-reset",
            "--param",
            "c_int",
            "-n",
            "100",
            "--storage",
            "postgresql://u:secret@127.0.0.1:1/nowhere",
            "--log-dir",
            str(tmp_path),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1, err
    assert "cannot reach storage postgresql+psycopg2://u:***@127.0.0.1:1/nowhere" in err
    assert "secret" not in err


def test_unknown_param_is_one_line(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--env", "ContinuingReacher-reset", "--param", "tau", "--storage", "sqlite://"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "argument --param: invalid choice: 'tau'" in err


def test_a_line_per_finished_trial_and_the_best(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    import re

    args = ["--env", "ContinuingReacher-reset", "--param", "r_bar_step_size", "--n-trials", "2"]
    args += ["-n", "200", "--storage", f"sqlite:///{tmp_path / 't.db'}", "--log-dir", str(tmp_path)]
    args += ["-params", "learning_starts:50", "batch_size:32", "log_interval_steps:100"]
    assert main(args) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.startswith("trial ")]
    assert len(lines) == 2
    for k, line in enumerate(lines):
        assert re.fullmatch(
            rf"trial {k} r_bar_step_size=\S+: avg_reward=\S+ in \d+\.\d s on \S+; "
            rf"{k + 1}/2 done, {1 - k} left",
            line,
        ), line
    assert re.search(r"^best trial \d: avg_reward \S+ with \{'r_bar_step_size'", out, re.M)


def test_a_grid_study_with_agents_per_process_trains_its_trials_as_one_population(
    tmp_path: Path,
) -> None:
    """The same study and run folders as one trial at a time, the trials trained together."""
    studies = {}
    for k in (1, 3):
        spec = TuneSpec(
            env="ContinuingReacher-noreset",
            params=("policy_penalty",),
            storage=f"sqlite:///{tmp_path / f'k{k}.db'}",
            study_name=f"pop-{uuid.uuid4().hex[:8]}",
            sampler="grid",
            n_trials=3,
            n_timesteps=300,
            hyperparams=TINY,
            log_dir=str(tmp_path / f"k{k}"),
            checkpoint_interval_steps=100,
            agents_per_process=k,
        )
        run_tuning(spec, n_jobs=1)
        study = optuna.load_study(study_name=spec.study_name, storage=spec.storage)
        studies[k] = {t.params["policy_penalty"]: t for t in study.trials}
    alone, together = studies[1], studies[3]
    assert sorted(alone) == sorted(together)  # the same three grid values
    for value, t in together.items():
        assert t.state == optuna.trial.TrialState.COMPLETE
        assert sorted(t.user_attrs) == sorted(alone[value].user_attrs)
        folder = Path(t.user_attrs["run_dir"])
        assert folder.name == f"trial_{t.user_attrs['chain']}"
        progress = pd.read_csv(folder / "progress.csv")
        assert progress["time/total_timesteps"].tolist() == [100, 200, 300]
        assert t.value == pytest.approx(progress["continuing/avg_reward"].mean())
        configs = [
            yaml.safe_load((Path(x.user_attrs["run_dir"]) / "config.yml").read_text())
            for x in (t, alone[value])
        ]
        for config in configs:
            assert config["extra"].pop("study").startswith("pop-")
        assert configs[0] == configs[1]  # the same run (seed, λ, ...) as the trial alone
    first, *others = together.values()
    for t in others:  # one population: they ran at the same time
        assert t.datetime_start < first.datetime_complete
        assert first.datetime_start < t.datetime_complete


def test_agents_per_process_needs_the_grid_sampler(capsys: pytest.CaptureFixture) -> None:
    argv = ["--env", "ContinuingReacher-noreset", "--param", "c_int", "--sampler", "tpe"]
    assert main([*argv, "--agents-per-process", "4"]) != 0
    err = capsys.readouterr().err.strip()
    assert err.endswith(
        "--agents-per-process needs --sampler grid (TPE samples each trial "
        "from the results before it)"
    )
    assert "\n" not in err
    assert "Traceback" not in err


# three tuning runs (~18 s): a tuning study's trials resume as a sweep's do
def test_ctrl_c_stops_a_population_tuning_and_the_rerun_goes_on_bit_for_bit(
    tmp_path: Path,
) -> None:
    import os
    import signal
    import threading
    import time

    import torch as th

    from sb3_continuing import ContinuingSAC

    def spec_in(folder: Path) -> TuneSpec:
        return TuneSpec(
            env="ContinuingReacher-noreset",
            params=("policy_penalty",),
            storage=f"sqlite:///{folder / 'tune.db'}",
            study_name="pop",
            sampler="grid",
            n_trials=3,
            n_timesteps=600,
            hyperparams=TINY,
            log_dir=str(folder / "runs"),
            checkpoint_interval_steps=100,
            agents_per_process=3,
        )

    stopped, whole = tmp_path / "stopped", tmp_path / "whole"
    first_rows = stopped / "runs" / "trial_0" / "progress.csv"

    def ctrl_c_after_the_first_window() -> None:
        deadline = time.monotonic() + 120
        while not (first_rows.exists() and first_rows.stat().st_size > 0):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    stopped.mkdir()
    threading.Thread(target=ctrl_c_after_the_first_window, daemon=True).start()
    study = run_tuning(spec_in(stopped))
    assert study.user_attrs["interrupted"] is True
    waiting = [t for t in study.trials if t.state == optuna.trial.TrialState.WAITING]
    assert len(waiting) == 3
    assert all(t.user_attrs["resume"] is True for t in waiting)

    study = run_tuning(spec_in(stopped))  # the same command again: the population goes on
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == 3
    whole.mkdir()
    reference = run_tuning(spec_in(whole))
    for t in done:
        twin = next(
            r
            for r in reference.trials
            if r.params == t.params and r.state == optuna.trial.TrialState.COMPLETE
        )
        assert t.value == twin.value
        resumed, uninterrupted = (
            ContinuingSAC.load(Path(x.user_attrs["run_dir"]) / "model.zip") for x in (t, twin)
        )
        expected = uninterrupted.policy.state_dict()
        for key, value in resumed.policy.state_dict().items():
            assert th.equal(value, expected[key]), key
