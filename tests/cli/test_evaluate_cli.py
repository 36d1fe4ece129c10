"""`python -m sb3_continuing.evaluate RUN_DIR --steps N`: rl-zoo's enjoy for endless tasks."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from video_frames import egl_or_skip as _egl_or_skip
from video_frames import frames as _frames

from sb3_continuing import ContinuingSAC, evaluate_continuing, make_env
from sb3_continuing.cli.evaluate import evaluate_run, main
from sb3_continuing.runs.config import load_run_config
from sb3_continuing.runs.driver import run_experiment

TINY = {
    "learning_starts": 50,
    "batch_size": 32,
    "buffer_size": 1000,
    "log_interval_steps": 100,
    "policy_kwargs": {"net_arch": [32]},
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 200-step run of the train command's runner, with a final checkpoint and model.zip."""
    cfg = load_run_config("ContinuingReacher-noreset", n_timesteps=200, seed=0, hyperparams=TINY)
    folder = tmp_path_factory.mktemp("evaluate") / "run"
    run_experiment(cfg, run_dir=folder, checkpoint_interval_steps=0)
    return folder


def test_command_prints_the_values_of_evaluate_continuing(
    run_dir: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main([str(run_dir), "--steps", "150", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    model = ContinuingSAC.load(run_dir / "model.zip")
    expected = evaluate_continuing(model, make_env("ContinuingReacher-noreset"), 150, seed=4)
    first = out.splitlines()[0]
    assert first == (
        f"{run_dir / 'model.zip'} (trained 200 steps) on ContinuingReacher-noreset, 150 steps, "
        "deterministic:"
    )
    assert f"average original reward (per step)       {expected['avg_original_reward']:.4f}" in out
    assert "time-based resets                        0" in out
    result = evaluate_run(run_dir, 150, seed=4)
    assert {k: result[k] for k in expected} == expected
    assert (result["num_timesteps"], result["env"], result["video"]) == (
        200,
        "ContinuingReacher-noreset",
        None,
    )


def test_other_task_checkpoint_fallback_and_video(run_dir: Path, tmp_path: Path) -> None:
    # the -reset twin: time-based resets every 50 steps
    assert evaluate_run(run_dir, 120, env="ContinuingReacher-reset")["time_resets"] == 2
    # no model.zip (a stopped run): the newest checkpoint's model
    copy = tmp_path / "stopped"
    shutil.copytree(run_dir, copy)
    (copy / "model.zip").unlink()
    _egl_or_skip()
    result = evaluate_run(copy, 20, video=True)
    assert result["model"] == str(copy / "checkpoints" / "step_000000000200" / "model.zip")
    assert result["video"] == str(copy / "videos" / "evaluate_step_000000200.mp4")
    assert len(_frames(result["video"])) == 21  # the first reset and each of the 20 steps
    assert len(_frames(evaluate_run(copy, 20, video=True, video_length=5)["video"])) == 5


def test_bad_input_is_one_line(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    empty = tmp_path / "empty_run"
    empty.mkdir()
    shutil.copy(run_dir / "config.yml", empty / "config.yml")
    cases = [
        ([str(tmp_path / "missing")], f"run folder {tmp_path / 'missing'} does not exist"),
        ([str(tmp_path)], f"{tmp_path} has no config.yml: not a run folder"),
        ([str(run_dir / "model.zip")], "is not a folder (give the run folder, not a file)"),
        (
            [str(empty)],
            f"{empty} has neither a model.zip nor a checkpoint (checkpoints/step_*): "
            "the run saved no policy yet",
        ),
        ([str(run_dir), "--steps", "0"], "--steps must be a positive number of steps, got 0"),
        (
            [str(run_dir), "--env", "ContinuingHopper-reset"],
            "ContinuingHopper-reset does not fit the model of",
        ),
        ([str(run_dir), "--env", "Nope-reset"], "unknown task 'Nope-reset'"),
        ([str(run_dir), "--deterministic", "--stochastic"], "not allowed with argument"),
    ]
    for argv, message in cases:
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse's own usage errors
            status = exc.code
        assert status == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert err.startswith("python -m sb3_continuing.evaluate: error: ")
        assert message in err, err


def test_a_her_run_is_evaluated_on_its_task(tmp_path: Path) -> None:
    """A HerReplayBuffer model needs a task to be loaded at all (SB3 asserts): the command loads
    it with the run's task (issue 34, item 2)."""
    hyper = {**TINY, "replay_buffer_class": "HerReplayBuffer"}
    cfg = load_run_config("ContinuingFetchReach-reset", n_timesteps=120, seed=0, hyperparams=hyper)
    run_experiment(cfg, run_dir=tmp_path / "her", checkpoint_interval_steps=0)
    with pytest.raises(AssertionError, match="HerReplayBuffer"):  # what the command once did
        ContinuingSAC.load(tmp_path / "her" / "model.zip")
    result = evaluate_run(tmp_path / "her", 60, seed=1)
    assert result["steps"] == 60
    assert result["env"] == "ContinuingFetchReach-reset"
    assert result["num_timesteps"] == 120
