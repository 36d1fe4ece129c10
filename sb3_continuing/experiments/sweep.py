"""Run every (setting, seed) of an experiment as trials of one Optuna study, on many workers.

.. code-block:: bash

    python -m sb3_continuing.sweep \\
        -conf zoo_configs/experiments/r_bar_variance_ReacherNoReset.yml --budget short --n-jobs 2

The study's :class:`optuna.samplers.GridSampler` runs over the pairs ``(setting, seed)`` of the
experiment file (:func:`sb3_continuing.runs.experiment.load_experiment`); each trial trains one
run with :func:`sb3_continuing.runs.driver.run_experiment` into ``{log_dir}/{setting}/seed_{seed}``
(the same folder layout as the training command: ``config.yml``, ``progress.csv``, TensorBoard
files, ``model.zip``) and its value is the run's online average reward. Plot the folders with
``python -m sb3_continuing.plot {log_dir}/*/seed_* --out figures``.

Storage
-------
- default: a local SQLite file ``{log_dir}/sweep.db`` (``--storage sqlite:///path.db``);
- ``--storage journal:PATH`` (or a path ending in ``.log``): Optuna's JournalStorage file (no
  heartbeat there, so a dead worker's trial is not retried);
- ``--storage postgresql://user@host:5432/db``: one server shared by many machines; libpq takes
  the password from ``PGPASSWORD``, ``~/.pgpass`` (or ``PGPASSFILE``) or a ``PGSERVICE`` entry,
  so it never shows in ``ps``. ``postgresql://user:password@host/db`` works too.

``--n-jobs K`` starts K worker *processes* on this machine (not threads: one torch thread each).

``--agents-per-process K`` trains up to K points that share task and network shape as one
:class:`~sb3_continuing.ContinuingSACPopulation` in each worker (settings may differ in the
per-agent keywords: λ, α̃, α_R̄, learning rates, target entropy); every point is still one
trial with its own run folder, value and checkpoints
(:mod:`sb3_continuing.experiments.population_sweep`).

``--settings PATTERN [PATTERN ...]`` runs only the settings whose names match one of the
shell-style patterns (``fnmatch``), e.g. ``--settings 'reacher_*'``; the default study name
then ends in ``-only-{patterns}`` so it does not clash with the full grid's study.

Interruptions and failures
--------------------------
Every run writes checkpoints (``--checkpoint-interval-steps``, default 10000, and on SIGINT /
SIGTERM). Ctrl-C stops the sweep as it stops ``train``: each worker finishes its step, writes a
checkpoint and stops; the command prints what is left and exits with status 130 (no
traceback). The *same command* run again finishes what is unfinished: an interrupted run
resumes from its checkpoint; a point whose run raised is retried from the start, up to
``--max-retries`` (default 1) times per run of the command, and what is still left is printed
at the end (``left: setting=... seed=... failed: <error>``) and retried by the next run.
Every finished trial prints a line (setting, seed, ``avg_reward``, time, host, how many are
left), with a progress bar on a terminal. A trial's value is the run's online average reward;
``--objective avg_task_reward`` makes it the task's, before the agent's reward penalties. The
lifecycle is :mod:`sb3_continuing.experiments.trials`.

Many machines
-------------
Start one PostgreSQL server that every machine can reach, then run the *same* command on each
machine (each with as many ``--n-jobs`` as it has cores to spare)::

    # once, on the server (Debian): see .ci/postgres.sh for a loopback set-up
    sudo -u postgres psql -c "CREATE USER sb3c WITH PASSWORD 'sb3c'"
    sudo -u postgres psql -c "CREATE DATABASE sb3c OWNER sb3c"
    # on every machine: the password in ~/.pgpass (host:port:db:user:password), not the command
    echo 'db-host:5432:sb3c:sb3c:sb3c' >> ~/.pgpass && chmod 600 ~/.pgpass
    python -m sb3_continuing.sweep -conf zoo_configs/experiments/combined_final.yml \\
        --budget paper --storage postgresql://sb3c@db-host:5432/sb3c --n-jobs 4
    # anywhere: watch the study (the sweep prints this command)
    optuna-dashboard postgresql+psycopg2://sb3c@db-host:5432/sb3c

Workers take grid points in trial-number order, so every point is run once however many
workers start at once. Each running trial beats a heartbeat (``--heartbeat-interval``); a
worker that dies (power loss, SIGKILL) stops beating, and after ``--grace-period`` seconds the
next worker that looks marks the trial failed and queues it again
(:class:`sb3_continuing.experiments.trials.RetryStale`, counted against ``--max-retries``); the
retry resumes that point from its newest checkpoint in the same run folder. A worker whose host lost
the network pauses its run (it cannot confirm that the trial is still its own: a lease,
:class:`sb3_continuing.experiments.trials.TrialLease`); when the network returns it goes on, or, if
another worker took the trial over meanwhile, stops it without writing to the run folder. A
worker leaves when every point is complete; the study is complete when the last one does. Run
folders are written by the machine that ran the trial: give every machine the same network
``--log-dir``, or collect the folders afterwards (each trial's ``run_dir`` and ``hostname`` are
stored as trial user attributes).
"""

from __future__ import annotations

import contextlib
import fnmatch
import multiprocessing
import os
import socket
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_continuing.common.step_metrics import DEFAULT_OBJECTIVE
from sb3_continuing.experiments.population_sweep import (
    Point,
    PointSource,
    ask_point,
    work_population,
)
from sb3_continuing.experiments.storage import (
    DEFAULT_GRACE_S,
    DEFAULT_HEARTBEAT_S,
    DEFAULT_MAX_RETRIES,
    make_storage,
)
from sb3_continuing.experiments.storage import dashboard_command as dashboard_command
from sb3_continuing.experiments.storage import is_journal as is_journal
from sb3_continuing.experiments.storage import mask_password as mask_password
from sb3_continuing.experiments.storage import normalize_url as normalize_url
from sb3_continuing.experiments.storage import without_password as without_password
from sb3_continuing.experiments.trials import (
    Reporter,
    StorageWait,
    revive,
    run_trial,
    storage_errors,
    train_in_folder,
)
from sb3_continuing.runs.config import RunConfig
from sb3_continuing.runs.experiment import Experiment, load_experiment

#: Steps between the checkpoints of a trial's run (as the training command).
DEFAULT_CHECKPOINT_INTERVAL = 10_000
#: The default objective's name in the study (``optuna-dashboard`` shows it instead of
#: "Objective 0"); ``--objective`` picks another of ONLINE_OBJECTIVES.
METRIC_NAME = DEFAULT_OBJECTIVE


def label_objective(study: optuna.Study, name: str = METRIC_NAME) -> None:
    """Name the study's objective ``name`` (once; Optuna calls it experimental).

    :raises ValueError: when the study already maximizes another objective (its trials' values
        would mix the two).
    """
    if study.metric_names is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study.set_metric_names([name])
    elif study.metric_names != [name]:
        (kept,) = study.metric_names
        raise ValueError(
            f"study {study.study_name!r} maximizes {kept}, not {name}: run it with "
            f"--objective {kept}, or give this objective another --study-name"
        )


# ------------------------------------------------------------------------------ the grid
@dataclass(frozen=True)
class SweepSpec:
    """What a worker process needs to rebuild the sweep (plain, picklable values)."""

    experiment: str
    budget: str
    storage: str
    study_name: str
    log_dir: str
    heartbeat_interval: int | None = DEFAULT_HEARTBEAT_S
    grace_period: int | None = DEFAULT_GRACE_S
    max_retries: int = DEFAULT_MAX_RETRIES
    poll_s: float = 1.0
    settings: tuple[str, ...] = ()
    checkpoint_interval_steps: int = DEFAULT_CHECKPOINT_INTERVAL
    preset: str | None = None  # replaces the experiment file's preset
    #: points trained together as one population
    # (:mod:`sb3_continuing.experiments.population_sweep`).
    agents_per_process: int = 1
    #: what a trial's value is (:data:`~sb3_continuing.common.step_metrics.ONLINE_OBJECTIVES`)
    objective: str = METRIC_NAME


def select_settings(exp: Experiment, patterns: Sequence[str]) -> Experiment:
    """Keep only the settings whose names match one of ``patterns`` (all if empty).

    :param exp: the experiment.
    :param patterns: shell-style patterns of setting names (``fnmatch``).
    :raises ValueError: for a pattern that matches no setting (naming the accepted names).
    """
    if not patterns:
        return exp
    names = [s.name for s in exp.settings]
    for pattern in patterns:
        if not fnmatch.filter(names, pattern):
            raise ValueError(
                f"--settings {pattern!r} matches no setting of {exp.path}; "
                f"accepted: {', '.join(names)}"
            )
    exp.settings = [
        s for s in exp.settings if any(fnmatch.fnmatchcase(s.name, p) for p in patterns)
    ]
    return exp


def load_sweep_experiment(spec: SweepSpec) -> Experiment:
    """The experiment of a sweep at its budget, with only its selected settings."""
    exp = load_experiment(spec.experiment, spec.budget, spec.preset)
    return select_settings(exp, spec.settings)


def search_space(exp: Experiment) -> dict[str, list[Any]]:
    """The grid sampler's space: every setting name and every seed."""
    return {"setting": [s.name for s in exp.settings], "seed": list(exp.seeds)}


def run_dir_of(log_dir: str | Path, setting: str, seed: int) -> Path:
    """``{log_dir}/{setting}/seed_{seed}``."""
    return Path(log_dir) / setting / f"seed_{seed}"


class _GridSampler(optuna.samplers.GridSampler):
    """Optuna's grid sampler without its ``study.stop()`` after the last point: trials are
    told outside ``study.optimize`` here (:func:`sb3_continuing.experiments.trials.run_trial`), and
    the workers stop on the grid's status."""

    def after_trial(self, *args: Any, **kwargs: Any) -> None:
        pass


def _sampler(exp: Experiment) -> optuna.samplers.GridSampler:
    return _GridSampler(search_space(exp), seed=0)


def create_sweep_study(spec: SweepSpec, exp: Experiment) -> optuna.Study:
    """Create (or load, if the grid matches) the study of a sweep."""
    storage = make_storage(
        spec.storage, spec.heartbeat_interval, spec.grace_period, spec.max_retries
    )
    study = optuna.create_study(
        storage=storage,
        study_name=spec.study_name,
        sampler=_sampler(exp),
        direction="maximize",
        load_if_exists=True,
    )
    label_objective(study, spec.objective)
    grid = [list(p) for p in exp.grid()]
    existing = study.user_attrs.get("grid")
    if existing is None:
        study.set_user_attr("grid", grid)
        study.set_user_attr("experiment", exp.path)
        study.set_user_attr("budget", exp.budget)
        study.set_user_attr("n_timesteps", exp.n_timesteps)
    elif existing != grid:
        raise ValueError(
            f"study {spec.study_name!r} already exists with another grid; "
            "use --study-name to start a new one"
        )
    return study


PointKey = tuple[str, int]


def point_of(trial: FrozenTrial) -> PointKey | None:
    """A trial's grid point ``(setting, seed)`` (None before it was given one)."""
    if "setting" not in trial.params or "seed" not in trial.params:
        return None
    return str(trial.params["setting"]), int(trial.params["seed"])


def holder_of(study: optuna.Study, trial: optuna.Trial, key: PointKey) -> FrozenTrial | None:
    """The trial that already holds grid point ``key``, for which ``trial`` is a duplicate:
    one that completed, or one numbered first that runs or is queued (``WAITING``: a retry, or
    a point a population worker gave back; the next ask takes it). None if ``trial`` is the
    point's to train: of the live trials of a point the lowest-numbered one trains it, so two
    never both give way.

    The queued case closes a race: the grid sampler counts a waiting trial's point as
    unvisited, so a trial asked while another worker gives that point back can draw it too.
    A trial is matched by its parameters or, before it has suggested them, by the grid
    sampler's ``grid_id`` (set when it was asked).
    """
    grid_id = study._storage.get_trial_system_attrs(trial._trial_id).get("grid_id")
    for other in study.get_trials(deepcopy=False):
        same = point_of(other) == key or (
            grid_id is not None and other.system_attrs.get("grid_id") == grid_id
        )
        if other.number == trial.number or not same or "skipped" in other.user_attrs:
            continue
        if other.state == TrialState.COMPLETE or (
            other.state in (TrialState.RUNNING, TrialState.WAITING) and other.number < trial.number
        ):
            return other
    return None


@dataclass
class GridStatus:
    """Where a sweep stands.

    :param n_points: grid points.
    :param complete: the points that completed.
    :param n_trials: trials in the study (attempts, retries and skipped duplicates).
    :param waiting: trials queued (retries and resumes).
    :param running: trials running (here or on other machines, or dead and not yet noticed).
    :param failed: failed attempts (errors and dead workers; interruptions not counted).
    :param unstarted: points never handed out.
    :param left: points with no trial pending that did not complete, with the last reason.
    :param interrupted: queued resumes of interrupted trials.
    """

    n_points: int
    complete: set[PointKey]
    n_trials: int
    waiting: int
    running: int
    failed: int
    unstarted: int = 0
    left: dict[PointKey, str] = field(default_factory=dict)
    interrupted: int = 0
    #: set by :func:`run_sweep` when Ctrl-C / SIGTERM stopped it.
    stopped: bool = False

    @property
    def done(self) -> bool:
        return len(self.complete) >= self.n_points


def grid_status(study: optuna.Study, n_points: int) -> GridStatus:
    """Count the study's trials by state and grid point."""
    trials = study.get_trials(deepcopy=False)
    complete: set[PointKey] = set()
    busy: set[PointKey] = set()
    last: dict[PointKey, FrozenTrial] = {}
    started: set[int] = set()
    for t in trials:
        if isinstance(t.system_attrs.get("grid_id"), int):
            started.add(t.system_attrs["grid_id"])
        key = point_of(t)
        if key is None or "skipped" in t.user_attrs:
            continue
        if t.state == TrialState.COMPLETE:
            complete.add(key)
        elif t.state in (TrialState.WAITING, TrialState.RUNNING):
            busy.add(key)
        if key not in last or t.number > last[key].number:
            last[key] = t
    left = {
        key: t.user_attrs.get("error", "its worker stopped beating")
        for key, t in last.items()
        if key not in complete and key not in busy and t.state == TrialState.FAIL
    }
    return GridStatus(
        n_points=n_points,
        complete=complete,
        n_trials=len(trials),
        waiting=sum(t.state == TrialState.WAITING for t in trials),
        running=sum(t.state == TrialState.RUNNING for t in trials),
        failed=sum(
            t.state == TrialState.FAIL and not {"interrupted", "contact"} & set(t.user_attrs)
            for t in trials
        ),
        unstarted=len(set(range(n_points)) - started),
        left=left,
        interrupted=sum(
            t.state == TrialState.WAITING and t.user_attrs.get("retry_reason") == "interrupted"
            for t in trials
        ),
    )


def run_point(spec: SweepSpec, exp: Experiment, trial: optuna.Trial, callbacks: list[Any]) -> float:
    """Train the grid point that ``trial`` holds into its run folder; its online average reward.

    A retry of an interrupted or dead worker's trial continues the run from the folder's newest
    checkpoint (same config); any other trial starts the folder afresh. A trial whose point
    another trial holds (:func:`holder_of`) is skipped (pruned, ``skipped``).

    :param spec: the sweep.
    :param exp: its experiment.
    :param trial: the trial (its ``setting`` and ``seed`` are suggested here).
    :param callbacks: callbacks for the run (the trial's lease).
    :raises TrialInterrupted: when SIGINT / SIGTERM stopped the run after a checkpoint.
    """
    setting = str(trial.suggest_categorical("setting", [s.name for s in exp.settings]))
    seed = int(trial.suggest_categorical("seed", list(exp.seeds)))
    other = holder_of(trial.study, trial, (setting, seed))
    if other is not None:
        trial.set_user_attr("skipped", f"grid point taken by trial {other.number}")
        raise optuna.TrialPruned("duplicate grid point")
    folder = run_dir_of(spec.log_dir, setting, seed)
    config = exp.run_config(setting, seed)
    result = train_in_folder(trial, spec, config, folder, callbacks=callbacks)
    return result.objective(spec.objective)


def describe_point(trial: FrozenTrial) -> str:
    """``setting=NAME seed=K`` of a sweep trial."""
    key = point_of(trial)
    return f"setting={key[0]} seed={key[1]}" if key else "(no point yet)"


def reporter(exp: Experiment, max_retries: int, metric: str = METRIC_NAME) -> Reporter:
    """The progress lines and bar of a sweep (finished = points complete)."""
    n_points = len(exp.grid())

    def finished(trials: list[FrozenTrial]) -> int:
        return len({point_of(t) for t in trials if t.state == TrialState.COMPLETE} - {None})

    return Reporter(n_points, describe_point, finished, max_retries, metric)


def ask_grid_point(spec: Any, exp: Experiment, study: optuna.Study) -> Point | None:
    """Ask the study for the next grid point of a sweep, held for a population
    (:func:`~sb3_continuing.experiments.population_points.ask_point`); None when it is one that
    another trial holds (that trial is told pruned with ``skipped``, as :func:`run_point` does)."""

    def point(trial: optuna.Trial) -> tuple[str, int, Path, RunConfig] | None:
        setting = str(trial.suggest_categorical("setting", [s.name for s in exp.settings]))
        seed = int(trial.suggest_categorical("seed", list(exp.seeds)))
        other = holder_of(study, trial, (setting, seed))
        if other is not None:
            trial.set_user_attr("skipped", f"grid point taken by trial {other.number}")
            return None
        return setting, seed, run_dir_of(spec.log_dir, setting, seed), exp.run_config(setting, seed)

    return ask_point(spec, study, point)


def sweep_points(spec: Any, exp: Experiment) -> PointSource:
    """A sweep's grid points (setting x seed) for a worker of populations, as :func:`work` runs
    them."""
    n_points = len(exp.grid())
    return PointSource(
        lambda study: ask_grid_point(spec, exp, study),
        lambda study: grid_status(study, n_points),
        lambda trial, callbacks: run_point(spec, exp, trial, callbacks),
    )


def open_study(spec: SweepSpec, exp: Experiment) -> optuna.Study:
    """Load the sweep's study with this worker's storage (heartbeat, retries of dead workers)."""
    storage = make_storage(
        spec.storage, spec.heartbeat_interval, spec.grace_period, spec.max_retries
    )
    return optuna.load_study(study_name=spec.study_name, storage=storage, sampler=_sampler(exp))


def work(spec: SweepSpec, progress: Reporter | None = None) -> GridStatus:
    """One worker: run trials until every grid point is complete (or nothing is left to do).

    It stops after a trial that SIGINT / SIGTERM interrupted (the trial is queued to resume).

    :param spec: the sweep.
    :param progress: print a line per finished trial (the single-process sweep does).
    :return: the final status as this worker saw it.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    exp = load_sweep_experiment(spec)
    study = open_study(spec, exp)
    if spec.agents_per_process > 1:
        return work_population(spec, progress, study=study, points=sweep_points(spec, exp))
    n_points = len(exp.grid())

    def objective(trial: optuna.Trial, callbacks: list[Any]) -> float:
        return run_point(spec, exp, trial, callbacks)

    wait = StorageWait(f"worker {os.getpid()} on {socket.gethostname()}")
    while True:
        try:
            status = _step(spec, study, objective, n_points, progress)
            wait.ok()
        except storage_errors() as exc:  # the network is down: wait for it, lose nothing
            wait.failed(exc)
            time.sleep(spec.poll_s)
            continue
        if status is not None:
            return status


def _step(
    spec: SweepSpec,
    study: optuna.Study,
    objective: Any,
    n_points: int,
    progress: Reporter | None,
) -> GridStatus | None:
    """One look at the study and at most one trial; the final status once there is no more to
    do (or a trial was interrupted), else None."""
    optuna.storages.fail_stale_trials(study)  # dead workers' trials -> FAIL -> queued again
    status = grid_status(study, n_points)
    if progress is not None:
        progress.poll(study.get_trials(deepcopy=False))
    if status.done:
        return status
    if status.waiting or status.unstarted:
        outcome = run_trial(
            study,
            objective,
            heartbeat_interval=spec.heartbeat_interval,
            max_retries=spec.max_retries,
        )
        if outcome.state == "lost":
            print(outcome.message, file=sys.stderr, flush=True)
        if outcome.state == "interrupted":
            if progress is not None:
                progress.poll(study.get_trials(deepcopy=False))
            return grid_status(study, n_points)
    elif status.running:
        time.sleep(spec.poll_s)  # others are running the rest, or died: wait and look again
    else:
        return status  # what is left failed more often than --max-retries
    return None


def _work_in_process(spec: SweepSpec) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    with contextlib.suppress(KeyboardInterrupt):  # a second Ctrl-C: resumed from a checkpoint
        work(spec)


def run_sweep(spec: SweepSpec, n_jobs: int = 1, progress: bool = False) -> GridStatus:
    """Create the study, queue again what earlier runs left, run ``n_jobs`` worker processes
    (in this process if 1).

    :param spec: the sweep.
    :param n_jobs: worker processes on this machine.
    :param progress: print a line per finished trial and a progress bar (on a terminal).
    :return: the study's status after the workers end.
    """
    if n_jobs <= 0:
        raise ValueError(f"--n-jobs must be positive, got {n_jobs}")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    exp = load_sweep_experiment(spec)
    study = create_sweep_study(spec, exp)
    n_points = len(exp.grid())
    revive(study, point_of, grid_status(study, n_points).complete)
    report = reporter(exp, spec.max_retries, spec.objective) if progress else None
    if report is not None:
        report.start(study.get_trials(deepcopy=False))
    stopped = False
    try:
        if n_jobs == 1:
            work(spec, report)
        else:
            _run_processes(spec, n_jobs, study, report)
    except KeyboardInterrupt:  # outside a run (between trials): nothing to checkpoint
        stopped = True
    finally:
        if report is not None:
            report.poll(study.get_trials(deepcopy=False))
            report.close()
    status = grid_status(study, n_points)
    status.stopped = stopped or (status.interrupted > 0 and not status.done)
    return status


def _run_processes(
    spec: SweepSpec, n_jobs: int, study: optuna.Study, report: Reporter | None
) -> None:
    """Start ``n_jobs`` workers and wait for them (Ctrl-C reaches them too: each checkpoints
    its run and stops; this process waits for that)."""
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_work_in_process, args=(spec,)) for _ in range(n_jobs)]
    for p in procs:
        p.start()
    while any(p.is_alive() for p in procs):
        try:
            time.sleep(spec.poll_s)
            if report is not None:
                with contextlib.suppress(*storage_errors()):  # the workers say it
                    report.poll(study.get_trials(deepcopy=False))
        except KeyboardInterrupt:
            continue  # the workers got it as well: wait until they have checkpointed
    for p in procs:
        p.join()
