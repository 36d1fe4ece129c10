"""Sweeps with --agents-per-process: the same study and run folders as without, resumable."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
import pytest
import torch as th
import yaml

from sb3_continuing import ContinuingSAC
from sb3_continuing.experiments.population_sweep import Point, population_key, take_population
from sb3_continuing.experiments.sweep import SweepSpec, load_sweep_experiment, run_sweep, work
from sb3_continuing.runs.checkpoint import (
    CheckpointWarning,
    checkpoint_step,
    latest_checkpoint,
    list_checkpoints,
)

ROOT = Path(__file__).resolve().parents[2]
TINY = {
    "learning_starts": 50,
    "batch_size": 32,
    "buffer_size": 2000,
    "log_interval_steps": 100,
    "policy_kwargs": {"net_arch": [32]},
}
SETTINGS = [
    {"name": "plain", "env": "ContinuingReacher-noreset"},
    {
        "name": "penalty",
        "env": "ContinuingReacher-noreset",
        "hyperparams": {"reward_action_penalty": 0.001},
    },
    {"name": "resets", "env": "ContinuingReacher-reset"},
    {"name": "rnd", "env": "ContinuingReacher-noreset", "switches": {"c_int": 0.1}},
    {
        "name": "schedule",
        "env": "ContinuingReacher-noreset",
        "hyperparams": {"learning_rate": "lin_3e-4"},
    },
    {
        "name": "tanh",
        "env": "ContinuingReacher-noreset",
        "hyperparams": {"policy_kwargs": {"net_arch": [32], "activation_fn": "nn.Tanh"}},
    },
]


def _experiment(path: Path, settings: list[dict], seeds: int, steps: int, **hyper: Any) -> Path:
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


def _spec(exp: Path, folder: Path, k: int, **kw: Any) -> SweepSpec:
    return SweepSpec(
        experiment=str(exp),
        budget="paper",
        storage=f"sqlite:///{folder / 's.db'}",
        study_name=f"pop-{uuid.uuid4().hex[:8]}",
        log_dir=str(folder / "runs"),
        heartbeat_interval=2,
        grace_period=10,
        checkpoint_interval_steps=100,
        agents_per_process=k,
        **kw,
    )


def _files(run_dir: Path) -> list[str]:
    names = []
    for p in sorted(run_dir.rglob("*")):
        if p.is_file() and p.name != ".lock":
            rel = p.relative_to(run_dir).as_posix()
            names.append("events.out.tfevents" if "tfevents" in rel else rel)
    return sorted(names)


def test_population_key_groups_what_a_population_can_share(tmp_path: Path) -> None:
    exp = load_sweep_experiment(
        _spec(_experiment(tmp_path / "e.yml", SETTINGS, seeds=2, steps=200), tmp_path, 8)
    )
    keys = {s.name: population_key(exp.run_config(s.name, 0)) for s in exp.settings}
    assert keys["plain"] is not None
    assert keys["penalty"] == keys["plain"]  # λ is a per-agent keyword
    assert population_key(exp.run_config("plain", 1)) == keys["plain"]  # the seed too
    assert keys["resets"] not in (None, keys["plain"])  # another task
    assert keys["rnd"] not in (None, keys["plain"])  # RND on: a population of its own
    assert keys["schedule"] is None  # a learning-rate schedule: it runs alone
    assert keys["tanh"] not in (None, keys["plain"])  # the population refuses it when built

    def point(setting: str, seed: int) -> Point:
        return Point(None, setting, seed, None, Path(), keys[setting], None)  # type: ignore[arg-type]

    pool = [point("plain", 0), point("resets", 0), point("penalty", 1), point("plain", 1)]
    pool += [point("penalty", 2), point("schedule", 0)]
    group = take_population(pool, 8)
    assert [(p.setting, p.seed) for p in group] == [
        ("plain", 0),
        ("penalty", 1),
        ("plain", 1),
        ("penalty", 2),
    ]
    assert [(p.setting, p.seed) for p in take_population(pool, 2)] == [("plain", 0), ("penalty", 1)]
    assert [p.setting for p in take_population(pool[1:], 8)] == ["resets"]
    assert [p.setting for p in take_population(pool[-1:], 8)] == ["schedule"]

    # a checkpointed population to rejoin: its agents held here, in its order, at most k
    members = tuple(str(Path(f"runs/plain/seed_{seed}")) for seed in (2, 0, 1))

    def agent(seed: int) -> Point:
        folder = Path(f"runs/plain/seed_{seed}")
        return Point(None, "plain", seed, None, folder, "resume:a", None, members)  # type: ignore[arg-type]

    pool = [agent(0), point("plain", 3), agent(1), agent(2)]
    assert [p.seed for p in take_population(pool, 8)] == [2, 0, 1]
    assert [p.seed for p in take_population(pool, 2)] == [2, 0]  # seed 1 rejoins on its own
    assert [p.seed for p in take_population(pool[:3], 8)] == [0, 1]  # seed 2 is elsewhere
    assert [p.seed for p in take_population(pool[1:], 8)] == [3]


def test_population_sweep_writes_the_study_and_run_folders_of_a_sweep(tmp_path: Path) -> None:
    exp = _experiment(tmp_path / "e.yml", SETTINGS, seeds=2, steps=200)
    studies = {}
    for k in (1, 8):
        spec = _spec(exp, tmp_path / f"k{k}", k)
        status = run_sweep(spec)
        assert status.done
        studies[k] = (spec, optuna.load_study(study_name=spec.study_name, storage=spec.storage))
    single, (pop_spec, pop) = studies[1][1], studies[8]
    assert pop.user_attrs == single.user_attrs
    assert pop.metric_names == single.metric_names == ["avg_reward"]

    def by_point(study: optuna.Study) -> dict[tuple[str, int], optuna.trial.FrozenTrial]:
        return {(t.params["setting"], t.params["seed"]): t for t in study.trials}

    assert len(pop.trials) == len(single.trials) == 12
    one, many = by_point(single), by_point(pop)
    assert sorted(many) == sorted(one)
    for key, t in many.items():
        s = one[key]
        assert t.state == s.state == optuna.trial.TrialState.COMPLETE
        assert (
            sorted(t.user_attrs)
            == sorted(s.user_attrs)
            == [
                "hostname",
                "num_timesteps",
                "run_dir",
            ]
        )
        assert t.user_attrs["num_timesteps"] == 200
        run_dir = Path(t.user_attrs["run_dir"])
        assert run_dir == Path(pop_spec.log_dir) / key[0] / f"seed_{key[1]}"
        single_dir = Path(s.user_attrs["run_dir"])
        assert _files(run_dir) == _files(single_dir)
        assert "checkpoints/step_000000000200/manifest.json" in _files(run_dir)
        progress, single_progress = (pd.read_csv(d / "progress.csv") for d in (run_dir, single_dir))
        # the same columns; their order is the order in which SB3's CSV writer first saw the
        # keys, which may differ (an RND agent's train/ values are recorded at another point)
        assert sorted(progress.columns) == sorted(single_progress.columns), key
        assert progress["time/total_timesteps"].tolist() == [100, 200]
        assert t.value == pytest.approx(progress["continuing/avg_reward"].mean())
        config = yaml.safe_load((run_dir / "config.yml").read_text())
        assert config == yaml.safe_load((single_dir / "config.yml").read_text())
    # points that a population cannot train (a schedule; tanh, refused by the population
    # itself) run alone: the single runs, bit for bit
    for seed in (0, 1):
        assert many[("schedule", seed)].value == one[("schedule", seed)].value
        assert many[("tanh", seed)].value == one[("tanh", seed)].value

    # one population per task (plain and penalty together): its trials run at the same time,
    # a sweep's one by one
    def together(trials: dict, a: tuple[str, int], b: tuple[str, int]) -> bool:
        first, second = trials[a], trials[b]
        return bool(
            first.datetime_start < second.datetime_complete
            and second.datetime_start < first.datetime_complete
        )

    for a, b in [(("plain", 0), ("plain", 1)), (("plain", 1), ("penalty", 0))]:
        assert together(many, a, b)
        assert not together(one, a, b)
    assert together(many, ("resets", 0), ("resets", 1))
    assert together(many, ("rnd", 0), ("rnd", 1))
    # each agent of a population trained with its own setting's λ
    for key, t in many.items():
        params = json.loads((Path(t.user_attrs["run_dir"]) / "hyperparameters.json").read_text())
        assert params["reward_action_penalty"] == (0.001 if key[0] == "penalty" else 0.0)
        assert params["seed"] == key[1]


def _newest(folder: Path) -> int:
    steps = [checkpoint_step(p) or 0 for p in list_checkpoints(folder / "checkpoints")]
    return max(steps, default=0)


def _stop_worker(cmd: list[str], folders: list[Path], past: int, how: str) -> tuple[str, float]:
    """Start the sweep worker ``cmd``; once every run folder has a checkpoint at step ``past``
    or later (mid-run), send it signal ``how``; its output and the time it was sent."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    worker = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    deadline = time.monotonic() + 180
    while not all((f / "checkpoints").is_dir() and _newest(f) >= past for f in folders):
        assert worker.poll() is None, worker.stdout.read() if worker.stdout else ""
        assert time.monotonic() < deadline, f"the sweep never reached step {past}"
        time.sleep(0.2)
    worker.send_signal(getattr(signal, how))
    sent = time.monotonic()
    out = worker.communicate(timeout=120)[0]
    expected = 130 if how == "SIGTERM" else -getattr(signal, how)
    assert worker.returncode == expected, out
    return out, sent


def _sweep_command(exp: Path, storage: str, name: str, log_dir: Path, k: int) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sb3_continuing.sweep",
        "-conf",
        str(exp),
        "--storage",
        storage,
        "--study-name",
        name,
        "--log-dir",
        str(log_dir),
        "--heartbeat-interval",
        "1",
        "--grace-period",
        "5",
        "--checkpoint-interval-steps",
        "100",
        "--agents-per-process",
        str(k),
    ]


def _resume_spec(exp: Path, storage: str, name: str, log_dir: Path, k: int) -> SweepSpec:
    """The sweep of :func:`_sweep_command`, run again in this process."""
    return SweepSpec(
        experiment=str(exp),
        budget="paper",
        storage=storage,
        study_name=name,
        log_dir=str(log_dir),
        heartbeat_interval=1,
        grace_period=5,
        checkpoint_interval_steps=100,
        agents_per_process=k,
        poll_s=0.5,
    )


@pytest.mark.parametrize(
    "how",
    [
        "SIGTERM",  # the worker checkpoints every agent and stops (exit status 130)
        "SIGKILL",  # a dead worker: no checkpoint at the end, its trials retried by the next
    ],
)
def test_a_stopped_population_sweep_resumes_every_agent(how: str, tmp_path: Path) -> None:
    exp = _experiment(tmp_path / "e.yml", SETTINGS[:1], seeds=2, steps=1500, learning_starts=100)
    name = f"stop-{uuid.uuid4().hex[:8]}"
    log_dir = tmp_path / "runs"
    storage = f"sqlite:///{tmp_path / 's.db'}"
    folders = [log_dir / "plain" / "seed_0", log_dir / "plain" / "seed_1"]
    # mid-run: both agents past their second checkpoint (one population: they go in step)
    out, killed_at = _stop_worker(_sweep_command(exp, storage, name, log_dir, 4), folders, 200, how)
    if how == "SIGTERM":
        assert "interrupted: 2 run(s) checkpointed" in out
    stopped_at = {f: checkpoint_step(latest_checkpoint(f / "checkpoints")) for f in folders}
    assert len(set(stopped_at.values())) == 1, stopped_at  # the population's agents go in step
    assert all(200 <= s < 1500 for s in stopped_at.values()), stopped_at  # type: ignore[operator]
    before = {f: pd.read_csv(f / "progress.csv") for f in folders}
    # a damaged newest checkpoint of one agent: the population resumes from the one before
    damaged = list_checkpoints(folders[0] / "checkpoints")
    assert [checkpoint_step(p) for p in damaged][-1] == stopped_at[folders[0]]
    with (damaged[-1] / "replay_buffer.pkl").open("r+b") as f:
        f.truncate(100)
    stopped_at = {f: checkpoint_step(damaged[-2]) for f in folders}
    spec = _resume_spec(exp, storage, name, log_dir, 4)
    if how == "SIGKILL":
        # the dead worker's trials go stale a moment apart (they beat one after another): here
        # agent 1's two seconds after agent 0's, so that the next worker sees agent 0's alone
        # for several polls; it waits for agent 1 and rejoins them as one population
        time.sleep(max(0.0, killed_at + 2.0 - time.monotonic()))
        rdb = optuna.storages.RDBStorage(storage, heartbeat_interval=1, grace_period=5)
        running = optuna.load_study(study_name=name, storage=rdb).get_trials(
            deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)
        )
        late = [t for t in running if t.user_attrs.get("run_dir") == str(folders[1])]
        assert len(late) == 1, [t.user_attrs for t in running]
        rdb.record_heartbeat(late[0]._trial_id)
    with pytest.warns(CheckpointWarning, match="replay_buffer.pkl"):
        status = work(spec)  # the same sweep again
    assert status.done
    study = optuna.load_study(study_name=name, storage=storage)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == 2
    for t in done:
        assert t.user_attrs["resume"] is True
        reason = "interrupted" if how == "SIGTERM" else "its worker stopped beating"
        assert t.user_attrs["retry_reason"] == reason
        folder = Path(t.user_attrs["run_dir"])
        progress = pd.read_csv(folder / "progress.csv")
        assert progress["time/total_timesteps"].tolist() == list(range(100, 1600, 100))
        # resumed, not restarted: the rows written before the stop are still there, unchanged
        kept = before[folder][before[folder]["time/total_timesteps"] <= stopped_at[folder]]
        pd.testing.assert_frame_equal(progress.iloc[: len(kept)], kept)
        assert checkpoint_step(latest_checkpoint(folder / "checkpoints")) == 1500
        assert (folder / "model.zip").exists()

    # rejoined as the same population: every agent ends bit for bit as without the stop
    whole = tmp_path / "whole"
    run_sweep(_spec(exp, whole, 4, poll_s=0.5))
    for folder in folders:
        twin = whole / "runs" / folder.relative_to(log_dir)
        resumed, uninterrupted = (ContinuingSAC.load(f / "model.zip") for f in (folder, twin))
        expected = uninterrupted.policy.state_dict()
        for key, value in resumed.policy.state_dict().items():
            assert th.equal(value, expected[key]), (folder.name, key)
        columns = ["continuing/avg_reward", "train/critic_loss", "train/actor_loss"]
        rows = [pd.read_csv(f / "progress.csv")[columns] for f in (folder, twin)]
        pd.testing.assert_frame_equal(*rows)


def test_a_population_resumed_by_a_smaller_worker_goes_on_as_smaller_populations(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """A population of 3 stopped mid-run, resumed by a worker of ``--agents-per-process 2``:
    two of its agents go on as a population of 2 rebuilt from their checkpoints, the third on
    its own, each from where it stopped."""
    from sb3_continuing.experiments.population_points import _population_of

    exp = _experiment(tmp_path / "e.yml", SETTINGS[:1], seeds=3, steps=600)
    name = f"smaller-{uuid.uuid4().hex[:8]}"
    log_dir = tmp_path / "runs"
    storage = f"sqlite:///{tmp_path / 's.db'}"
    folders = [log_dir / "plain" / f"seed_{seed}" for seed in range(3)]
    _stop_worker(_sweep_command(exp, storage, name, log_dir, 3), folders, 200, "SIGTERM")
    (stopped,) = {checkpoint_step(latest_checkpoint(f / "checkpoints")) for f in folders}
    assert 200 <= stopped < 600  # type: ignore[operator]
    assert all(len(_population_of(f)["members"]) == 3 for f in folders)  # type: ignore[index]
    before = {f: pd.read_csv(f / "progress.csv") for f in folders}
    spec = _resume_spec(exp, storage, name, log_dir, 2)
    capsys.readouterr()
    assert work(spec).done
    assert f"population of 2 resumed from step {stopped}" in capsys.readouterr().err
    study = optuna.load_study(study_name=name, storage=storage)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert sorted(t.user_attrs["run_dir"] for t in done) == [str(f) for f in folders]
    assert all(t.user_attrs["resume"] is True for t in done)
    together = []
    for folder in folders:
        progress = pd.read_csv(folder / "progress.csv")
        assert progress["time/total_timesteps"].tolist() == list(range(100, 700, 100))
        kept = before[folder][before[folder]["time/total_timesteps"] <= stopped]
        pd.testing.assert_frame_equal(progress.iloc[: len(kept)], kept)  # resumed, not restarted
        assert checkpoint_step(latest_checkpoint(folder / "checkpoints")) == 600
        record = _population_of(folder)  # None: its last checkpoint is a single run's
        if record is not None:
            together.append(folder)
            assert len(record["members"]) == 2
            assert str(folder) in record["members"]
    assert len(together) == 2  # the population of 2; the third went on alone


def test_agents_per_process_is_checked_in_one_line(capsys: pytest.CaptureFixture) -> None:
    from sb3_continuing.cli.sweep import main

    conf = str(ROOT / "zoo_configs/experiments/penalties.yml")
    assert main(["-conf", conf, "--budget", "smoke", "--agents-per-process", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "python -m sb3_continuing.sweep: error: --agents-per-process must be >= 1, got 0"
    ]


def test_held_points_that_do_not_fit_the_population_go_back_to_the_queue(tmp_path: Path) -> None:
    from sb3_continuing.experiments.population_sweep import next_population
    from sb3_continuing.experiments.sweep import ask_grid_point as _ask
    from sb3_continuing.experiments.sweep import create_sweep_study, open_study

    exp_file = _experiment(tmp_path / "e.yml", [SETTINGS[0], SETTINGS[2]], seeds=2, steps=200)
    spec = _spec(exp_file, tmp_path, 2)
    exp = load_sweep_experiment(spec)
    create_sweep_study(spec, exp)
    study = open_study(spec, exp)
    pool = [_ask(spec, exp, study) for _ in range(4)]  # a worker that holds every point
    assert all(p is not None for p in pool)
    first = pool[0].setting  # type: ignore[union-attr]
    group = next_population(study, pool, 2)  # type: ignore[arg-type]
    assert [p.setting for p in group] == [first, first]
    assert pool == []
    states = {(t.params["setting"], t.params["seed"]): t.state for t in study.trials}
    running, waiting = optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING
    other = "resets" if first == "plain" else "plain"
    assert states == {
        (first, 0): running,
        (first, 1): running,
        (other, 0): waiting,  # unstarted, for any worker; no failed trial left behind
        (other, 1): waiting,
    }
    again = [_ask(spec, exp, study) for _ in range(2)]  # asked again: the same two trials
    assert sorted((p.setting, p.seed) for p in again) == [(other, 0), (other, 1)]  # type: ignore[union-attr]
    assert len(study.trials) == 4
    for p in [*group, *again]:
        p.stop_beating()  # type: ignore[union-attr]


def test_a_trial_that_drew_a_point_given_back_is_skipped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The race that two workers once ran into: one worker's ask draws a point (the grid
    sampler counts a waiting point as unvisited) while the other gives that point back. The
    new trial is the duplicate (skipped); the given-back one still trains the point."""
    from sb3_continuing.experiments.population_sweep import next_population
    from sb3_continuing.experiments.sweep import ask_grid_point as _ask
    from sb3_continuing.experiments.sweep import create_sweep_study, open_study

    exp_file = _experiment(tmp_path / "e.yml", [SETTINGS[0], SETTINGS[2]], seeds=2, steps=200)
    spec = _spec(exp_file, tmp_path, 2)
    exp = load_sweep_experiment(spec)
    create_sweep_study(spec, exp)
    study = open_study(spec, exp)
    pool = [_ask(spec, exp, study) for _ in range(4)]
    group = next_population(study, pool, 2)  # type: ignore[arg-type]
    waiting = [t.number for t in study.trials if t.state == optuna.trial.TrialState.WAITING]
    given_back = study.trials[waiting[0]]
    racer_id = study._storage.create_new_trial(  # the other worker's trial, on that point
        study._study_id,
        template_trial=optuna.trial.create_trial(
            state=optuna.trial.TrialState.RUNNING,
            params=given_back.params,
            distributions=given_back.distributions,
        ),
    )
    with monkeypatch.context() as m:
        m.setattr(study, "ask", lambda: optuna.Trial(study, racer_id))
        assert _ask(spec, exp, study) is None
    racer = study._storage.get_trial(racer_id)
    assert racer.state == optuna.trial.TrialState.PRUNED
    assert racer.user_attrs["skipped"] == f"grid point taken by trial {given_back.number}"
    again = [_ask(spec, exp, study) for _ in range(2)]  # the given-back trials themselves
    assert sorted(p.trial.number for p in again) == waiting  # type: ignore[union-attr]
    for p in [*group, *again]:
        p.stop_beating()  # type: ignore[union-attr]


# two worker processes (~20 s); the deterministic test above checks the giving back
def test_two_workers_finish_two_kinds_of_point_in_populations_of_one_kind(
    tmp_path: Path,
) -> None:
    from sb3_continuing.runs.checkpoint import verify_checkpoint

    exp = _experiment(tmp_path / "e.yml", [SETTINGS[0], SETTINGS[2]], seeds=2, steps=600)
    spec = _spec(exp, tmp_path, 2, poll_s=0.5)
    assert run_sweep(spec, n_jobs=2).done
    study = optuna.load_study(study_name=spec.study_name, storage=spec.storage)
    # no failed trial and no second trial of a point from giving points back (a duplicate
    # that two workers' asks raced to is told pruned and `skipped`, as without populations)
    trials = [t for t in study.trials if "skipped" not in t.user_attrs]
    assert len(trials) == 4
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
    for t in trials:
        folder = Path(t.user_attrs["run_dir"])
        manifest = verify_checkpoint(latest_checkpoint(folder / "checkpoints"))
        record = manifest["extra"].get("population")  # none: the point ran alone (a race)
        if record is not None:
            assert {Path(m).parent.name for m in record["members"]} == {t.params["setting"]}


def test_a_pruned_agent_leaves_its_population_and_its_trial_is_pruned(tmp_path: Path) -> None:
    """A point whose report says stop (a tuning trial's pruner) at its window of step 200:
    its trial is PRUNED with the run of a pruned single run (rows to 200, checkpoint,
    model.zip); the others go on to the end in the smaller population."""
    from sb3_continuing.experiments.population_sweep import PointSource, work_population
    from sb3_continuing.experiments.sweep import create_sweep_study, open_study, sweep_points

    exp_file = _experiment(tmp_path / "e.yml", SETTINGS[:1], seeds=3, steps=400)
    spec = _spec(exp_file, tmp_path, 3)
    exp = load_sweep_experiment(spec)
    create_sweep_study(spec, exp)
    study = open_study(spec, exp)
    grid = sweep_points(spec, exp)
    reports: list[tuple[int, int]] = []

    def ask(s: optuna.Study) -> Any:
        point = grid.ask(s)
        if point is not None:
            seed = point.seed

            def report(step: int, value: float) -> bool:
                reports.append((seed, step))
                return not (seed == 1 and step >= 200)

            point.report = report
        return point

    status = work_population(
        spec, study=study, points=PointSource(ask, grid.status, grid.objective)
    )
    assert status.complete == {("plain", 0), ("plain", 2)}  # a sweep's grid: pruned is not done
    trials = {t.params["seed"]: t for t in study.trials}
    assert trials[1].state == optuna.trial.TrialState.PRUNED
    assert trials[1].user_attrs["num_timesteps"] == 200
    assert trials[0].state == trials[2].state == optuna.trial.TrialState.COMPLETE
    # every window of every agent reported once, the pruned one's up to its stop
    assert sorted(reports) == sorted(
        [(0, s) for s in (100, 200, 300, 400)]
        + [(1, 100), (1, 200)]
        + [(2, s) for s in (100, 200, 300, 400)]
    )
    for seed, last in ((0, 400), (1, 200), (2, 400)):
        folder = Path(trials[seed].user_attrs["run_dir"])
        progress = pd.read_csv(folder / "progress.csv")
        assert progress["time/total_timesteps"].tolist() == list(range(100, last + 1, 100))
        assert checkpoint_step(latest_checkpoint(folder / "checkpoints")) == last
        assert (folder / "model.zip").exists()
        assert ContinuingSAC.load(folder / "model.zip").num_timesteps == last
