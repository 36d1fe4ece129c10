"""Load (slow): several training processes at once on this machine, two of them killed and
resumed; the sweep's worker processes sharing one SQLite study.

``pytest tests/runs/test_load.py -m slow -s`` prints the measured times (benchmarks.md,
Reliability).
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

N_STEPS = 3000
LOG_EVERY = 250
CKPT_EVERY = 500
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
TINY = [
    "-params",
    "learning_starts:100",
    "batch_size:32",
    "buffer_size:5000",
    f"log_interval_steps:{LOG_EVERY}",
    "policy_kwargs:dict(net_arch=[32, 32])",
]


def _logged_steps(run_dir: Path) -> list[int]:
    path = run_dir / "progress.csv"
    if not path.is_file():
        return []
    with path.open(newline="") as f:  # read while SB3 appends, or rewrites it for a new column
        rows = list(csv.DictReader(f))
    try:
        return [int(float(r["time/total_timesteps"])) for r in rows]
    except (KeyError, TypeError, ValueError):  # caught half-written: read it again next poll
        return []


def _train(log_dir: Path, seed: int) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sb3_continuing.train",
            "--env",
            "ContinuingReacher-noreset",
            "-n",
            str(N_STEPS),
            "--seed",
            str(seed),
            "--log-dir",
            str(log_dir),
            "--checkpoint-interval-steps",
            str(CKPT_EVERY),
            *TINY,
        ],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_four_training_processes_at_once_two_killed_and_resumed(tmp_path: Path) -> None:
    start = time.monotonic()
    logs = [tmp_path / f"w{i}" for i in range(4)]
    procs = [_train(log, seed) for seed, log in enumerate(logs)]
    runs = [log / "continuing_sac" / "ContinuingReacher-noreset_1" for log in logs]
    # SIGKILL workers 0 and 1 once they have logged 1000 steps
    deadline = time.monotonic() + 900
    killed_at = {}
    while len(killed_at) < 2:
        for i in (0, 1):
            steps = [] if i in killed_at else _logged_steps(runs[i])
            if steps[-1:] >= [1000]:
                procs[i].send_signal(signal.SIGKILL)
                procs[i].wait()
                killed_at[i] = (_logged_steps(runs[i]) or steps)[-1]
        assert time.monotonic() < deadline, "workers too slow"
        time.sleep(0.05)
    resumed = [
        subprocess.Popen(
            [sys.executable, "-m", "sb3_continuing.train", "--resume", str(runs[i])],
            env=ENV,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in (0, 1)
    ]
    for proc in [*procs[2:], *resumed]:
        _, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err[-2000:]
    elapsed = time.monotonic() - start
    for run in runs:
        # every window logged once, none lost, none doubled, also across the kill and resume
        assert _logged_steps(run) == list(range(LOG_EVERY, N_STEPS + 1, LOG_EVERY)), run
        assert sorted(p.name for p in (run / "checkpoints").glob("step_*")) == [
            "step_000000002500",
            "step_000000003000",
        ]
        assert (run / "model.zip").is_file()
    print(
        f"\n4 processes x {N_STEPS} steps (2 SIGKILLed at logged steps {killed_at} and "
        f"resumed): {elapsed:.0f} s wall on {os.cpu_count()} cores"
    )


EXPERIMENT = """\
figure: load-test
description: 2 settings x 4 seeds of tiny continuing Reacher runs.
conf: continuing_sac.yml
seeds: 4
n_timesteps: 300
budget:
  smoke:
    n_timesteps: 300
    hyperparams:
      learning_starts: 50
      batch_size: 16
      buffer_size: 1000
      log_interval_steps: 100
      policy_kwargs: {net_arch: [16]}
  short: {}
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - {name: reset, label: resets, env: ContinuingReacher-reset}
  - {name: noreset, label: no resets, env: ContinuingReacher-noreset}
"""


def test_sweep_workers_share_one_sqlite_study(tmp_path: Path) -> None:
    pytest.importorskip("sb3_continuing.sweep")
    import optuna

    experiment = tmp_path / "load_test.yml"
    experiment.write_text(EXPERIMENT)
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    start = time.monotonic()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "sb3_continuing.sweep",
            "-conf",
            str(experiment),
            "--budget",
            "smoke",
            "--n-jobs",
            "4",
            "--storage",
            storage,
            "--study-name",
            "load",
            "--log-dir",
            str(tmp_path / "runs"),
        ],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=900,
    )
    elapsed = time.monotonic() - start
    assert done.returncode == 0, done.stderr[-2000:]
    study = optuna.load_study(study_name="load", storage=storage)
    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    points = [(t.params["setting"], t.params["seed"]) for t in complete]
    grid = {(s, seed) for s in ("reset", "noreset") for seed in range(4)}
    assert sorted(points) == sorted(grid)  # every point once: none lost, none doubled
    assert not [t for t in trials if t.state == optuna.trial.TrialState.RUNNING]
    for setting, seed in grid:
        assert (tmp_path / "runs" / setting / f"seed_{seed}" / "model.zip").is_file()
    print(f"\nsweep of 8 runs on 4 worker processes, one SQLite study: {elapsed:.0f} s wall")
