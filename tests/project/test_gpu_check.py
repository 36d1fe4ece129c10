"""benchmarks/gpu_check.sh, the GPU checks in one command, run here on the CPU (DEVICE=cpu)."""

from __future__ import annotations

import importlib.metadata
import os
import re
import subprocess
import sys
from pathlib import Path

import torch as th

ROOT = Path(__file__).resolve().parents[2]
TINY = "--steps 2 --sb3-steps 2 --warmup 1 --learning-starts 5 --threads 1"


def _check(tmp_path: Path, bench_args: str) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "PYTHON": sys.executable,
        "DEVICE": "cpu",
        "OUT": str(tmp_path / "out"),
        "GPU_CHECK_WHEELS": str(tmp_path / "no_wheels"),  # this venv has the packages
        "GPU_CHECK_AGENTS": "1",
        "GPU_CHECK_BENCH_ARGS": bench_args,
    }
    return subprocess.run(
        ["bash", "benchmarks/gpu_check.sh"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_gpu_check_runs_the_gpu_tests_and_the_benchmark_and_keeps_both_logs(tmp_path) -> None:
    done = _check(tmp_path, TINY)
    assert done.returncode == 0, done.stdout + done.stderr
    out = tmp_path / "out"
    tests = (out / "gpu_tests.log").read_text()
    assert re.search(r"^python 3\.\d+\.\d+ \| torch \S+ \| cuda \S+ \| ", tests, re.MULTILINE)
    assert "gymnasium 1.4.0 | mujoco 3.11.0 | sb3 2.9.2" in tests
    # without a CUDA device every gpu test skips with its reason; with one they run there
    assert ("3 passed" if th.cuda.is_available() else "3 skipped") in tests
    bench = (out / "population_cuda.log").read_text().strip().splitlines()
    assert bench[0].startswith("torch ")
    assert "cpu: " in bench[0]
    assert "| population K=1 |" in "\n".join(bench)
    assert re.fullmatch(r"aggregate_speedup=\d+\.\d{3}", bench[-1])
    assert done.stdout.strip().splitlines()[-1] == (
        f"gpu_check: tests exit 0, benchmark exit 0; logs in {out}"
    )


def test_a_failing_benchmark_fails_the_check(tmp_path) -> None:
    done = _check(tmp_path, "--steps 0")
    assert done.returncode != 0
    assert "benchmark exit 2" in done.stdout.strip().splitlines()[-1]
    assert "--steps" in (tmp_path / "out" / "population_cuda.log").read_text()


def test_the_carried_wheels_are_the_versions_installed_here() -> None:
    """The GPU machine gets the versions that this project pins and tests (pyproject.toml)."""
    text = (ROOT / "benchmarks" / "gpu_wheels.sh").read_text()
    block = re.search(r"WHEELS=\((.*?)\)", text, re.DOTALL)
    assert block is not None
    pins = dict(line.strip().split("==") for line in block.group(1).split())
    assert {"gymnasium", "mujoco", "gymnasium-robotics", "stable-baselines3"} <= set(pins)
    for name, version in pins.items():
        assert importlib.metadata.version(name) == version, name
