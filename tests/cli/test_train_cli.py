"""The training command: run folders in rl-zoo's layout, and one-line errors for bad input."""

from __future__ import annotations

import importlib.util
import json
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.cli.train import config_from_args, main, parse_args
from sb3_continuing.runs.config import load_run_config, parse_hyperparams_overrides
from sb3_continuing.runs.driver import load_run_dir_config, next_run_dir, run_experiment

ROOT = Path(__file__).resolve().parents[2]
TINY = [
    "learning_starts:50",
    "batch_size:32",
    "buffer_size:1000",
    "log_interval_steps:100",
    "policy_kwargs:dict(net_arch=[32, 32])",
]


def test_cli_run_writes_the_run_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "3", "-n", "300", "-f", str(tmp_path)]
    assert main([*argv, "-params", *TINY]) == 0
    run = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1"
    assert f"Log path: {run}" in capsys.readouterr().out
    names = {p.name for p in run.iterdir()}
    assert {"config.yml", "args.yml", "progress.csv", "model.zip", "hyperparameters.json"} <= names
    assert any(n.startswith("events.out.tfevents") for n in names)
    progress = pd.read_csv(run / "progress.csv")
    assert progress["time/total_timesteps"].tolist() == [100, 200, 300]
    config = load_run_dir_config(run)
    assert (config.seed, config.n_timesteps, config.preset) == (3, 300, "paper")
    assert config.model_kwargs()["critic_learning_rate"] == 1e-4
    model = ContinuingSAC.load(run / "model.zip", env=make_env("ContinuingReacher-noreset"))
    assert model.batch_size == 32
    # rl-zoo's numbering: the next run of the same task is _2
    assert next_run_dir(tmp_path / "continuing_sac", "ContinuingReacher-noreset").name.endswith(
        "_2"
    )


def test_online_average_is_the_mean_of_the_logged_windows(tmp_path: Path) -> None:
    cfg = load_run_config(
        "ContinuingReacher-reset",
        n_timesteps=300,
        seed=0,
        hyperparams={
            "learning_starts": 50,
            "batch_size": 32,
            "log_interval_steps": 100,
            "buffer_size": 1000,
            "policy_kwargs": {"net_arch": [32]},
        },
    )
    result = run_experiment(cfg, run_dir=tmp_path / "run")
    progress = pd.read_csv(tmp_path / "run" / "progress.csv")
    assert len(progress) == 3
    # equal windows: the whole-run mean reward is the mean of the window means
    assert result.online_average_reward == pytest.approx(progress["continuing/avg_reward"].mean())
    assert result.last_window["step"] == 300.0


class _BreakAt(BaseCallback):
    """Keep the model, then raise at ``step`` (an environment or a user's callback failing)."""

    def __init__(self, step: int) -> None:
        super().__init__()
        self.step = step
        self.seen: Any = None

    def _on_step(self) -> bool:
        self.seen = self.model
        if self.num_timesteps == self.step:
            raise RuntimeError("an environment broke")
        return True


@pytest.mark.parametrize("algo", ["continuing_sac", "sac"])
def test_a_raise_closes_the_run(tmp_path: Path, algo: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """A sweep worker goes on to its next trial: the failed one leaves no open log file, no
    open simulator and no signal handler of its checkpoint callback behind."""
    closed: list[Any] = []
    close = DummyVecEnv.close
    monkeypatch.setattr(DummyVecEnv, "close", lambda self: (closed.append(self), close(self))[1])
    hyperparams = {"learning_starts": 20, "batch_size": 8, "buffer_size": 200}
    cfg = load_run_config(
        "ContinuingReacher-noreset", algo=algo, n_timesteps=500, seed=0, hyperparams=hyperparams
    )
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    breaker = _BreakAt(120)
    with pytest.raises(RuntimeError, match="an environment broke"):
        run_experiment(
            cfg, run_dir=tmp_path / "run", callbacks=[breaker], checkpoint_interval_steps=50
        )
    model = breaker.seen
    assert [fmt.file.closed for fmt in model.logger.output_formats if hasattr(fmt, "file")] == [
        True
    ]
    assert closed == [model.get_env()]
    assert {s: signal.getsignal(s) for s in before} == before
    assert (tmp_path / "run" / "checkpoints" / "step_000000000100").is_dir()


def test_a_refused_config_callback_closes_the_run(tmp_path: Path) -> None:
    """The refusal comes after the logger opened its outputs; TensorBoard's writer thread
    would outlive the failed run (its files close when collected, the thread does not)."""
    threads = set(threading.enumerate())
    cfg = load_run_config("ContinuingReacher-noreset", n_timesteps=100, seed=0)
    refused = {"eval_env": "ContinuingReacher-reset", "eval_every_steps": 0}
    cfg.callback.append(("sb3_continuing.runs.evaluation.DeployedEvalCallback", refused))
    with pytest.raises(ValueError, match="eval_every_steps must be a positive int, got 0"):
        run_experiment(cfg, run_dir=tmp_path / "run")
    assert (tmp_path / "run" / "progress.csv").is_file()
    assert set(threading.enumerate()) - threads == set()


def test_episodic_baseline_logs_on_the_step_schedule(tmp_path: Path) -> None:
    argv = ["--env", "ContinuingReacher-reset", "--algo", "sac", "--seed", "0", "-n", "200"]
    assert main([*argv, "-f", str(tmp_path), "-params", *TINY]) == 0
    run = tmp_path / "sac" / "ContinuingReacher-reset_1"
    progress = pd.read_csv(run / "progress.csv")
    # episodes end every 50 steps, but rows are only the two 100-step windows
    assert progress["time/total_timesteps"].tolist() == [100, 200]
    assert progress["continuing/time_resets"].tolist() == [2.0, 4.0]
    assert yaml.safe_load((run / "config.yml").read_text())["algo"] == "sac"


def test_deployed_eval_flag(tmp_path: Path) -> None:
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "0", "-n", "200", "-f", str(tmp_path)]
    assert main([*argv, "--eval-freq", "100", "--eval-episodes", "1", "-params", *TINY]) == 0
    progress = pd.read_csv(
        tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1" / "progress.csv"
    )
    assert np.nanmax(progress["eval/steps"]) == 50.0  # one episode of the -reset task


@pytest.mark.skipif(
    importlib.util.find_spec("sb3_continuing.runs.video") is None,
    reason="sb3_continuing.runs.video (VideoRecorderCallback) is not there; --video-every is wired",
)
def test_video_flag(tmp_path: Path) -> None:
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "0", "-n", "200", "-f", str(tmp_path)]
    assert main([*argv, "--video-every", "100", "-params", *TINY]) == 0
    videos = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1" / "videos"
    assert any(videos.iterdir())


BAD_INPUT = [
    (
        ["--env", "ContinuingRecher-noreset"],
        "unknown task 'ContinuingRecher-noreset'. Did you mean 'ContinuingReacher-noreset'?",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-conf", "/nonexistent.yml"],
        "config file '/nonexistent.yml' does not exist",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-params", "lerning_rate:0.1"],
        "unknown key 'lerning_rate'",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-params", "r_bar_step_size:-0.001"],
        "r_bar_step_size must be > 0",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-n", "-5"],
        "-n/--n-timesteps must be positive, got -5",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "--preset", "fast"],
        "unknown preset 'fast'; accepted: paper",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "--algo", "ppo"],
        "argument --algo: invalid choice: 'ppo'",
    ),
    (
        [
            "--env",
            "ContinuingReacher-noreset",
            "-params",
            "policy_kwargs:__import__('os').getcwd()",
        ],
        "is not a literal",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "--video-every", "0"],
        "--video-every must be a positive",
    ),
    # rl-zoo flags whose meaning does not carry over: what to use instead
    (
        ["--env", "ContinuingReacher-noreset", "--vec-env", "subproc"],
        "--vec-env subproc: a run steps one environment in this process",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "--log-interval", "4"],
        "--log-interval 4: it counts episodes, which a run without resets never ends; use "
        "-params log_interval_steps:N",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-params", "n_envs:4"],
        "-params: n_envs must be 1, got 4",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-params", "normalize:{'norm_ob': True}"],
        "-params: unknown normalize keyword 'norm_ob' (did you mean 'norm_obs'?)",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-params", "frame_stack:2", "normalize:True"],
        "normalize and frame_stack cannot be combined",
    ),
    (
        ["--env", "ContinuingReacher-noreset", "-i", "model.zip", "-params", "gamma:0.9"],
        "-params cannot be combined with -i/--trained-agent",
    ),
    (
        [
            "--env",
            "ContinuingReacher-noreset",
            "--save-freq",
            "5",
            "--checkpoint-interval-steps",
            "7",
        ],
        "--save-freq 5 and --checkpoint-interval-steps 7 disagree",
    ),
]


@pytest.mark.parametrize(("argv", "message"), BAD_INPUT, ids=[m[:30] for _, m in BAD_INPUT])
def test_bad_input_is_one_line(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    with pytest.raises(SystemExit) as info:
        sys.exit(main([*argv, "-f", str(tmp_path)]))
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("python -m sb3_continuing.train: error: ")
    assert message in err
    assert "Traceback" not in err
    assert not (tmp_path / "continuing_sac").exists() or message.startswith("--video")


def test_bad_input_in_a_real_process_and_verbose_traceback(tmp_path: Path) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "sb3_continuing.train",
        "--env",
        "ContinuingReacher-noreset",
        "-f",
        str(tmp_path),
        "-params",
        "gamma:2",
    ]
    quiet = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert quiet.returncode == 2
    # gymnasium-robotics 1.4.2 prints a notice about Adroit tasks whenever it is imported
    lines = [ln for ln in quiet.stderr.splitlines() if not ln.startswith("AdroitHand")]
    assert len(lines) == 1, quiet.stderr
    assert "gamma must be in (0, 1], got 2" in quiet.stderr
    loud = subprocess.run(
        [*cmd, "--verbose"], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120
    )
    assert loud.returncode != 0
    assert "Traceback" in loud.stderr


@pytest.mark.parametrize("env_name", ["ContinuingFetchReach-noreset", "ContinuingPointMaze-reset"])
def test_dict_observation_tasks_get_multi_input_policy_from_the_default_config(
    env_name: str, tmp_path: Path
) -> None:
    """The shared ``default:`` entry names MlpPolicy; a Dict space needs MultiInputPolicy."""
    argv = ["--env", env_name, "--seed", "0", "-n", "100", "-f", str(tmp_path)]
    assert main([*argv, "-params", *TINY]) == 0
    run = tmp_path / "continuing_sac" / f"{env_name}_1"
    assert load_run_dir_config(run).policy == "MultiInputPolicy"  # config.yml records it
    model = ContinuingSAC.load(run / "model.zip")
    assert type(model.policy).__name__ == "ContinuingMultiInputPolicy"


def test_bad_params_value_is_blamed_on_params(capsys: pytest.CaptureFixture) -> None:
    assert main(["--env", "ContinuingReacher-noreset", "-params", "batch_size:abc"]) == 2
    err = capsys.readouterr().err
    assert "error: -params: batch_size must be a number, got 'abc'" in err
    assert ".yml" not in err


def test_params_policy_kwargs_replace_the_configs(tmp_path: Path) -> None:
    """rl-zoo: ``-params policy_kwargs:...`` replaces the file's policy_kwargs as a whole."""
    conf = tmp_path / "conf.yml"
    conf.write_text(
        "default:\n  n_timesteps: 100\n"
        "  policy_kwargs: 'dict(net_arch=[64], net_norm=\"layer\", activation_fn=nn.Tanh)'\n"
    )
    base = ["--env", "ContinuingReacher-noreset", "-conf", str(conf)]
    assert config_from_args(parse_args(base)).hyperparams["policy_kwargs"] == {
        "net_arch": [64],
        "net_norm": "layer",
        "activation_fn": "nn.Tanh",
    }
    args = parse_args([*base, "-params", "policy_kwargs:dict(net_arch=[32])"])
    assert config_from_args(args).hyperparams["policy_kwargs"] == {"net_arch": [32]}


def test_hyperparameters_json_holds_data_not_reprs(tmp_path: Path) -> None:
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "0", "-n", "100", "-f", str(tmp_path)]
    assert main([*argv, "-params", *TINY, "learning_rate:lin_0.001"]) == 0
    path = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1" / "hyperparameters.json"
    params = json.loads(path.read_text())
    assert "<" not in path.read_text()  # no <TrainFrequencyUnit...> or <function ...>
    assert params["train_freq"] == {"frequency": 1, "unit": "step"}
    assert params["learning_rate"] == {"schedule": "linear_schedule", "start": 0.001, "end": 0.0}


class _SignalAt(BaseCallback):
    """Sleep (so the run has taken measurable time), then send SIGINT to this process."""

    def __init__(self, step: int, sleep_s: float) -> None:
        super().__init__()
        self.step, self.sleep_s = step, sleep_s

    def _on_step(self) -> bool:
        if self.num_timesteps == self.step:
            time.sleep(self.sleep_s)
            signal.raise_signal(signal.SIGINT)
        return True


def test_interrupt_and_resume_report_the_checkpoints_step_and_keep_the_clock(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    cfg = load_run_config(
        "ContinuingReacher-noreset",
        n_timesteps=300,
        seed=0,
        hyperparams=parse_hyperparams_overrides(TINY),
    )
    run = tmp_path / "run"
    result = run_experiment(
        cfg, run_dir=run, callbacks=[_SignalAt(150, 2.0)], checkpoint_interval_steps=0
    )
    assert result.interrupted == "SIGINT"
    # SB3 counted step 151 but dropped it: the run stands at its checkpoint's step
    assert result.num_timesteps == 150
    assert [p.name for p in (run / "checkpoints").iterdir() if p.name.startswith("step_")] == [
        "step_000000000150"
    ]
    capsys.readouterr()
    assert main(["--resume", str(run), "-n", "300"]) == 0
    out = capsys.readouterr().out
    assert f"resumed from step 150 ({run / 'checkpoints' / 'step_000000000150'})" in out
    progress = pd.read_csv(run / "progress.csv")
    assert progress["time/total_timesteps"].tolist() == [100, 200, 300]
    # the clock goes on from the first part's 2 s sleep instead of restarting at 0
    assert progress["time/time_elapsed"].iloc[-1] >= 2


def test_normalize_key_wraps_vec_normalize_saved_beside_the_model_and_resumed(
    tmp_path: Path,
) -> None:
    """rl-zoo's ``normalize``: VecNormalize, ``vecnormalize.pkl`` beside the model, and a
    resume that goes on with the checkpoint's statistics (not fresh ones)."""
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "0", "-n", "200", "-f", str(tmp_path)]
    normalize = "normalize:{'norm_obs': True, 'norm_reward': False}"
    assert main([*argv, "--checkpoint-interval-steps", "100", "-params", *TINY, normalize]) == 0
    run = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1"
    config = load_run_dir_config(run)
    assert config.normalize == {"norm_obs": True, "norm_reward": False, "gamma": 0.99}
    stats = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([_reacher]))
    assert stats.obs_rms.count == pytest.approx(201, abs=1e-3)  # the first observation + 200
    assert (stats.norm_obs, stats.norm_reward) == (True, False)
    assert main(["--resume", str(run), "-n", "300"]) == 0
    stats = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([_reacher]))
    assert stats.obs_rms.count == pytest.approx(301, abs=1e-3)


def _reacher() -> Any:
    return make_env("ContinuingReacher-noreset")


def test_frame_stack_key_stacks_observations(tmp_path: Path) -> None:
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "0", "-n", "100", "-f", str(tmp_path)]
    assert main([*argv, "-params", *TINY, "frame_stack:3"]) == 0
    run = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1"
    assert load_run_dir_config(run).frame_stack == 3
    assert ContinuingSAC.load(run / "model.zip").observation_space.shape == (30,)  # 3 x 10


def test_rl_zoo_flags(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """-tb, --device, --env-kwargs, --num-threads and --save-freq with the rl-zoo's meaning."""
    import torch

    threads: list[int] = []
    monkeypatch.setattr(torch, "set_num_threads", threads.append)
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "0", "-n", "200", "-f", str(tmp_path)]
    flags = ["-tb", str(tmp_path / "tb"), "--device", "cpu", "--num-threads", "1"]
    flags += ["--env-kwargs", "reach_distance:0.1", "--save-freq", "100"]
    assert main([*argv, *flags, "-params", *TINY]) == 0
    assert threads == [1]
    run = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1"
    # rl-zoo's layout: DIR/{env}/{algo}_{N}, and no second copy in the run folder
    tb = tmp_path / "tb" / "ContinuingReacher-noreset" / "continuing_sac_1"
    assert any(p.name.startswith("events.out.tfevents") for p in tb.iterdir())
    assert not any(p.name.startswith("events.out.tfevents") for p in run.iterdir())
    config = load_run_dir_config(run)
    assert config.env_kwargs == {"reach_distance": 0.1}
    assert config.extra["tensorboard_log"] == str(tb)
    assert sorted(p.name for p in (run / "checkpoints").glob("step_*")) == [
        "step_000000000100",
        "step_000000000200",
    ]
    model = ContinuingSAC.load(run / "model.zip")
    assert str(model.device) == "cpu"


def test_trained_agent_continues_a_saved_model_in_a_new_run(tmp_path: Path) -> None:
    argv = ["--env", "ContinuingReacher-noreset", "--seed", "0", "-n", "100", "-f", str(tmp_path)]
    assert main([*argv, "-params", *TINY]) == 0
    first = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_1"
    assert main([*argv, "-i", str(first / "model.zip")]) == 0
    second = tmp_path / "continuing_sac" / "ContinuingReacher-noreset_2"
    assert load_run_dir_config(second).extra["trained_agent"] == str(first / "model.zip")
    model = ContinuingSAC.load(second / "model.zip")
    # the saved model's hyper-parameters (TINY), not the default config's batch size 256
    assert (model.batch_size, model.buffer_size) == (32, 1000)
    assert model.num_timesteps == 100  # a new run: its own count, as rl-zoo's -i


def test_optimize_hands_over_to_tune(monkeypatch: pytest.MonkeyPatch) -> None:
    from sb3_continuing.experiments import tune

    seen: list[list[str]] = []
    monkeypatch.setattr(tune, "main", lambda argv: seen.append(list(argv)) or 0)
    argv = ["--env", "ContinuingReacher-noreset", "-optimize", "--param", "policy_penalty"]
    assert main([*argv, "-f", "runs", "--n-trials", "3"]) == 0
    assert seen == [
        [
            "--env",
            "ContinuingReacher-noreset",
            "--param",
            "policy_penalty",
            "--log-dir",
            "runs",
            "--n-trials",
            "3",
        ]
    ]


def test_the_printed_resume_command_runs_without_an_activated_environment(
    tmp_path: Path,
) -> None:
    from sb3_continuing.runs.driver import resume_command

    run = tmp_path / "runs" / "my run"
    command = shlex.split(resume_command(run))
    assert command[1:] == ["-m", "sb3_continuing.train", "--resume", str(run)]
    assert Path(command[0]).resolve() == Path(sys.executable).resolve()
    # a fresh shell after make demo: the environment's bin folder is not on PATH
    env = {**os.environ, "PATH": "/usr/bin:/bin"}
    done = subprocess.run(
        [*command[:3], "--help"], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "--resume" in done.stdout
