"""Smoke tests of ``examples/``: each script runs at a tiny budget in its own process.

The scripts start together (a module fixture) so that their start-up costs overlap; each test
then checks what its script printed and wrote. The budgets are far too small to learn anything:
these tests check that the scripts run, write what they say, and take their flags.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_continuing.experiments.sweep import dashboard_command

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
STEPS = 80


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    return subprocess.Popen(
        [sys.executable, *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _finish(proc: subprocess.Popen[str], name: str) -> str:
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, f"{name} failed (status {proc.returncode}):\n{out[-3000:]}"
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[str, Path]]:
    """Run every example at STEPS steps; {name: (output, working folder)}."""
    procs = {}
    folders = {}
    commands = {
        "train": ["train_noreset.py", "--steps", str(STEPS), "--log-dir", "runs"],
        "compare": ["compare_reset_noreset.py", "--steps", str(STEPS), "--out", "figs"],
        "tune": ["tune_lambda.py", "--steps", str(STEPS), "--trials", "2",
                 "--storage", "sqlite:///lambda.db"],
        "resume1": ["resume_long_run.py", "--steps", str(STEPS), "--dir", "long",
                    "--interrupt-at", str(STEPS // 2)],
    }  # fmt: skip
    for name, (script, *args) in commands.items():
        folders[name] = tmp_path_factory.mktemp(name)
        procs[name] = _start([str(EXAMPLES / script), *args], folders[name])
    results = {}
    results["resume1"] = (_finish(procs.pop("resume1"), "resume1"), folders["resume1"])
    resume2 = _start(
        [str(EXAMPLES / "resume_long_run.py"), "--steps", str(STEPS), "--dir", "long"],
        folders["resume1"],
    )
    for name, proc in procs.items():
        results[name] = (_finish(proc, name), folders[name])
    results["resume2"] = (_finish(resume2, "resume2"), folders["resume1"])
    return results


def test_train_noreset_writes_a_results_file(runs: dict[str, tuple[str, Path]]) -> None:
    out, folder = runs["train"]
    assert f"ContinuingReacher-noreset, {STEPS} steps" in out
    assert "online average reward:" in out
    (csv,) = folder.glob("runs/*/progress.csv")
    header, *rows = csv.read_text().splitlines()
    assert "continuing/avg_reward" in header.split(",")
    steps = header.split(",").index("time/total_timesteps")
    assert rows[-1].split(",")[steps] == str(STEPS)


def test_compare_trains_both_versions_and_plots(runs: dict[str, tuple[str, Path]]) -> None:
    out, folder = runs["compare"]
    assert "ContinuingReacher-reset: online average reward" in out
    assert "ContinuingReacher-noreset: online average reward" in out
    figure = folder / "figs" / "compare_reset_noreset_ContinuingReacher.png"
    assert f"figure: {Path('figs') / figure.name}" in out
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for env in ("ContinuingReacher-reset", "ContinuingReacher-noreset"):  # one folder per setting
        assert (folder / "runs" / "compare" / env / "seed_0_1" / "progress.csv").is_file()


def test_tune_lambda_runs_its_trials_in_the_storage(runs: dict[str, tuple[str, Path]]) -> None:
    import optuna

    out, folder = runs["tune"]
    with pytest.MonkeyPatch.context() as patch:  # the command as printed from the example's folder
        patch.chdir(folder)
        expected = dashboard_command("sqlite:///lambda.db")
    assert f"watch it with: {expected}" in out
    assert "best λ = " in out
    study = optuna.load_study(study_name="tune-lambda", storage=f"sqlite:///{folder}/lambda.db")
    assert len(study.trials) == 2
    for trial in study.trials:
        assert 1e-6 <= trial.params["policy_action_penalty"] <= 0.1


def test_resume_long_run_continues_after_a_sigterm(runs: dict[str, tuple[str, Path]]) -> None:
    first, _ = runs["resume1"]
    second, _ = runs["resume2"]
    assert "starting a new run" in first
    assert f"stopped at step {STEPS // 2 + 1} of {STEPS}" in first  # one step past the checkpoint
    assert f"(step {STEPS // 2})" in second  # resumed from the SIGTERM's checkpoint
    assert f"finished at step {STEPS} of {STEPS}" in second
    assert f"step_{STEPS:012d}" in second.splitlines()[-1]
