"""Sweeps and tuning that survive Ctrl-C and failures: the next run of the same command finishes
what is unfinished (an interrupted run resumes from its checkpoint, a failed point is retried),
and every trial prints a line."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import optuna
import pandas as pd
import pytest
import yaml

from sb3_continuing.experiments.sweep import (
    METRIC_NAME,
    SweepSpec,
    dashboard_command,
    grid_status,
    run_sweep,
)
from sb3_continuing.experiments.tune import TuneSpec, run_tuning

ROOT = Path(__file__).resolve().parents[2]
TINY = {
    "learning_starts": 50,
    "batch_size": 32,
    "buffer_size": 2000,
    "log_interval_steps": 100,
    "policy_kwargs": {"net_arch": [32]},
}
FAIL = optuna.trial.TrialState.FAIL
COMPLETE = optuna.trial.TrialState.COMPLETE
WAITING = optuna.trial.TrialState.WAITING


def _experiment(path: Path, settings: list[dict], seeds: int, steps: int) -> Path:
    path.write_text(
        yaml.safe_dump(
            {
                "figure": "fig:test",
                "conf": "continuing_sac.yml",
                "preset": "paper",
                "seeds": seeds,
                "n_timesteps": steps,
                "budget": {"paper": {"hyperparams": TINY}},
                "settings": settings,
            }
        )
    )
    return path


def _rows(run_dir: Path) -> pd.DataFrame:
    return pd.read_csv(run_dir / "progress.csv")


def _sigint_when(path: Path, timeout: float = 120) -> threading.Thread:
    """Send this process SIGINT (as Ctrl-C does) once ``path`` exists and is not empty."""

    def wait_and_send() -> None:
        deadline = time.monotonic() + timeout
        while not (path.exists() and path.stat().st_size > 0) and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=wait_and_send, daemon=True)
    thread.start()
    return thread


# ----------------------------------------------------------------------------- Ctrl-C
def test_ctrl_c_stops_a_two_process_sweep_and_the_same_command_resumes_it(tmp_path: Path) -> None:
    """Ctrl-C reaches the whole process group, as from a terminal: each worker checkpoints its
    run, the command ends with status 130 and no traceback; run again, it resumes both runs
    from their checkpoints (their first rows are the same rows, not rewritten)."""
    exp = _experiment(
        tmp_path / "exp.yml",
        [{"name": "noreset", "env": "ContinuingReacher-noreset"}],
        seeds=2,
        steps=800,
    )
    log_dir = tmp_path / "runs"
    cmd = [
        sys.executable,
        "-m",
        "sb3_continuing.sweep",
        "-conf",
        str(exp),
        "--storage",
        f"sqlite:///{tmp_path / 's.db'}",
        "--log-dir",
        str(log_dir),
        "--n-jobs",
        "2",
        "--checkpoint-interval-steps",
        "100",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    first = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    runs = [log_dir / "noreset" / f"seed_{k}" for k in (0, 1)]
    deadline = time.monotonic() + 240
    while not all(list((r / "checkpoints").glob("step_*")) for r in runs):
        assert first.poll() is None, first.communicate()
        assert time.monotonic() < deadline, "the workers never checkpointed"
        time.sleep(0.2)
    os.killpg(first.pid, signal.SIGINT)  # Ctrl-C in a terminal
    out, err = first.communicate(timeout=120)
    assert first.returncode == 130, (out, err)
    assert "Traceback" not in out + err
    assert err.count("SIGINT received: finishing the step, writing a checkpoint") == 2
    assert "0/2 runs complete" in out
    assert "interrupted: 2 run(s) checkpointed; the same command again resumes them" in out
    before = {r: _rows(r) for r in runs}
    assert all(len(b) >= 1 for b in before.values())

    again = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    # Every point completes, resumed: no attempt fails (a saved MuJoCo state whose island
    # arrays had another size than a forward pass's failed to load, and the retry restarted
    # the point from step 0: 2 of 5 fresh-clone runs before wrappers.state was fixed)
    assert "2/2 runs complete, 0 failed attempt(s)" in again.stdout, again.stdout + again.stderr
    for run in runs:
        rows = _rows(run)
        assert rows["time/total_timesteps"].tolist() == list(range(100, 900, 100))
        kept = before[run]
        # resumed, not restarted: the rows up to the checkpoint are the first process's rows
        # (a restart would write new wall times)
        assert len(pd.merge(kept, rows, how="inner")) == len(kept), run.name
        assert (run / "model.zip").exists()
    lines = [ln for ln in again.stdout.splitlines() if ln.startswith("trial ")]
    assert len(lines) == 2
    for line in lines:
        assert re.fullmatch(
            r"trial \d+ setting=noreset seed=[01]: avg_reward=\S+ in \d+\.\d s on \S+; "
            r"[12]/2 done, [01] left",
            line,
        ), line


def test_ctrl_c_in_a_single_process_tune_resumes_the_trial_next_time(tmp_path: Path) -> None:
    spec = TuneSpec(
        env="ContinuingReacher-noreset",
        params=("r_bar_step_size",),
        storage=f"sqlite:///{tmp_path / 'tune.db'}",
        study_name=f"t-{uuid.uuid4().hex[:8]}",
        n_trials=1,
        n_timesteps=600,
        hyperparams=TINY,
        log_dir=str(tmp_path / "runs"),
        checkpoint_interval_steps=100,
    )
    run_dir = tmp_path / "runs" / "trial_0"
    _sigint_when(run_dir / "progress.csv")
    study = run_tuning(spec)
    assert study.user_attrs["interrupted"] is True
    trials = study.get_trials()
    assert [t.state for t in trials] == [FAIL, WAITING]
    assert trials[0].user_attrs["interrupted"].startswith("SIGINT at step ")
    assert trials[1].user_attrs["resume"] is True
    before = _rows(run_dir)

    study = run_tuning(spec)
    trials = study.get_trials()
    assert [t.state for t in trials] == [FAIL, COMPLETE]
    assert trials[1].user_attrs["run_dir"] == str(run_dir)
    rows = _rows(run_dir)
    assert rows["time/total_timesteps"].tolist() == [100, 200, 300, 400, 500, 600]
    assert len(pd.merge(before, rows, how="inner")) == len(before)  # kept, not rewritten
    assert trials[1].value == pytest.approx(rows["continuing/avg_reward"].mean())
    assert study.metric_names == [METRIC_NAME]


# ----------------------------------------------------------------------------- failures
def test_a_failed_point_is_retried_then_rerun_by_the_same_command_after_a_fix(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from sb3_continuing.cli.sweep import main

    good = {"name": "good", "env": "ContinuingReacher-noreset"}
    bad = {"name": "bad", "env": "ContinuingReacher-noreset"}
    exp = _experiment(tmp_path / "exp.yml", [good, bad], seeds=1, steps=200)
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "bad").write_text("a file where the run folder's parent goes")
    args = ["-conf", str(exp), "--storage", f"sqlite:///{tmp_path / 's.db'}"]
    args += ["--log-dir", str(tmp_path / "runs"), "--study-name", "s"]
    assert main(args) == 1
    out = capsys.readouterr().out
    assert "1/2 runs complete, 2 failed attempt(s)" in out  # the first try and one retry
    assert "left: setting=bad seed=0 failed: NotADirectoryError: " in out
    assert "the same command again retries what is left" in out
    assert re.search(r"trial \d+ setting=bad seed=0: failed in .* \(retry queued\)", out)
    assert re.search(r"trial \d+ setting=bad seed=0: failed in .* \(no retry left\)", out)

    (tmp_path / "runs" / "bad").unlink()  # the fix
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "2/2 runs complete" in out
    assert "trial 0 " not in out  # the earlier command's trials are not printed again
    study = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 's.db'}")
    done = [t for t in study.trials if t.state == COMPLETE]
    assert sorted(t.params["setting"] for t in done) == ["bad", "good"]  # each once
    assert _rows(tmp_path / "runs" / "bad" / "seed_0")["time/total_timesteps"].tolist() == [
        100,
        200,
    ]


def test_max_retries_zero_leaves_the_point_and_the_old_spelling_still_works(
    tmp_path: Path,
) -> None:
    from sb3_continuing.cli.sweep import build_parser, spec_from_args

    exp = _experiment(
        tmp_path / "exp.yml", [{"name": "bad", "env": "ContinuingReacher-noreset"}], 1, 100
    )
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "bad").write_text("not a folder")
    base = ["-conf", str(exp), "--log-dir", str(tmp_path / "runs")]
    assert spec_from_args(build_parser().parse_args([*base, "--max-retry", "0"])).max_retries == 0
    spec = spec_from_args(build_parser().parse_args([*base, "--max-retries", "0"]))
    status = run_sweep(spec)
    assert status.failed == 1
    assert list(status.left) == [("bad", 0)]
    assert not status.done
    assert not status.stopped


def test_interrupted_sweep_point_resumes_in_process(tmp_path: Path) -> None:
    exp = _experiment(
        tmp_path / "exp.yml", [{"name": "only", "env": "ContinuingReacher-noreset"}], 1, 500
    )
    spec = SweepSpec(
        experiment=str(exp),
        budget="paper",
        storage=f"sqlite:///{tmp_path / 's.db'}",
        study_name="s",
        log_dir=str(tmp_path / "runs"),
        checkpoint_interval_steps=100,
    )
    run_dir = tmp_path / "runs" / "only" / "seed_0"
    _sigint_when(run_dir / "progress.csv")
    status = run_sweep(spec)
    assert status.stopped
    assert status.interrupted == 1
    assert status.failed == 0
    assert status.left == {}
    status = run_sweep(spec)
    assert status.done
    assert not status.stopped
    assert _rows(run_dir)["time/total_timesteps"].tolist() == [100, 200, 300, 400, 500]
    study = optuna.load_study(study_name="s", storage=spec.storage)
    assert grid_status(study, 1).complete == {("only", 0)}
    assert study.metric_names == [METRIC_NAME]  # optuna-dashboard: "avg_reward", not "Objective 0"


# ----------------------------------------------------------------------------- the dashboard
def test_the_printed_dashboard_command_runs() -> None:
    command = dashboard_command("sqlite:////tmp/x.db")
    exe, url = command.split()
    assert url == "sqlite:////tmp/x.db"
    assert shutil.which(exe) or Path(exe).is_file()
    help_text = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=120)
    assert help_text.returncode == 0
    assert "storage" in help_text.stdout
    # a password never appears, and the printed URL is the one libpq completes
    pg = dashboard_command("postgresql://sb3c:secret@db:5432/sb3c")
    assert "secret" not in pg
    assert pg.split()[1] == "postgresql+psycopg2://sb3c@db:5432/sb3c"
    assert "PGPASSWORD" in pg


def _plain_sweep(tmp_path: Path, name: str, seeds: int) -> SweepSpec:
    """A sweep of one setting (plain continuing Reacher) over ``seeds`` seeds, in sqlite."""
    plain = {"name": "plain", "env": "ContinuingReacher-noreset"}
    return SweepSpec(
        experiment=str(_experiment(tmp_path / "e.yml", [plain], seeds=seeds, steps=200)),
        budget="paper",
        storage=f"sqlite:///{tmp_path / 's.db'}",
        study_name=name,
        log_dir=str(tmp_path / "runs"),
    )


def test_a_trial_that_draws_a_queued_point_is_skipped_and_the_queued_trial_trains_it(
    tmp_path: Path,
) -> None:
    """The grid sampler counts a ``WAITING`` trial's point as unvisited, so a worker's new trial
    can draw the point that a retry (or a population worker's give-back) has queued: that trial
    is the duplicate, skipped, and the queued one, asked next, is the point's to train."""
    from sb3_continuing.experiments.sweep import (
        create_sweep_study,
        holder_of,
        load_sweep_experiment,
        open_study,
        run_point,
    )
    from sb3_continuing.experiments.trials import queue_retry

    spec = _plain_sweep(tmp_path, "race", seeds=2)
    exp = load_sweep_experiment(spec)
    create_sweep_study(spec, exp)
    study = open_study(spec, exp)
    first = study.ask()  # a point's first attempt, failed: its retry is queued
    first.suggest_categorical("setting", ["plain"])
    first.suggest_categorical("seed", [0, 1])
    study.tell(first, state=FAIL)
    frozen = study._storage.get_trial(first._trial_id)
    key = ("plain", int(frozen.params["seed"]))
    queue_retry(study, frozen, resume=False, attempt=1, reason="error")
    queued = next(t for t in study.trials if t.state == WAITING)
    racer_id = study._storage.create_new_trial(
        study._study_id,
        template_trial=optuna.trial.create_trial(
            state=optuna.trial.TrialState.RUNNING,
            params=frozen.params,
            distributions=frozen.distributions,
        ),
    )
    racer = optuna.Trial(study, racer_id)
    with pytest.raises(optuna.TrialPruned, match="duplicate grid point"):
        run_point(spec, exp, racer, [])
    skipped = study._storage.get_trial(racer_id)
    assert skipped.user_attrs["skipped"] == f"grid point taken by trial {queued.number}"
    retry = study.ask()  # the queued trial, popped
    assert retry.number == queued.number
    assert holder_of(study, retry, key) is None  # skipped trials hold nothing


def test_a_trial_holds_its_point_from_the_moment_it_is_asked(tmp_path: Path) -> None:
    """Before a trial has suggested its setting and seed, its grid sampler's ``grid_id`` says
    which point it drew: a later trial of that point is the duplicate."""
    from sb3_continuing.experiments.sweep import (
        create_sweep_study,
        holder_of,
        load_sweep_experiment,
    )

    spec = _plain_sweep(tmp_path, "asked", seeds=2)
    study = create_sweep_study(spec, load_sweep_experiment(spec))
    early = study.ask()  # drew a point; nothing suggested yet
    system_attrs = study._storage.get_trial_system_attrs(early._trial_id)
    late_id = study._storage.create_new_trial(
        study._study_id,
        template_trial=optuna.trial.create_trial(
            state=optuna.trial.TrialState.RUNNING, system_attrs=dict(system_attrs)
        ),
    )
    late = optuna.Trial(study, late_id)
    key = (late.suggest_categorical("setting", ["plain"]), late.suggest_categorical("seed", [0, 1]))
    held = holder_of(study, late, key)  # type: ignore[arg-type]
    assert held is not None
    assert held.number == early.number
    assert holder_of(study, early, key) is None  # type: ignore[arg-type]


def test_of_two_queued_copies_of_a_point_the_first_trains_it(tmp_path: Path) -> None:
    """Two commands that start together can both queue a failed point again: whichever order
    their workers take the copies in, the lower-numbered copy trains and the other gives way
    (never both, which would leave the point untrained)."""
    import dataclasses

    from sb3_continuing.experiments.sweep import (
        create_sweep_study,
        holder_of,
        load_sweep_experiment,
    )
    from sb3_continuing.experiments.trials import queue_retry

    spec = _plain_sweep(tmp_path, "twice", seeds=1)
    key = ("plain", 0)

    def two_copies(name: str) -> tuple[optuna.Study, list[int]]:
        study = create_sweep_study(
            dataclasses.replace(spec, study_name=name), load_sweep_experiment(spec)
        )
        failed = study.ask()
        failed.suggest_categorical("setting", ["plain"])
        failed.suggest_categorical("seed", [0])
        study.tell(failed, state=FAIL)
        for _ in range(2):
            frozen = study._storage.get_trial(failed._trial_id)
            queue_retry(study, frozen, resume=False, attempt=0, reason="the command ran again")
        return study, [t._trial_id for t in study.trials if t.state == WAITING]

    study, (low, high) = two_copies("in-order")
    first = study.ask()  # the lower copy, taken while the other still waits
    assert first._trial_id == low
    assert holder_of(study, first, key) is None  # type: ignore[arg-type]
    second = study.ask()
    held = holder_of(study, second, key)  # type: ignore[arg-type]
    assert held is not None
    assert held.number == first.number

    study, (low, high) = two_copies("reversed")  # the higher copy taken while the lower waits
    study._storage.set_trial_state_values(high, optuna.trial.TrialState.RUNNING)
    held = holder_of(study, optuna.Trial(study, high), key)  # type: ignore[arg-type]
    assert held is not None
    assert held.number == study._storage.get_trial(low).number
