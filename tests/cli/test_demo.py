"""``make demo``'s last lines: the commands it prints work without an activated environment."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_continuing.cli import demo
from sb3_continuing.runs.command_line import script_command


def test_script_command_names_the_script_beside_this_python(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bin_dir = tmp_path / ".venv" / "bin"
    bin_dir.mkdir(parents=True)
    monkeypatch.setattr(sys, "executable", str(bin_dir / "python"))
    monkeypatch.chdir(tmp_path)
    assert (
        script_command("tensorboard", "tensorboard.main") == ".venv/bin/python -m tensorboard.main"
    )
    (bin_dir / "tensorboard").write_text("#!/bin/sh\n")
    assert script_command("tensorboard") == ".venv/bin/tensorboard"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert script_command("tensorboard") == str(bin_dir / "tensorboard")


def test_demo_prints_a_tensorboard_command_that_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.chdir(tmp_path)
    assert demo.main(["--steps", "20", "--log-dir", "runs"]) == 0
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if "TensorBoard:" in line)
    match = re.search(r"TensorBoard:\s+(.*) --logdir runs\s+\(then open", line)
    assert match, line
    # a fresh shell: the environment's bin folder is not on PATH (make demo does not activate)
    env = {**os.environ, "PATH": "/usr/bin:/bin"}
    done = subprocess.run(
        [*shlex.split(match.group(1)), "--version"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]


def test_demo_prints_an_evaluate_command_that_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.chdir(tmp_path)
    assert demo.main(["--steps", "20", "--log-dir", "runs"]) == 0
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if "evaluate it:" in line)
    command = shlex.split(line.split("evaluate it:", 1)[1])
    assert command[1:3] == ["-m", "sb3_continuing.evaluate"]
    assert command[-2:] == ["--steps", "1000"]
    assert (Path(command[3]) / "config.yml").is_file()
    command[-1] = "50"  # the printed command, on fewer steps
    env = {**os.environ, "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "ContinuingReacher-noreset" in done.stdout
