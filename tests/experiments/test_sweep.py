"""Sweeps: every grid point runs exactly once across workers; a killed worker's trial is retried."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import optuna
import pandas as pd
import pytest
import yaml

from sb3_continuing.experiments.sweep import (
    SweepSpec,
    dashboard_command,
    grid_status,
    make_storage,
    mask_password,
    run_sweep,
    work,
)

ROOT = Path(__file__).resolve().parents[2]
POSTGRES_URL = os.environ.get("SB3C_POSTGRES_URL", "postgresql://sb3c:sb3c@127.0.0.1:5432/sb3c")
TINY = {
    "learning_starts": 50,
    "batch_size": 32,
    "buffer_size": 2000,
    "log_interval_steps": 100,
    "policy_kwargs": {"net_arch": [32]},
}


def _experiment(path: Path, settings: list[dict], seeds: int, steps: int, **hyper: object) -> Path:
    path.write_text(
        yaml.safe_dump(
            {
                "figure": "fig:test",
                "conf": "continuing_sac.yml",
                "preset": "paper",
                "seeds": seeds,
                "n_timesteps": steps,
                "budget": {"paper": {"hyperparams": {**TINY, **hyper}}},
                "settings": settings,
            }
        )
    )
    return path


def _postgres_or_skip() -> str:
    try:
        storage = make_storage(POSTGRES_URL)
        del storage
    except ValueError as exc:
        pytest.skip(
            f"no PostgreSQL server at {mask_password(POSTGRES_URL)} ({exc}); "
            "run .ci/postgres.sh or set SB3C_POSTGRES_URL"
        )
    return POSTGRES_URL


def test_two_worker_processes_run_every_point_once(tmp_path: Path) -> None:
    exp = _experiment(
        tmp_path / "exp.yml",
        [
            {"name": "reset", "env": "ContinuingReacher-reset"},
            {"name": "noreset", "env": "ContinuingReacher-noreset"},
        ],
        seeds=2,
        steps=200,
    )
    spec = SweepSpec(
        experiment=str(exp),
        budget="paper",
        storage=f"sqlite:///{tmp_path / 's.db'}",
        study_name=f"grid-{uuid.uuid4().hex[:8]}",
        log_dir=str(tmp_path / "runs"),
        heartbeat_interval=2,
        grace_period=10,
    )
    status = run_sweep(spec, n_jobs=2)
    assert status.done
    study = optuna.load_study(study_name=spec.study_name, storage=spec.storage)
    ran = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    points = sorted((t.params["setting"], t.params["seed"]) for t in ran)
    assert points == sorted([(s, k) for s in ("reset", "noreset") for k in (0, 1)])  # once each
    hosts_pids = {t.user_attrs["run_dir"] for t in ran}
    assert len(hosts_pids) == 4
    run_dirs = sorted((tmp_path / "runs").glob("*/seed_*"))
    assert len(run_dirs) == 4
    for trial in ran:
        progress = pd.read_csv(Path(trial.user_attrs["run_dir"]) / "progress.csv")
        assert progress["time/total_timesteps"].tolist() == [100, 200]
        assert trial.value == pytest.approx(progress["continuing/avg_reward"].mean())
        config = yaml.safe_load((Path(trial.user_attrs["run_dir"]) / "config.yml").read_text())
        assert (config["extra"]["setting"], config["seed"]) == (
            trial.params["setting"],
            trial.params["seed"],
        )


@pytest.mark.parametrize(
    "backend",
    [
        pytest.param("sqlite", marks=pytest.mark.slow),
        pytest.param("postgres", marks=pytest.mark.postgres),
    ],
)
def test_killed_worker_trial_is_retried(backend: str, tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}" if backend == "sqlite" else _postgres_or_skip()
    # 1500 steps: 1000 fast random ones, then learning; long enough to be killed mid-run
    exp = _experiment(
        tmp_path / "exp.yml",
        [{"name": "only", "env": "ContinuingReacher-noreset"}],
        seeds=1,
        steps=1500,
        learning_starts=1000,
    )
    name = f"kill-{uuid.uuid4().hex[:8]}"
    log_dir = tmp_path / "runs"
    cmd = [
        sys.executable,
        "-m",
        "sb3_continuing.sweep",
        "-conf",
        str(exp),
        "--storage",
        url,
        "--study-name",
        name,
        "--log-dir",
        str(log_dir),
        "--heartbeat-interval",
        "1",
        "--grace-period",
        "3",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    first = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    progress = log_dir / "only" / "seed_0" / "progress.csv"
    deadline = time.monotonic() + 120
    while not (progress.exists() and progress.stat().st_size > 0):  # mid-run: a window logged
        assert first.poll() is None, first.stdout.read() if first.stdout else ""
        assert time.monotonic() < deadline, "the first worker never started its run"
        time.sleep(0.2)
    first.send_signal(signal.SIGKILL)
    out = first.communicate()[0]
    assert f"watch it with: {dashboard_command(url)}" in out
    storage = make_storage(url, heartbeat_interval=1, grace_period=3)
    study = optuna.load_study(study_name=name, storage=storage)
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.RUNNING]  # left behind
    spec = SweepSpec(
        experiment=str(exp),
        budget="paper",
        storage=url,
        study_name=name,
        log_dir=str(log_dir),
        heartbeat_interval=1,
        grace_period=3,
        poll_s=0.5,
    )
    status = work(spec)  # a second worker: waits out the grace period, then retries
    assert status.done
    trials = study.get_trials()
    assert [t.state for t in trials] == [
        optuna.trial.TrialState.FAIL,
        optuna.trial.TrialState.COMPLETE,
    ]
    assert trials[1].user_attrs["retry_of"] == 0
    assert trials[1].user_attrs["resume"] is True  # from a checkpoint (none yet: from the start)
    assert trials[1].params == trials[0].params == {"setting": "only", "seed": 0}
    rows = pd.read_csv(progress)["time/total_timesteps"].tolist()
    assert rows == list(range(100, 1600, 100))  # the retry ran the whole run again
    assert (progress.parent / "model.zip").exists()
    assert grid_status(study, 1).failed == 1


def test_unreachable_storage_and_masking(capsys: pytest.CaptureFixture) -> None:
    from sb3_continuing.cli.sweep import main

    rc = main(
        [
            "-conf",
            str(ROOT / "zoo_configs/experiments/penalties.yml"),
            "--budget",
            "smoke",
            "--storage",
            "postgresql://a:pw@127.0.0.1:1/x",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1
    assert "cannot reach storage postgresql+psycopg2://a:***@127.0.0.1:1/x" in err
    assert mask_password("postgresql://u:p@h:1/d") == "postgresql://u:***@h:1/d"


@pytest.mark.postgres
def test_a_url_without_password_takes_it_from_pgpass(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """libpq's own places (here PGPASSFILE) give the password, so it never is in a command."""
    _postgres_or_skip()
    url = "postgresql://sb3c@127.0.0.1:5432/sb3c"
    monkeypatch.delenv("PGPASSWORD", raising=False)
    monkeypatch.setenv("PGPASSFILE", str(tmp_path / "missing"))
    with pytest.raises(ValueError, match="no password supplied"):
        make_storage(url)
    pgpass = tmp_path / "pgpass"
    pgpass.write_text("127.0.0.1:5432:sb3c:sb3c:sb3c\n")
    pgpass.chmod(0o600)
    monkeypatch.setenv("PGPASSFILE", str(pgpass))
    storage = make_storage(url)
    name = f"pgpass-{uuid.uuid4().hex[:8]}"
    optuna.create_study(study_name=name, storage=storage)
    assert name in optuna.get_all_study_names(storage)
    optuna.delete_study(study_name=name, storage=storage)


def test_a_storage_whose_tables_another_command_is_creating_opens(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two sweep commands started at once on one new database: the slower one's table creation
    fails with "already exists" (seen with two `--settings` sweeps on one sqlite file); it must
    open the storage that the faster one made, and any other error still stops it at once."""
    import sb3_continuing.experiments.storage as sweep

    real, calls = sweep.RDBStorage, []

    races = [
        "(sqlite3.OperationalError) table study_directions already exists",
        "(sqlite3.IntegrityError) UNIQUE constraint failed: alembic_version.version_num",
    ]

    def racing(*args: object, **kwargs: object) -> object:
        calls.append(1)
        if len(calls) <= len(races):
            raise RuntimeError(races[len(calls) - 1])
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(sweep, "RDBStorage", racing)
    url = f"sqlite:///{tmp_path / 'new.db'}"
    assert isinstance(make_storage(url), real)
    assert len(calls) == 3

    def broken(*args: object, **kwargs: object) -> object:
        calls.append(1)
        raise RuntimeError("(sqlite3.OperationalError) unable to open database file")

    monkeypatch.setattr(sweep, "RDBStorage", broken)
    calls.clear()
    with pytest.raises(ValueError, match=r"cannot reach storage .*unable to open database file"):
        make_storage(url)
    assert len(calls) == 1
