"""Sweeps whose grid points train together as populations: ``--agents-per-process K``.

A worker takes up to K of the grid's ``(setting, seed)`` points that can share one
:class:`~sb3_continuing.ContinuingSACPopulation` and trains them as one: the same task (and
``env_kwargs``, ``env_wrapper``), the same budget, the same network shape and every other
shared keyword equal, different seeds; the settings may differ in the per-agent keywords
(:data:`sb3_continuing.population.keywords.PER_AGENT_KEYWORDS`: λ, α̃, α_R̄, the learning rates, the
target entropy, RND's c_int when every agent has RND). Settings that differ in anything else go
to separate populations, and a point that a population cannot train (a config callback such as
network resets, a learning-rate schedule, ``algo: sac``, an activation other than ReLU...) runs
alone, as without the flag.

Each point is still one Optuna trial with its own value (the agent's online average reward),
its own user attributes (``run_dir``, ``hostname``, ``num_timesteps``) and heartbeat, and its
own run folder ``{log_dir}/{setting}/seed_{seed}`` with the files of a single run
(``config.yml``, ``hyperparameters.json``, ``progress.csv``, TensorBoard, ``model.zip`` and
``checkpoints/``), so the study, ``optuna-dashboard`` and the plots look as they do without
the flag. Several workers and machines share one study as before.

Checkpoints: every ``--checkpoint-interval-steps`` steps, at the end and on SIGINT / SIGTERM,
every agent of the population writes a checkpoint of its own run into its folder
(:mod:`sb3_continuing.runs.checkpoint`'s format: manifest, damaged ones skipped for the previous),
as a single run would. A point whose trial was interrupted, or whose worker died, resumes from
its newest checkpoint on the next run of the same command, as a single run: each agent goes
on where it stopped, not from the start. Its population is rebuilt from its agents'
checkpoints (:meth:`~sb3_continuing.ContinuingSACPopulation.from_agents`): whole, it goes on bit
for bit (CPU) as if it had not stopped; where a worker holds only some of its agents, or more
than K, those it holds (up to K) go on as a smaller population, the same agents with the
arithmetic of the smaller stack; a point left on its own resumes alone.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import time
import uuid
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import optuna

from sb3_continuing.common.step_metrics import DEFAULT_OBJECTIVE, online_objective
from sb3_continuing.experiments.population_points import (
    Point,
    _common_checkpoints,
    _Leases,
    _say,
    ask_point,
    members_held_elsewhere,
    next_population,
    population_key,
    release,
    settle,
    take_population,
)
from sb3_continuing.experiments.trials import (
    StorageWait,
    TrialInterrupted,
    TrialLease,
    storage_errors,
)
from sb3_continuing.population.agent_state import renumber_states
from sb3_continuing.population.keywords import (
    PER_AGENT_KEYWORDS,
    _defaults,
)
from sb3_continuing.population.population import ContinuingSACPopulation
from sb3_continuing.runs.config import RunConfig
from sb3_continuing.runs.keywords import policy_for_space

if TYPE_CHECKING:
    from sb3_continuing.experiments.sweep import GridStatus

#: checkpoints kept per run folder (as :class:`~sb3_continuing.runs.checkpoint.CheckpointCallback`).
KEEP_CHECKPOINTS = 2


# ------------------------------------------------------------------------------ one population
class NotStackable(ValueError):
    """The points' agents cannot be trained as one population (they then run alone)."""


class _SweptPopulation(ContinuingSACPopulation):
    """A population that calls ``hook`` at every step boundary (after the last step's update,
    before the next step): where its checkpoints are written and its leases checked."""

    hook: Callable[[], None] | None = None

    def _collect_step(self, total_timesteps: int) -> None:
        if self.hook is not None:
            self.hook()
        super()._collect_step(total_timesteps)


def _population_kwargs(
    configs: list[RunConfig],
) -> tuple[dict[str, Any], dict[str, Sequence[Any]]]:
    """The shared keywords and the per-agent values (only those that differ) of the configs."""
    defaults = _defaults()
    kwargs = [c.model_kwargs() for c in configs]
    per_agent: dict[str, Sequence[Any]] = {}
    for name in PER_AGENT_KEYWORDS:
        values = [kw.get(name, defaults.get(name)) for kw in kwargs]
        if any(v != values[0] for v in values):
            per_agent[name] = values
    shared = {k: v for k, v in kwargs[0].items() if k not in per_agent}
    return shared, per_agent


class _Signals:
    """SIGINT / SIGTERM noted (not raised) while a population trains; the next step boundary
    writes every agent's checkpoint and stops (a second signal acts as usual)."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.received is not None:
            self.restore()
            signal.raise_signal(signum)
            return
        self.received = signum
        _say(
            f"{signal.Signals(signum).name} received: finishing the step, writing every "
            "agent's checkpoint (again to stop at once)"
        )

    def __enter__(self) -> _Signals:
        try:
            for signum in (signal.SIGTERM, signal.SIGINT):
                self._previous[signum] = signal.signal(signum, self._handle)
        except ValueError:  # not the main thread
            self.restore()
        return self

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        self._previous = {}

    def __exit__(self, *exc: object) -> None:
        self.restore()


def train_population(
    points: list[Point],
    storage: Any,
    heartbeat_interval: float | None,
    interval_steps: int,
    objective: str = DEFAULT_OBJECTIVE,
) -> list[float | None]:
    """Train the points as one population into their run folders; each agent's online
    ``objective`` (None for one that its trial's pruner stopped: it left the population,
    re-stacked without it, and its trial was told ``PRUNED`` then).

    :param points: points that can share a population (see :func:`take_population`).
    :param storage: the study's storage (the leases).
    :param heartbeat_interval: seconds between lease checks (None: none).
    :param interval_steps: steps between checkpoints (0: only at the end and on a signal).
    :param objective: what each agent reports to its trial and returns
        (:data:`~sb3_continuing.common.step_metrics.ONLINE_OBJECTIVES`).
    :raises TrialInterrupted: when SIGINT / SIGTERM stopped it after every agent's checkpoint.
    :raises TrialLost: when another worker took one of the trials over.
    :raises NotStackable: when ``ContinuingSACPopulation`` refuses the agents (before anything
        is written).
    """
    from stable_baselines3.common.logger import configure

    from sb3_continuing.runs.checkpoint import write_checkpoint
    from sb3_continuing.runs.checkpoint_format import _lock_directory, _unlock_directory
    from sb3_continuing.runs.driver import LOG_FORMATS_QUIET, _make_env, write_run_files
    from sb3_continuing.runs.resume import PENDING, load_checkpoint, open_logger

    configs = [p.config for p in points]
    first = configs[0]
    resumed = None
    if points[0].members:  # the population that wrote these checkpoints, as it was
        checkpoints = _common_checkpoints(points)
        if checkpoints is None:
            raise NotStackable("no checkpoint step that every agent of the population has")
        agents = [
            load_checkpoint(path, _make_env(c))
            for path, c in zip(checkpoints, configs, strict=True)
        ]
        # all of the population's agents, or some (a smaller stack: the same agents go on)
        states = [PENDING.pop(a)["manifest"]["extra"]["population"] for a in agents]
        states = renumber_states(states)
        population = _SweptPopulation.from_agents(agents, states)  # type: ignore[arg-type]
        resumed = population.num_timesteps
    else:
        shared, per_agent = _population_kwargs(configs)
        probe = _make_env(first)
        policy = policy_for_space(first.policy, probe.observation_space)
        probe.close()
        for config in configs:
            config.policy = policy
        try:
            population = _SweptPopulation(
                policy,
                lambda: _make_env(first),
                seeds=[int(c.seed) for c in configs],  # type: ignore[arg-type]
                per_agent=per_agent,
                **shared,
            )
        except ValueError as exc:  # e.g. layer norm: the networks cannot be stacked
            raise NotStackable(str(exc)) from exc
    active = list(points)  # the points still training (a pruned one leaves)
    leases = _Leases(storage, active, heartbeat_interval)
    locked: list[Path] = []
    saved = [-1]
    record = {"id": uuid.uuid4().hex, "members": [str(p.folder) for p in points]}
    reported: dict[Path, float] = {}

    def save_all() -> None:
        step = population.num_timesteps
        if step == saved[0]:
            return
        for k, point in enumerate(active):
            agent = population.agent(k)
            write_checkpoint(
                agent,
                point.folder / "checkpoints",
                keep=KEEP_CHECKPOINTS,
                extra={
                    "interval_steps": interval_steps or None,
                    "keep": KEEP_CHECKPOINTS,
                    # what a rerun needs to rebuild this population exactly (from_agents)
                    "population": {**record, **population.checkpoint_state(k)},
                },
            )
        saved[0] = step

    with _Signals() as signals:

        def hook() -> None:
            leases.check()
            step = population.num_timesteps
            if signals.received is not None:
                save_all()
                raise TrialInterrupted(
                    f"{signal.Signals(signals.received).name} at step {saved[0]}"
                )
            if interval_steps and step // interval_steps > max(saved[0], 0) // interval_steps:
                save_all()
            pruned = [k for k, point in enumerate(active) if not report_window(k, point)]
            if pruned:
                drop(pruned)

        def report_window(k: int, point: Point) -> bool:
            """Report agent k's newest logging window to its trial; False: prune it."""
            agent = population.agents[k]
            step = float(agent.last_window.get("step", -1.0))
            if point.report is None or step <= reported.get(point.folder, -1.0):
                return True
            reported[point.folder] = step
            return point.report(int(step), online_objective(agent, objective))

        def drop(pruned: list[int]) -> None:
            """Pruned agents leave the population; their trials are told pruned now."""
            if len(pruned) == len(active):  # no population left: they all end here
                for k, point in enumerate(active):
                    finish_pruned(point, population.agent(k), close=False)
                active.clear()
                raise _AllPruned
            stopped = [active[k] for k in pruned]
            for point, agent in zip(stopped, population.drop_agents(pruned), strict=True):
                finish_pruned(point, agent)
            for point in stopped:
                active.remove(point)
            # the smaller population's checkpoints are another population's
            record.update(id=uuid.uuid4().hex, members=[str(p.folder) for p in active])

        def finish_pruned(point: Point, agent: Any, close: bool = True) -> None:
            """What a pruned single run leaves: its checkpoint, ``model.zip``, ``PRUNED``."""
            write_checkpoint(agent, point.folder / "checkpoints", keep=KEEP_CHECKPOINTS)
            agent.save(str(point.folder / "model.zip"))
            point.trial.set_user_attr("num_timesteps", int(agent.num_timesteps))
            _unlock_directory(point.folder / "checkpoints")
            locked.remove(point.folder / "checkpoints")
            if close:  # (else the population's own end closes it)
                agent.logger.close()
                env = agent.get_env()
                if env is not None:
                    env.close()
            step = int(agent.num_timesteps)
            settle(point.trial.study, point, 0, error=optuna.TrialPruned(f"pruned at step {step}"))

        try:
            for point, agent in zip(points, population.agents, strict=True):
                if resumed is not None:  # its logs go on below the checkpoint's step
                    agent.set_logger(open_logger(point.folder, LOG_FORMATS_QUIET, resumed))
                else:
                    if point.folder.exists():
                        import shutil

                        shutil.rmtree(point.folder)
                    point.folder.mkdir(parents=True)
                    agent.set_logger(configure(str(point.folder), list(LOG_FORMATS_QUIET)))
                    write_run_files(point.config, point.folder, agent)
                    (point.folder / "checkpoints").mkdir()
                _lock_directory(point.folder / "checkpoints")
                locked.append(point.folder / "checkpoints")
            saved[0] = resumed or 0
            population.hook = hook
            try:
                if resumed is not None:
                    _say(f"population of {len(points)} resumed from step {resumed}")
                    population.learn(first.n_timesteps - resumed, reset_num_timesteps=False)
                else:
                    population.learn(first.n_timesteps)
            except _AllPruned:  # every agent left: the last ones end here, pruned
                pass
            population.hook = None
            for k, point in enumerate(active):  # the window of the last step, as a single run
                report_window(k, point)
            leases.check(force=True)  # before the final checkpoints and model.zip
            save_all()
            for k, point in enumerate(active):
                population.agent(k).save(str(point.folder / "model.zip"))
                point.trial.set_user_attr("num_timesteps", population.num_timesteps)
        finally:
            for folder in locked:
                _unlock_directory(folder)
            for agent in population.agents:
                agent.logger.close()
                env = agent.get_env()
                if env is not None:
                    env.close()
    values = {
        p.folder: online_objective(population.agents[k], objective) for k, p in enumerate(active)
    }
    return [values.get(p.folder) for p in points]


class _AllPruned(Exception):
    """Every agent of a population was pruned at the same window."""


def run_alone(
    spec: Any,
    study: optuna.Study,
    point: Point,
    objective: Callable[[optuna.Trial, list[Any]], float],
) -> str:
    """Run one point with its objective (which resumes its checkpoint when the trial asks to),
    under its lease; its outcome."""
    lease = []
    if spec.heartbeat_interval is not None:
        lease.append(
            TrialLease(
                study._storage, point.trial._trial_id, point.trial.number, spec.heartbeat_interval
            )
        )
    try:
        value = objective(point.trial, lease)
    except Exception as exc:  # every way it ends is told to the study
        return settle(study, point, spec.max_retries, error=exc)
    except KeyboardInterrupt as exc:
        return settle(study, point, spec.max_retries, error=exc)
    return settle(study, point, spec.max_retries, value=value)


def run_group(spec: Any, points: PointSource, study: optuna.Study, group: list[Point]) -> list[str]:
    """Run a group of points (one population, or one point alone); each point's outcome."""
    if len(group) == 1:
        return [run_alone(spec, study, group[0], points.objective)]
    for point in group:
        point.trial.set_user_attr("run_dir", str(point.folder))
    try:
        values = train_population(
            group,
            study._storage,
            spec.heartbeat_interval,
            spec.checkpoint_interval_steps,
            spec.objective,
        )
    except NotStackable:  # nothing was written: each runs alone, as without the flag
        outcomes: list[str] = []
        for p in group:
            if "interrupted" in outcomes:  # a signal stopped the last one: stop here too
                outcomes.append(settle(study, p, spec.max_retries, error=TrialInterrupted("held")))
            else:
                outcomes.append(run_alone(spec, study, p, points.objective))
        return outcomes
    except (Exception, KeyboardInterrupt) as exc:
        return [settle(study, p, spec.max_retries, error=exc) for p in group]
    return [
        settle(study, p, spec.max_retries, value=v) if v is not None else "pruned"
        for p, v in zip(group, values, strict=True)
    ]


class PointSource:
    """What a population worker needs of its command (a sweep's grid, a tuning study's grid):
    how to ask for a point, where the study stands, the objective that runs a point alone.

    :param ask: ``ask(study)``: the next held point, or None (a skipped trial).
    :param status: ``status(study)``: an object with ``done``, ``waiting``, ``unstarted`` and
        ``running`` (what :func:`work_population` returns last).
    :param objective: ``objective(trial, callbacks) -> value`` of one point alone.
    """

    def __init__(
        self,
        ask: Callable[[optuna.Study], Point | None],
        status: Callable[[optuna.Study], Any],
        objective: Callable[[optuna.Trial, list[Any]], float],
    ) -> None:
        self.ask, self.status, self.objective = ask, status, objective


# ------------------------------------------------------------------------------ the worker
def work_population(
    spec: Any,
    progress: Any = None,
    *,
    study: optuna.Study,
    points: PointSource,
) -> GridStatus:
    """One worker with ``--agents-per-process K`` (:func:`sb3_continuing.experiments.sweep.work`
    with populations): run points, up to K at a time, until every grid point is complete.

    :param spec: the sweep (:class:`sb3_continuing.experiments.sweep.SweepSpec`), or a tuning
        study's spec (``tune --sampler grid --agents-per-process K``).
    :param progress: print a line per finished trial.
    :param study: the study.
    :param points: its points (a sweep's grid:
        :func:`sb3_continuing.experiments.sweep.sweep_points`).
    :return: the final status as this worker saw it (a sweep's
        :class:`~sb3_continuing.experiments.sweep.GridStatus`).
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    k = spec.agents_per_process
    pool: list[Point] = []
    wait = StorageWait(f"worker {os.getpid()} on {socket.gethostname()}")
    # how long a population to rejoin waits for its agents that another trial still holds:
    # long enough for a dead worker's other trials to go stale and be queued again
    rejoin_wait = float(getattr(spec, "grace_period", None) or 0) + float(
        getattr(spec, "heartbeat_interval", None) or 0
    )
    rejoin_deadline: float | None = None

    def poll() -> None:
        if progress is not None:
            progress.poll(study.get_trials(deepcopy=False))

    try:
        while True:
            try:
                optuna.storages.fail_stale_trials(study)
                status = points.status(study)
                poll()
                wait.ok()
            except storage_errors() as exc:  # the network is down: wait for it, lose nothing
                wait.failed(exc)
                time.sleep(spec.poll_s)
                continue
            if status.done and not pool:
                return status
            # hold up to 2K points, enough to fill one population of K
            while (
                (status.waiting or status.unstarted)
                and len(pool) < 2 * k
                and (not pool or len(take_population(pool, k)) < k)
            ):
                point = points.ask(study)
                if point is not None:
                    pool.append(point)
                status = points.status(study)
            if pool:
                ahead = take_population(pool, k)
                if len(ahead) < k and members_held_elsewhere(study, pool, ahead):
                    now = time.monotonic()
                    rejoin_deadline = rejoin_deadline or now + rejoin_wait
                    if now < rejoin_deadline:  # (past it: those held rejoin as a smaller one)
                        time.sleep(spec.poll_s)
                        continue
                rejoin_deadline = None
                group = next_population(study, pool, k)
                outcomes = run_group(spec, points, study, group)
                if "lost" in outcomes:
                    print(
                        f"population of {len(group)} stopped: another worker took a trial over",
                        file=sys.stderr,
                        flush=True,
                    )
                if "interrupted" in outcomes:
                    for point in pool:  # held, not started: resumed (started) next time
                        settle(study, point, spec.max_retries, error=TrialInterrupted("held"))
                    pool = []
                    poll()
                    return points.status(study)
            elif status.running:
                time.sleep(spec.poll_s)
            else:
                return status
    finally:
        for point in pool:  # a raise (Ctrl-C between runs): what is held is queued again
            settle(study, point, spec.max_retries, error=TrialInterrupted("held"))


__all__ = [
    "Point",
    "PointSource",
    "ask_point",
    "members_held_elsewhere",
    "next_population",
    "population_key",
    "release",
    "settle",
    "take_population",
    "train_population",
    "work_population",
]
