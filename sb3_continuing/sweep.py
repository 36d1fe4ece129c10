"""Run every (setting, seed) of an experiment as trials of one Optuna study, on many workers.

.. code-block:: bash

    python -m sb3_continuing.sweep \\
        -conf zoo_configs/experiments/r_bar_variance_ReacherNoReset.yml --budget short --n-jobs 2

The study's :class:`optuna.samplers.GridSampler` runs over the pairs ``(setting, seed)`` of the
experiment file (:func:`sb3_continuing.config.load_experiment`); each trial trains one run with
:func:`sb3_continuing.train.run_experiment` into ``{log_dir}/{setting}/seed_{seed}`` (the same
folder layout as the training command: ``config.yml``, ``progress.csv``, TensorBoard files,
``model.zip``) and its value is the run's online average reward. Plot the folders with
``python -m sb3_continuing.plot {log_dir}/*/seed_* --out figures``.

Storage
-------
- default: a local SQLite file ``{log_dir}/sweep.db`` (``--storage sqlite:///path.db``);
- ``--storage journal:PATH`` (or a path ending in ``.log``): Optuna's JournalStorage file (no
  heartbeat there, so a dead worker's trial is not retried);
- ``--storage postgresql://user:password@host:5432/db``: one server shared by many machines.

``--n-jobs K`` starts K worker *processes* on this machine (not threads: one torch thread each).

``--settings PATTERN [PATTERN ...]`` runs only the settings whose names match one of the
shell-style patterns (``fnmatch``), e.g. ``--settings 'reacher_*'``; the default study name
then ends in ``-only-{patterns}`` so it does not clash with the full grid's study.

Many machines
-------------
Start one PostgreSQL server that every machine can reach, then run the *same* command on each
machine (each with as many ``--n-jobs`` as it has cores to spare)::

    # once, on the server (Debian): see .ci/postgres.sh for a loopback set-up
    sudo -u postgres psql -c "CREATE USER sb3c WITH PASSWORD 'sb3c'"
    sudo -u postgres psql -c "CREATE DATABASE sb3c OWNER sb3c"
    # on every machine, with the repository installed and a shared (or per-machine) --log-dir
    python -m sb3_continuing.sweep -conf zoo_configs/experiments/combined_final.yml \\
        --budget paper --storage postgresql://sb3c:sb3c@db-host:5432/sb3c --n-jobs 4
    # anywhere: watch the study
    optuna-dashboard postgresql://sb3c:sb3c@db-host:5432/sb3c

Workers take grid points in trial-number order, so every point is run once however many
workers start at once. Each running trial beats a heartbeat (``--heartbeat-interval``); a
worker that dies (power loss, SIGKILL) stops beating, and after ``--grace-period`` seconds the
next worker that looks marks the trial failed and a retry callback
(:class:`optuna.storages.RetryHeartbeatStaleTrialCallback`, the successor of
``RetryFailedTrialCallback``) queues it again, up to ``--max-retry`` times; the retry reruns
that point from the start in the same run folder. A worker leaves when every point is
complete; the study is complete when the last one does. Run folders are written by the machine
that ran the trial: give every machine the same network ``--log-dir``, or collect the folders
afterwards (each trial's ``run_dir`` and ``hostname`` are stored as trial user attributes).
"""

from __future__ import annotations

import fnmatch
import multiprocessing
import os
import re
import shutil
import socket
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import BaseStorage, RDBStorage

from sb3_continuing.cli import ArgumentParser, run_main, wants_verbose
from sb3_continuing.config import BUDGETS, Experiment, load_experiment

PROG = "python -m sb3_continuing.sweep"
DEFAULT_HEARTBEAT_S = 10
DEFAULT_GRACE_S = 60
DEFAULT_MAX_RETRY = 3


# --------------------------------------------------------------------------------- storage
def mask_password(url: str) -> str:
    """``scheme://user:***@host/db``: a storage URL safe to print."""
    return re.sub(r"(://[^:/@]+:)[^@]*@", r"\1***@", url)


def is_journal(url: str) -> bool:
    """Whether ``url`` names an Optuna journal file (``journal:PATH`` or ``*.log``)."""
    return url.startswith("journal:") or url.endswith((".log", ".journal"))


def normalize_url(url: str) -> str:
    """``postgresql://`` with the installed driver: SQLAlchemy 2.1 means psycopg 3 by it, this
    project installs psycopg2 (``postgresql+psycopg2://``)."""
    if url.startswith(("postgresql://", "postgres://")):
        import importlib.util

        if importlib.util.find_spec("psycopg") is None and importlib.util.find_spec("psycopg2"):
            return "postgresql+psycopg2://" + url.split("://", 1)[1]
    return url


def make_storage(
    url: str,
    heartbeat_interval: int | None = DEFAULT_HEARTBEAT_S,
    grace_period: int | None = DEFAULT_GRACE_S,
    max_retry: int = DEFAULT_MAX_RETRY,
) -> BaseStorage:
    """An Optuna storage for ``url``, with heartbeat and retry of dead workers' trials.

    :param url: ``sqlite:///file.db``, ``postgresql://...``, ``journal:PATH`` or ``PATH.log``.
    :param heartbeat_interval: seconds between heartbeats of a running trial (None: off).
    :param grace_period: seconds without heartbeat after which a trial counts as dead.
    :param max_retry: retries of one grid point after its worker died.
    :raises ValueError: for a storage that cannot be reached (one line, password masked).
    """
    if is_journal(url):
        from optuna.storages.journal import JournalFileBackend, JournalStorage

        path = Path(url.removeprefix("journal:"))
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(JournalFileBackend(str(path)))
    if not re.match(r"^[a-z0-9+]+://", url):
        raise ValueError(
            f"storage {url!r} is not a URL; use sqlite:///FILE.db, postgresql://USER:PW@HOST/DB, "
            "journal:FILE or FILE.log"
        )
    url = normalize_url(url)
    engine_kwargs: dict[str, Any] = {}
    if url.startswith("sqlite:///"):
        path = Path(url.removeprefix("sqlite:///"))
        path.parent.mkdir(parents=True, exist_ok=True)
        engine_kwargs = {"connect_args": {"timeout": 60}}
    elif url.startswith("postgresql"):
        engine_kwargs = {"pool_pre_ping": True, "connect_args": {"connect_timeout": 10}}
    # Optuna marks the heartbeat and its retry callback experimental: the warning is noise on
    # every command line (and would make a one-line error three lines).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        callback = None
        if heartbeat_interval is not None:
            callback = optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=max_retry)
        try:
            return RDBStorage(
                url,
                engine_kwargs=engine_kwargs,
                heartbeat_interval=heartbeat_interval,
                grace_period=grace_period,
                heartbeat_stale_trial_callback=callback,
            )
        except ImportError as exc:
            raise ValueError(f"storage {mask_password(url)}: missing driver ({exc})") from None
        except Exception as exc:  # sqlalchemy's errors are many lines long: keep the first
            first = next((ln for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
            raise ValueError(
                f"cannot reach storage {mask_password(url)}: {first.strip()}"
            ) from None


def dashboard_command(url: str) -> str:
    """The ``optuna-dashboard`` command that watches this storage."""
    return f"optuna-dashboard {mask_password(normalize_url(url).removeprefix('journal:'))}"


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
    max_retry: int = DEFAULT_MAX_RETRY
    poll_s: float = 1.0
    settings: tuple[str, ...] = ()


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
    return select_settings(load_experiment(spec.experiment, spec.budget), spec.settings)


def search_space(exp: Experiment) -> dict[str, list[Any]]:
    """The grid sampler's space: every setting name and every seed."""
    return {"setting": [s.name for s in exp.settings], "seed": list(exp.seeds)}


def run_dir_of(log_dir: str | Path, setting: str, seed: int) -> Path:
    """``{log_dir}/{setting}/seed_{seed}``."""
    return Path(log_dir) / setting / f"seed_{seed}"


def _sampler(exp: Experiment) -> optuna.samplers.GridSampler:
    return optuna.samplers.GridSampler(search_space(exp), seed=0)


def create_sweep_study(spec: SweepSpec, exp: Experiment) -> optuna.Study:
    """Create (or load, if the grid matches) the study of a sweep."""
    storage = make_storage(spec.storage, spec.heartbeat_interval, spec.grace_period, spec.max_retry)
    study = optuna.create_study(
        storage=storage,
        study_name=spec.study_name,
        sampler=_sampler(exp),
        direction="maximize",
        load_if_exists=True,
    )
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


@dataclass
class GridStatus:
    """Where a sweep stands: points complete, trials waiting / running, failures."""

    n_points: int
    complete: set[tuple[str, int]]
    n_trials: int
    waiting: int
    running: int
    failed: int

    @property
    def done(self) -> bool:
        return len(self.complete) >= self.n_points


def grid_status(study: optuna.Study, n_points: int) -> GridStatus:
    """Count the study's trials by state; ``complete`` holds the finished grid points."""
    trials = study.get_trials(deepcopy=False)
    states = optuna.trial.TrialState
    complete = {
        (str(t.params["setting"]), int(t.params["seed"]))
        for t in trials
        if t.state == states.COMPLETE and "setting" in t.params
    }
    return GridStatus(
        n_points=n_points,
        complete=complete,
        n_trials=len(trials),
        waiting=sum(t.state == states.WAITING for t in trials),
        running=sum(t.state == states.RUNNING for t in trials),
        failed=sum(t.state == states.FAIL for t in trials),
    )


def _objective(spec: SweepSpec, exp: Experiment) -> Any:
    from sb3_continuing.train import run_experiment

    names = [s.name for s in exp.settings]
    n_points = len(exp.grid())

    def objective(trial: optuna.Trial) -> float:
        setting = str(trial.suggest_categorical("setting", names))
        seed = int(trial.suggest_categorical("seed", list(exp.seeds)))
        me = [t for t in trial.study.get_trials(deepcopy=False) if t.number == trial.number]
        is_retry = bool(me) and "failed_trial" in me[0].system_attrs
        if trial.number >= n_points and not is_retry:
            # Two workers created a trial at once after the grid was handed out: the grid
            # sampler gave this one a point that another trial owns. Skip it, run nothing.
            trial.set_user_attr("skipped", "grid point already taken by an earlier trial")
            raise optuna.TrialPruned("duplicate grid point")
        folder = run_dir_of(spec.log_dir, setting, seed)
        if folder.exists():  # a retry: start the point again from scratch
            shutil.rmtree(folder)
        trial.set_user_attr("run_dir", str(folder))
        trial.set_user_attr("hostname", socket.gethostname())
        config = exp.run_config(setting, seed)
        result = run_experiment(config, run_dir=folder)
        trial.set_user_attr("num_timesteps", result.num_timesteps)
        return result.online_average_reward

    return objective


def work(spec: SweepSpec) -> GridStatus:
    """One worker: take trials until every grid point is complete (or nothing is left to do).

    :param spec: the sweep.
    :return: the final status as this worker saw it.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    exp = load_sweep_experiment(spec)
    storage = make_storage(spec.storage, spec.heartbeat_interval, spec.grace_period, spec.max_retry)
    study = optuna.load_study(study_name=spec.study_name, storage=storage, sampler=_sampler(exp))
    objective = _objective(spec, exp)
    n_points = len(exp.grid())
    while True:
        optuna.storages.fail_stale_trials(study)  # dead workers' trials -> FAIL -> retried
        status = grid_status(study, n_points)
        if status.done:
            return status
        if status.waiting or status.n_trials < n_points:
            study.optimize(objective, n_trials=1, catch=(Exception,))
        elif status.running:
            time.sleep(spec.poll_s)  # others are running the rest, or died: wait and look again
        else:
            return status  # the remaining points failed more often than --max-retry


def _work_in_process(spec: SweepSpec) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    work(spec)


def run_sweep(spec: SweepSpec, n_jobs: int = 1) -> GridStatus:
    """Create the study and run ``n_jobs`` worker processes (in this process if 1).

    :param spec: the sweep.
    :param n_jobs: worker processes on this machine.
    :return: the study's status after the workers end.
    """
    if n_jobs <= 0:
        raise ValueError(f"--n-jobs must be positive, got {n_jobs}")
    exp = load_sweep_experiment(spec)
    study = create_sweep_study(spec, exp)
    if n_jobs == 1:
        work(spec)
    else:
        ctx = multiprocessing.get_context("spawn")
        procs = [ctx.Process(target=_work_in_process, args=(spec,)) for _ in range(n_jobs)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
    return grid_status(study, len(exp.grid()))


# --------------------------------------------------------------------------------- the CLI
def build_parser() -> ArgumentParser:
    p = ArgumentParser(prog=PROG, description="Run an experiment's grid as an Optuna study.")
    p.add_argument(
        "-conf",
        "--conf-file",
        dest="conf_file",
        required=True,
        help="experiment file, e.g. zoo_configs/experiments/alpha_toggle.yml",
    )
    p.add_argument("--budget", default="paper", choices=BUDGETS)
    p.add_argument(
        "--storage",
        default=None,
        help="sqlite:///F.db, postgresql://U:P@HOST/DB, journal:F (default: "
        "sqlite in the log folder)",
    )
    p.add_argument(
        "--study-name", dest="study_name", default=None, help="default: {experiment}-{budget}"
    )
    p.add_argument("--n-jobs", dest="n_jobs", type=int, default=1, help="worker processes")
    p.add_argument(
        "--settings",
        nargs="+",
        default=None,
        metavar="PATTERN",
        help="run only the settings whose names match these shell-style patterns",
    )
    p.add_argument(
        "--log-dir",
        "-f",
        "--log-folder",
        dest="log_dir",
        default=None,
        help="default: runs/sweeps/{study name}",
    )
    p.add_argument(
        "--heartbeat-interval", dest="heartbeat_interval", type=int, default=DEFAULT_HEARTBEAT_S
    )
    p.add_argument("--grace-period", dest="grace_period", type=int, default=DEFAULT_GRACE_S)
    p.add_argument("--max-retry", dest="max_retry", type=int, default=DEFAULT_MAX_RETRY)
    p.add_argument("--verbose", action="store_true", help="tracebacks for errors")
    return p


def spec_from_args(args: Any) -> SweepSpec:
    patterns = tuple(args.settings or ())
    exp = select_settings(load_experiment(args.conf_file, args.budget), patterns)
    only = f"-only-{'+'.join(patterns)}" if patterns else ""
    study_name = args.study_name or f"{exp.name}-{args.budget}{only}"
    log_dir = args.log_dir or str(Path("runs") / "sweeps" / study_name)
    storage = args.storage or f"sqlite:///{Path(log_dir).resolve() / 'sweep.db'}"
    if args.heartbeat_interval <= 0 or args.grace_period <= args.heartbeat_interval:
        raise ValueError("need 0 < --heartbeat-interval < --grace-period")
    if args.max_retry < 0:
        raise ValueError(f"--max-retry must be >= 0, got {args.max_retry}")
    return SweepSpec(
        experiment=exp.path,
        budget=args.budget,
        storage=storage,
        study_name=study_name,
        log_dir=log_dir,
        heartbeat_interval=args.heartbeat_interval,
        grace_period=args.grace_period,
        max_retry=args.max_retry,
        poll_s=min(1.0, args.heartbeat_interval),
        settings=patterns,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_continuing.sweep``."""

    def body() -> int:
        args = build_parser().parse_args(argv)
        spec = spec_from_args(args)
        exp = load_sweep_experiment(spec)
        print(
            f"sweep {spec.study_name}: {len(exp.settings)} settings x {len(exp.seeds)} seeds = "
            f"{len(exp.grid())} runs of {exp.n_timesteps} steps, {args.n_jobs} worker process(es)"
        )
        print(f"storage: {mask_password(spec.storage)}; runs under {spec.log_dir}")
        print(f"watch it with: {dashboard_command(spec.storage)}", flush=True)
        status = run_sweep(spec, args.n_jobs)
        print(
            f"{len(status.complete)}/{status.n_points} runs complete, {status.failed} failed "
            f"trial(s), {status.running} still running elsewhere"
        )
        return 0 if status.done or status.running else 1

    return run_main(PROG, body, wants_verbose(argv))


if __name__ == "__main__":
    sys.exit(main())
