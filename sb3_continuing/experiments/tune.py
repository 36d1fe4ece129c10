"""Tune the paper's tuned parameters with Optuna: ``python -m sb3_continuing.tune``.

.. code-block:: bash

    python -m sb3_continuing.tune --env CorridorAnt-noreset --param policy_penalty \\
        --storage sqlite:///tune.db --study-name lambda --sampler grid -n 1000000 --n-jobs 2
    optuna-dashboard sqlite:///tune.db

The objective is the run's online performance: the mean learning reward over every step of
the run (``model.online_average_reward``), not an episodic evaluation return. With
``--objective avg_task_reward`` it is the mean reward of the task itself, before the agent's
own reward penalties (``model.online_average_task_reward``): τ's penalty is part of the
learning reward, so on the default objective each τ is also marked down for the penalty it
adds. The objective is reported to the trial after every logging window
(``trial.report(online objective so far, step)``) so that the median pruner (``--pruner
median``, the default) can stop poor trials early; a pruned trial keeps its run folder up to
the step it reached.

Search spaces (:data:`TUNE_PARAMS`, the one converter table; each parameter reaches the model
through its experiment switch of :data:`sb3_continuing.runs.experiment.SWITCHES`, named by the
model keyword: ``c_int`` sets ``rnd_coef``; the ``--param`` names stay, as Optuna records them):

================== ======================================= ==============================
``--param``        grid (``--sampler grid``, the paper's)  TPE range (log-uniform)
================== ======================================= ==============================
``reward_penalty`` τ: 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1        [1e-5, 1]
``policy_penalty`` λ: 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1     [1e-6, 0.1]
``c_int``          0.3, 1, 3                                 [0.3, 3]
``r_bar_step_size`` 1e-4, 3e-4, 1e-3                          [1e-5, 1e-2]
================== ======================================= ==============================

With several ``--param`` the grid is their product. ``--n-trials`` defaults to the grid's
size (grid) or 20 (TPE). Workers are processes (``--n-jobs``); storage, heartbeat and retry
of dead workers' trials work as in :mod:`sb3_continuing.experiments.sweep`. Each trial's run folder
is ``{log_dir}/trial_{number}`` (the training command's layout), with checkpoints
(``--checkpoint-interval-steps``). Ctrl-C stops the study after a checkpoint (exit status 130);
the same command again resumes the interrupted trial, and retries a failed one
(``--max-retries``, default 1): a retry keeps the first attempt's run folder and seed
(:mod:`sb3_continuing.experiments.trials`). A line per finished trial shows its values,
``avg_reward``
(the objective's name in the study and the dashboard; ``avg_task_reward`` with that
objective) and time. A study keeps the objective it was created with: the other one is
refused with a one-line error (its values would mix the two).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_continuing.common.step_metrics import ONLINE_OBJECTIVES
from sb3_continuing.experiments.storage import (
    DEFAULT_GRACE_S,
    DEFAULT_HEARTBEAT_S,
    DEFAULT_MAX_RETRIES,
    dashboard_command,
    make_storage,
    mask_password,
)
from sb3_continuing.experiments.sweep import (
    DEFAULT_CHECKPOINT_INTERVAL,
    METRIC_NAME,
    _GridSampler,
    label_objective,
)
from sb3_continuing.experiments.trials import (
    Reporter,
    StorageWait,
    revive,
    run_trial,
    storage_errors,
    train_in_folder,
)
from sb3_continuing.runs.command_line import ArgumentParser, run_main, wants_verbose
from sb3_continuing.runs.config import load_run_config, parse_hyperparams_overrides
from sb3_continuing.runs.experiment import SWITCHES, switch_kwargs
from sb3_continuing.runs.keywords import ALGOS

PROG = "python -m sb3_continuing.tune"


@dataclass(frozen=True)
class TuneParam:
    """One tunable parameter: the paper's grid and a log-uniform range for TPE.

    :param grid: values of the grid sampler.
    :param low: lower end of the TPE range.
    :param high: upper end of the TPE range.
    :param switch: the experiment switch (:data:`~sb3_continuing.runs.experiment.SWITCHES`) it sets.
    """

    grid: tuple[float, ...]
    low: float
    high: float
    switch: str


#: Sampled parameter -> switch -> model keyword: the one converter table of the tuner.
TUNE_PARAMS: dict[str, TuneParam] = {
    "reward_penalty": TuneParam(
        tuple(float(v) for v in np.logspace(-5, 0, 6)), 1e-5, 1.0, "reward_action_penalty"
    ),
    "policy_penalty": TuneParam(
        tuple(float(v) for v in np.logspace(-6, -1, 6)), 1e-6, 0.1, "policy_action_penalty"
    ),
    "c_int": TuneParam((0.3, 1.0, 3.0), 0.3, 3.0, "rnd_coef"),
    "r_bar_step_size": TuneParam((1e-4, 3e-4, 1e-3), 1e-5, 1e-2, "r_bar_step_size"),
}
assert all(p.switch in SWITCHES for p in TUNE_PARAMS.values())  # module invariant


def sampled_kwargs(values: dict[str, float]) -> dict[str, Any]:
    """Model keywords of sampled values (through the switch table).

    >>> sampled_kwargs({"r_bar_step_size": 1e-3})
    {'r_bar_step_size': 0.001}
    """
    return switch_kwargs({TUNE_PARAMS[k].switch: v for k, v in values.items()}, "tune")


@dataclass(frozen=True)
class TuneSpec:
    """A tuning study, as plain picklable values (one per worker process)."""

    env: str
    params: tuple[str, ...]
    storage: str
    study_name: str
    sampler: str = "grid"
    n_trials: int | None = None
    n_timesteps: int | None = None
    conf_file: str | None = None
    algo: str = "continuing_sac"
    preset: str | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    log_dir: str = "runs/tune"
    pruner: str = "median"
    seed: int = 0
    heartbeat_interval: int | None = DEFAULT_HEARTBEAT_S
    grace_period: int | None = DEFAULT_GRACE_S
    max_retries: int = DEFAULT_MAX_RETRIES
    checkpoint_interval_steps: int = DEFAULT_CHECKPOINT_INTERVAL
    #: trials trained together as one population (``--sampler grid`` only)
    agents_per_process: int = 1
    poll_s: float = 1.0
    #: what a trial's value is (:data:`~sb3_continuing.common.step_metrics.ONLINE_OBJECTIVES`)
    objective: str = METRIC_NAME


def grid_space(params: Sequence[str]) -> dict[str, list[float]]:
    """The grid sampler's space of ``params``."""
    return {p: list(TUNE_PARAMS[p].grid) for p in params}


def default_n_trials(spec: TuneSpec) -> int:
    if spec.n_trials is not None:
        return spec.n_trials
    if spec.sampler == "grid":
        return int(np.prod([len(TUNE_PARAMS[p].grid) for p in spec.params]))
    return 20


def _sampler(spec: TuneSpec) -> optuna.samplers.BaseSampler:
    if spec.sampler == "grid":
        return _GridSampler(grid_space(spec.params), seed=spec.seed)
    return optuna.samplers.TPESampler(seed=spec.seed, n_startup_trials=5)


def _pruner(spec: TuneSpec) -> optuna.pruners.BasePruner:
    if spec.pruner == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0)
    return optuna.pruners.NopPruner()


def _study(spec: TuneSpec, create: bool) -> optuna.Study:
    storage = make_storage(
        spec.storage, spec.heartbeat_interval, spec.grace_period, spec.max_retries
    )
    if create:
        study = optuna.create_study(
            storage=storage,
            study_name=spec.study_name,
            sampler=_sampler(spec),
            pruner=_pruner(spec),
            direction="maximize",
            load_if_exists=True,
        )
        label_objective(study, spec.objective)
        return study
    return optuna.load_study(
        study_name=spec.study_name, storage=storage, sampler=_sampler(spec), pruner=_pruner(spec)
    )


def chain_of(trial: FrozenTrial) -> int:
    """The first trial of ``trial``'s chain of retries (its own number if it is the first)."""
    return int(trial.user_attrs.get("chain", trial.number))


def trial_run(spec: TuneSpec, trial: optuna.Trial) -> tuple[Any, Path]:
    """The trial's sampled values as a run: its config (seed ``spec.seed + chain``) and run
    folder (``trial_<chain>``); a retry keeps its chain's."""
    values = {
        p: trial.suggest_float(p, TUNE_PARAMS[p].low, TUNE_PARAMS[p].high, log=True)
        for p in spec.params
    }
    chain = int(trial.user_attrs.get("chain", trial.number))
    trial.set_user_attr("chain", chain)
    overrides = {**spec.hyperparams, **sampled_kwargs(values)}
    config = load_run_config(
        spec.env,
        spec.conf_file,
        spec.algo,
        preset=spec.preset,
        hyperparams=overrides,
        n_timesteps=spec.n_timesteps,
        seed=spec.seed + chain,
        extra={"study": spec.study_name, "trial": chain, "tuned": values},
    )
    return config, Path(spec.log_dir) / f"trial_{chain}"


def pruning_report(trial: optuna.Trial) -> Callable[[int, float], bool]:
    """``report(step, online_average) -> keep_going``: the value to the trial at each logging
    window, and whether its pruner lets it go on."""

    def report(step: int, online_average: float) -> bool:
        trial.report(online_average, step)
        return not trial.should_prune()

    return report


@dataclass
class TuneStatus:
    """Where a tuning study stands, for a population worker (what it asks for next)."""

    done: bool
    waiting: int
    unstarted: int
    running: int
    interrupted: int


def tune_status(study: optuna.Study, n_trials: int) -> TuneStatus:
    """Where the study stands against ``n_trials`` chains (a first trial and its retries)."""
    trials = study.get_trials(deepcopy=False)
    waiting = sum(t.state == TrialState.WAITING for t in trials)
    chains = len({chain_of(t) for t in trials})
    return TuneStatus(
        done=not waiting and chains >= n_trials,  # as work's: what runs is another worker's
        waiting=waiting,
        unstarted=max(n_trials - chains, 0),
        running=sum(t.state == TrialState.RUNNING for t in trials),
        interrupted=sum(
            t.state == TrialState.WAITING and t.user_attrs.get("retry_reason") == "interrupted"
            for t in trials
        ),
    )


def _work_population(spec: TuneSpec, n_trials: int, progress: Reporter | None) -> bool:
    """``work`` with ``--agents-per-process K``: the grid's trials that share task and network
    shape train together as populations
    (:func:`sb3_continuing.experiments.population_sweep.work_population`),
    each reporting its windows to its trial; a pruned trial's agent leaves its population."""
    from sb3_continuing.experiments.population_sweep import PointSource, ask_point, work_population

    study = _study(spec, create=False)

    def point(trial: optuna.Trial) -> tuple[str, int, Path, Any]:
        config, folder = trial_run(spec, trial)
        label = " ".join(f"{k}={v:.3g}" for k, v in trial.params.items())
        return label, int(config.seed), folder, config

    def ask(s: optuna.Study) -> Any:
        held = ask_point(spec, s, point)
        if held is not None:  # each window to the trial, as alone: its pruner may stop it
            held.report = pruning_report(held.trial)
        return held

    points = PointSource(ask, lambda s: tune_status(s, n_trials), make_objective(spec))
    status = work_population(spec, progress, study=study, points=points)
    return bool(status.interrupted)


def make_objective(spec: TuneSpec) -> Any:
    """The study's objective: train one run and return its online ``spec.objective``.

    A retry (of an interrupted, dead or failed trial) keeps the first trial's run folder and
    seed; after an interruption or a dead worker it continues from the folder's newest
    checkpoint."""

    def objective(trial: optuna.Trial, callbacks: list[Any]) -> float:
        config, folder = trial_run(spec, trial)
        report = pruning_report(trial)
        result = train_in_folder(
            trial,
            spec,
            config,
            folder,
            on_window=report,
            objective=spec.objective,
            callbacks=callbacks,
        )
        if result.stopped:
            raise optuna.TrialPruned(f"pruned at step {result.num_timesteps}")
        return result.objective(spec.objective)

    return objective


def describe_trial(trial: FrozenTrial) -> str:
    """The sampled values of a tuning trial, e.g. ``c_int=0.3``."""
    return " ".join(f"{k}={v:.3g}" for k, v in trial.params.items()) or "(not sampled yet)"


def _finished(trials: list[FrozenTrial]) -> int:
    return len({chain_of(t) for t in trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)})


def work(spec: TuneSpec, n_trials: int, progress: Reporter | None = None) -> bool:
    """One worker: run trials until the study holds ``n_trials`` chains (a first trial and its
    retries) and none is queued.

    :return: whether SIGINT / SIGTERM interrupted a trial (it is queued to resume).
    """
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if spec.agents_per_process > 1:
        return _work_population(spec, n_trials, progress)
    study = _study(spec, create=False)
    objective = make_objective(spec)
    wait = StorageWait(f"worker {os.getpid()}")
    while True:
        try:
            outcome = _step(spec, study, objective, n_trials, progress)
            wait.ok()
        except storage_errors() as exc:  # the network is down: wait for it, lose nothing
            wait.failed(exc)
            time.sleep(1.0)
            continue
        if outcome is not None:
            return outcome == "interrupted"


def _step(
    spec: TuneSpec, study: optuna.Study, objective: Any, n_trials: int, progress: Reporter | None
) -> str | None:
    """At most one trial; ``"done"`` or ``"interrupted"`` when the worker should stop."""
    optuna.storages.fail_stale_trials(study)
    trials = study.get_trials(deepcopy=False)
    if progress is not None:
        progress.poll(trials)
    waiting = any(t.state == TrialState.WAITING for t in trials)
    chains = {chain_of(t) for t in trials}
    if not waiting and len(chains) >= n_trials:
        return "done"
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
        return "interrupted"
    return None


def _work_in_process(spec: TuneSpec, n_trials: int) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    with contextlib.suppress(KeyboardInterrupt):  # a second Ctrl-C: resumed from a checkpoint
        work(spec, n_trials)


def run_tuning(spec: TuneSpec, n_jobs: int = 1, progress: bool = False) -> optuna.Study:
    """Create the study, queue again what earlier runs left, run ``n_jobs`` worker processes
    (in this process if 1).

    :param spec: the study.
    :param n_jobs: worker processes on this machine.
    :param progress: print a line per finished trial and a progress bar (on a terminal).
    :return: the study (user attribute ``interrupted``: whether Ctrl-C / SIGTERM stopped it).
    """
    if n_jobs <= 0:
        raise ValueError(f"--n-jobs must be positive, got {n_jobs}")
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    for p in spec.params:
        if p not in TUNE_PARAMS:
            raise ValueError(f"unknown --param {p!r}; accepted: {', '.join(TUNE_PARAMS)}")
    if spec.sampler not in ("grid", "tpe"):
        raise ValueError(f"unknown --sampler {spec.sampler!r}; accepted: grid, tpe")
    if spec.agents_per_process < 1:
        raise ValueError(f"--agents-per-process must be >= 1, got {spec.agents_per_process}")
    if spec.agents_per_process > 1 and spec.sampler != "grid":
        raise ValueError(
            "--agents-per-process needs --sampler grid (TPE samples each trial from the "
            "results before it)"
        )
    # Resolve one config now so that bad input fails before any worker starts.
    load_run_config(
        spec.env,
        spec.conf_file,
        spec.algo,
        preset=spec.preset,
        hyperparams={
            **spec.hyperparams,
            **sampled_kwargs({p: TUNE_PARAMS[p].grid[0] for p in spec.params}),
        },
        n_timesteps=spec.n_timesteps,
    )
    study = _study(spec, create=True)
    study.set_user_attr("env", spec.env)
    study.set_user_attr("params", list(spec.params))
    n_trials = default_n_trials(spec)
    trials = study.get_trials(deepcopy=False)
    revive(study, chain_of, {chain_of(t) for t in trials if t.state != TrialState.FAIL})
    report = (
        Reporter(n_trials, describe_trial, _finished, spec.max_retries, spec.objective)
        if progress
        else None
    )
    if report is not None:
        report.start(study.get_trials(deepcopy=False))
    interrupted = False
    try:
        if n_jobs == 1:
            interrupted = work(spec, n_trials, report)
        else:
            ctx = multiprocessing.get_context("spawn")
            procs = [
                ctx.Process(target=_work_in_process, args=(spec, n_trials)) for _ in range(n_jobs)
            ]
            for proc in procs:
                proc.start()
            while any(proc.is_alive() for proc in procs):
                try:
                    time.sleep(1.0)
                    if report is not None:
                        with contextlib.suppress(*storage_errors()):
                            report.poll(study.get_trials(deepcopy=False))
                except KeyboardInterrupt:
                    interrupted = True  # the workers got it too: wait for their checkpoints
            for proc in procs:
                proc.join()
    except KeyboardInterrupt:  # between trials: nothing to checkpoint
        interrupted = True
    finally:
        if report is not None:
            report.poll(study.get_trials(deepcopy=False))
            report.close()
    study.set_user_attr("interrupted", interrupted)
    return study


# --------------------------------------------------------------------------------- the CLI
def build_parser() -> ArgumentParser:
    p = ArgumentParser(prog=PROG, description="Tune τ, λ or c_int by online performance.")
    p.add_argument("--env", required=True)
    p.add_argument("-conf", "--conf-file", dest="conf_file", default=None)
    p.add_argument("--algo", default="continuing_sac", choices=ALGOS)
    p.add_argument("--preset", default=None)
    p.add_argument(
        "--param",
        action="append",
        required=True,
        choices=sorted(TUNE_PARAMS),
        help="parameter to tune (repeat for several)",
    )
    p.add_argument("--storage", default="sqlite:///tune.db")
    p.add_argument("--study-name", dest="study_name", default=None, help="default: {env}-{params}")
    p.add_argument("--sampler", default="grid", choices=["grid", "tpe"])
    p.add_argument("--pruner", default="median", choices=["median", "none"])
    p.add_argument("--n-trials", dest="n_trials", type=int, default=None)
    p.add_argument("--n-jobs", dest="n_jobs", type=int, default=1, help="worker processes")
    p.add_argument("-n", "--n-timesteps", dest="n_timesteps", type=int, default=None)
    p.add_argument("--seed", type=int, default=0, help="seed of trial 0 (trial k: seed + k)")
    p.add_argument(
        "--log-dir",
        "-f",
        "--log-folder",
        dest="log_dir",
        default=None,
        help="default: runs/tune/{study name}",
    )
    p.add_argument(
        "-params", "--hyperparams", dest="hyperparams", nargs="+", default=None, metavar="KEY:VALUE"
    )
    p.add_argument(
        "--heartbeat-interval", dest="heartbeat_interval", type=int, default=DEFAULT_HEARTBEAT_S
    )
    p.add_argument("--grace-period", dest="grace_period", type=int, default=DEFAULT_GRACE_S)
    p.add_argument(
        "--max-retries",
        "--max-retry",
        dest="max_retries",
        type=int,
        default=DEFAULT_MAX_RETRIES,
        help=f"retries of a trial that failed, each time the command runs (default "
        f"{DEFAULT_MAX_RETRIES})",
    )
    p.add_argument(
        "--checkpoint-interval-steps",
        dest="checkpoint_interval_steps",
        type=int,
        default=DEFAULT_CHECKPOINT_INTERVAL,
        metavar="N",
        help="checkpoint each trial's run every N steps (0: only on Ctrl-C / SIGTERM)",
    )
    p.add_argument(
        "--agents-per-process",
        dest="agents_per_process",
        type=int,
        default=1,
        metavar="K",
        help="with --sampler grid: train up to K trials that share task and network shape as "
        "one population (no pruning inside a population; default 1: one run at a time)",
    )
    p.add_argument(
        "--objective",
        default=METRIC_NAME,
        choices=list(ONLINE_OBJECTIVES),
        help="what a trial maximizes: the run's mean learning reward (avg_reward, the default) "
        "or its task reward before the agent's reward penalties (avg_task_reward)",
    )
    p.add_argument("--verbose", action="store_true", help="tracebacks for errors")
    return p


def spec_from_args(args: Any) -> TuneSpec:
    if args.n_timesteps is not None and args.n_timesteps <= 0:
        raise ValueError(f"-n/--n-timesteps must be positive, got {args.n_timesteps}")
    if args.n_trials is not None and args.n_trials <= 0:
        raise ValueError(f"--n-trials must be positive, got {args.n_trials}")
    if args.heartbeat_interval <= 0 or args.grace_period <= args.heartbeat_interval:
        raise ValueError("need 0 < --heartbeat-interval < --grace-period")
    if args.max_retries < 0:
        raise ValueError(f"--max-retries must be >= 0, got {args.max_retries}")
    if args.checkpoint_interval_steps < 0:
        raise ValueError(
            f"--checkpoint-interval-steps must be >= 0, got {args.checkpoint_interval_steps}"
        )
    from wrappers import get_spec

    get_spec(args.env)
    params = tuple(dict.fromkeys(args.param))
    study_name = args.study_name or f"{args.env}-{'-'.join(params)}"
    return TuneSpec(
        env=args.env,
        params=params,
        storage=args.storage,
        study_name=study_name,
        sampler=args.sampler,
        n_trials=args.n_trials,
        n_timesteps=args.n_timesteps,
        conf_file=args.conf_file,
        algo=args.algo,
        preset=args.preset,
        hyperparams=parse_hyperparams_overrides(args.hyperparams),
        log_dir=args.log_dir or str(Path("runs") / "tune" / study_name),
        pruner=args.pruner,
        seed=args.seed,
        heartbeat_interval=args.heartbeat_interval,
        grace_period=args.grace_period,
        max_retries=args.max_retries,
        checkpoint_interval_steps=args.checkpoint_interval_steps,
        agents_per_process=args.agents_per_process,
        objective=args.objective,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_continuing.tune``."""

    def body() -> int:
        spec = spec_from_args(build_parser().parse_args(argv))
        n_jobs = build_parser().parse_args(argv).n_jobs
        print(f"study {spec.study_name} on {mask_password(spec.storage)}: {', '.join(spec.params)}")
        print(f"watch it with: {dashboard_command(spec.storage)}", flush=True)
        study = run_tuning(spec, n_jobs, progress=True)
        trials = study.get_trials(deepcopy=False)
        done = [t for t in trials if t.state == TrialState.COMPLETE]
        if done:
            best = study.best_trial
            print(f"best trial {best.number}: {spec.objective} {best.value:.6g} with {best.params}")
        print(f"{len(done)} complete trial(s) of {len(trials)}")
        if study.user_attrs.get("interrupted"):
            print("interrupted: the run was checkpointed; the same command again resumes it")
            return 130
        chains = {chain_of(t) for t in trials}
        finished = {
            chain_of(t) for t in trials if t.state.is_finished() and t.state != TrialState.FAIL
        }
        left = sorted(
            chains - finished - {chain_of(t) for t in trials if not t.state.is_finished()}
        )
        for chain in left:
            print(f"left: trial {chain} failed; the same command again retries it")
        return 1 if left else 0

    return run_main(PROG, body, wants_verbose(argv))


if __name__ == "__main__":
    sys.exit(main())
