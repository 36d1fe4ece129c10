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

import json
import math
import os
import signal
import socket
import sys
import time
import uuid
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import optuna
from optuna.trial import TrialState

from sb3_continuing.common.step_metrics import DEFAULT_OBJECTIVE, online_objective
from sb3_continuing.experiments.trials import (
    StorageWait,
    TrialInterrupted,
    TrialLease,
    TrialLost,
    _Heartbeat,
    attempt_of,
    queue_retry,
    resume_folder,
    storage_errors,
)
from sb3_continuing.population.agent_state import renumber_states
from sb3_continuing.population.keywords import (
    PER_AGENT_KEYWORDS,
    _defaults,
    check_population_keywords,
)
from sb3_continuing.population.population import ContinuingSACPopulation
from sb3_continuing.runs.config import RunConfig, policy_for_space, to_data

if TYPE_CHECKING:
    from sb3_continuing.experiments.sweep import GridStatus

#: checkpoints kept per run folder (as :class:`~sb3_continuing.runs.checkpoint.CheckpointCallback`).
KEEP_CHECKPOINTS = 2


# ------------------------------------------------------------------------------ grouping
def population_key(config: RunConfig) -> str | None:
    """What the points of one population must share, as text; None for a config that a
    population cannot train (it then runs alone).

    :param config: a point's resolved config.
    """
    if config.algo != "continuing_sac" or config.callback:
        return None
    try:
        kwargs = config.model_kwargs()
        shared = {k: v for k, v in kwargs.items() if k not in PER_AGENT_KEYWORDS}
        per_agent: dict[str, Sequence[Any]] = {
            k: [v] for k, v in kwargs.items() if k in PER_AGENT_KEYWORDS
        }
        check_population_keywords(shared, per_agent)
    except ValueError:
        return None
    hyper = to_data(config.hyperparams)
    return json.dumps(
        {
            "env": config.env,
            "env_kwargs": to_data(config.env_kwargs),
            "env_wrapper": to_data(config.env_wrapper),
            "n_timesteps": config.n_timesteps,
            "policy": config.policy,
            "shared": {k: v for k, v in hyper.items() if k not in PER_AGENT_KEYWORDS},
            # RND on or off is the population's (its c_int may differ per agent)
            "rnd": bool(kwargs.get("rnd_coef")),
        },
        sort_keys=True,
        default=str,
    )


@dataclass
class Point:
    """A grid point this worker holds: its trial (``RUNNING``, beating) and what it runs."""

    trial: optuna.Trial
    setting: str
    seed: int
    config: RunConfig
    folder: Path
    key: str | None
    heartbeat: _Heartbeat
    #: with a checkpoint of a population to rejoin: the run folders of its agents, in order
    members: tuple[str, ...] = ()
    #: ``report(step, online_average) -> keep_going`` after each logging window (a tuning
    #: trial's pruner); None: never pruned (a sweep's points)
    report: Callable[[int, float], bool] | None = None
    #: told to the study already (a pruned agent, before its population ends)
    settled: bool = False

    def stop_beating(self) -> None:
        self.heartbeat.__exit__(None, None, None)


def take_population(pool: list[Point], k: int) -> list[Point]:
    """The first point of ``pool`` and up to ``k - 1`` more that can share its population
    (the same :func:`population_key`), in pool order.

    A population to rejoin (``first.members``, from a checkpoint) gives instead its agents held
    in ``pool``, in the population's order: all of them, or the first ``k`` (the rest rejoin
    as a population of their own); a part of it is rebuilt as a smaller population.

    :param pool: points held, oldest first (not empty).
    :param k: the most agents per population.
    """
    first = pool[0]
    if first.key is None:
        return [first]
    if first.members:
        group = [p for p in pool if p.key == first.key]
        return sorted(group, key=lambda p: first.members.index(str(p.folder)))[:k]
    return [first, *[p for p in pool[1:] if p.key == first.key][: k - 1]]


def _population_of(folder: Path) -> dict[str, Any] | None:
    """The population record of a run folder's newest intact checkpoint (``id``, ``members``
    and :meth:`~sb3_continuing.population.population.ContinuingSACPopulation.checkpoint_state`), or
    None for a single run's checkpoint."""
    from sb3_continuing.runs.checkpoint_format import latest_checkpoint, verify_checkpoint

    try:
        manifest = verify_checkpoint(latest_checkpoint(folder))
    except (FileNotFoundError, ValueError):
        return None
    saved = manifest.get("extra", {}).get("population")
    return saved if isinstance(saved, dict) and "members" in saved else None


def _common_checkpoints(points: list[Point]) -> list[Path] | None:
    """Each point's intact checkpoint at the newest step where every point has one written by
    the same population (a damaged newest one of any agent: all go back to the one before);
    None if there is no such step."""
    from sb3_continuing.runs.checkpoint_format import (
        checkpoint_step,
        list_checkpoints,
        verify_checkpoint,
    )

    found: list[dict[int, tuple[Path, str]]] = []
    for point in points:
        steps = {}
        for path in list_checkpoints(point.folder / "checkpoints"):
            try:
                record = verify_checkpoint(path).get("extra", {}).get("population", {})
            except ValueError:  # damaged: the run's next one down is used
                continue
            step = checkpoint_step(path)
            if step is not None and isinstance(record, dict) and "id" in record:
                steps[step] = (path, str(record["id"]))
        found.append(steps)
    for step in sorted(set.intersection(*(set(f) for f in found)), reverse=True):
        if len({f[step][1] for f in found}) == 1:
            return [f[step][0] for f in found]
    return None


# ------------------------------------------------------------------------------ trials
def ask_point(
    spec: Any,
    study: optuna.Study,
    point: Callable[[optuna.Trial], tuple[str, int, Path, RunConfig] | None],
) -> Point | None:
    """Ask the study for a trial and make it a held :class:`Point` (beating): ``point(trial)``
    suggests its values and gives ``(label, seed, run folder, config)``, or None for a trial
    to skip (told pruned)."""
    with warnings.catch_warnings():  # "Heartbeat ... supposed to be used with Study.optimize"
        warnings.simplefilter("ignore", UserWarning)
        trial = study.ask()
    trial.set_user_attr("hostname", socket.gethostname())
    heartbeat = _Heartbeat(study._storage, trial._trial_id, spec.heartbeat_interval).__enter__()
    made = point(trial)
    if made is None:
        study.tell(trial, state=TrialState.PRUNED)
        heartbeat.__exit__(None, None, None)
        return None
    setting, seed, folder, config = made
    wanted = bool(trial.user_attrs.get("resume"))
    resumable = resume_folder(folder, config, wanted, lock_timeout=2.0 * (spec.grace_period or 60))
    if resumable is None:
        return Point(trial, setting, seed, config, folder, population_key(config), heartbeat)
    # a point with a checkpoint to resume: with the rest of its population that this worker
    # holds (train_population), or alone (its objective resumes it)
    saved = _population_of(folder)
    if saved is None:
        return Point(trial, setting, seed, config, folder, None, heartbeat)
    key = f"resume:{saved['id']}"
    return Point(trial, setting, seed, config, folder, key, heartbeat, tuple(saved["members"]))


def members_held_elsewhere(study: optuna.Study, pool: list[Point], group: list[Point]) -> bool:
    """Whether ``group`` rejoins a population without some of its agents while a running
    trial that this worker does not hold has one of the missing agents' run folders.

    That trial is most often the dead worker's own: its population's trials beat one after
    another, so they go stale a moment apart and are queued again over more than one poll.
    Starting without them would split the population (:func:`work_population` waits).
    """
    missing = set(group[0].members) - {str(p.folder) for p in group}
    if not missing:
        return False
    held = {p.trial._trial_id for p in pool}
    return any(
        t._trial_id not in held and t.user_attrs.get("run_dir") in missing
        for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    )


def next_population(study: optuna.Study, pool: list[Point], k: int) -> list[Point]:
    """Take the next population out of ``pool`` (:func:`take_population`) and give every other
    held point back to the queue (:func:`release`): another worker can train it meanwhile,
    where before it waited for this worker's population to end. ``pool`` is left empty."""
    group = take_population(pool, k)
    for point in pool:
        if point not in group:
            release(study, point)
    pool.clear()
    return group


def release(study: optuna.Study, point: Point) -> None:
    """Give a held point back to the queue, unstarted: its trial is ``WAITING`` again (its
    setting and seed stay; no failed trial is left), for this or another worker to ask."""
    point.stop_beating()
    study._storage.set_trial_state_values(point.trial._trial_id, TrialState.WAITING)


def settle(
    study: optuna.Study,
    point: Point,
    max_retries: int,
    *,
    value: float | None = None,
    error: BaseException | None = None,
) -> str:
    """Tell a point's trial how its run ended and queue what the same command finishes later,
    as :func:`sb3_continuing.experiments.trials.run_trial` does for one trial; the outcome's name.

    :param study: the study.
    :param point: the point.
    :param max_retries: retries of a failed point.
    :param value: the run's online average reward (when it completed).
    :param error: what stopped it (``TrialInterrupted``, ``TrialLost``, any error).
    """
    from sb3_continuing.runs.command_line import one_line

    if point.settled:
        return "pruned"  # told when its agent was dropped
    point.settled = True
    point.stop_beating()
    trial = point.trial
    state, message = TrialState.FAIL, ""
    if error is None:
        assert value is not None
        state = TrialState.COMPLETE
        if not math.isfinite(value):
            state, message = TrialState.FAIL, f"non-finite objective {value}"
            trial.set_user_attr("error", message)
    elif isinstance(error, TrialLost):
        return "lost"  # another worker holds it now: nothing more from this one
    elif isinstance(error, optuna.TrialPruned):
        state = TrialState.PRUNED
    elif isinstance(error, (TrialInterrupted, KeyboardInterrupt)):
        trial.set_user_attr("interrupted", str(error) or "KeyboardInterrupt")
        message = "interrupted"
    else:
        message = f"{type(error).__name__}: {one_line(error)}"
        trial.set_user_attr("error", message)
    try:
        study.tell(trial, value if state == TrialState.COMPLETE else None, state=state)
    except optuna.exceptions.UpdateFinishedTrialError:
        return "lost"
    frozen = study._storage.get_trial(trial._trial_id)
    if state == TrialState.COMPLETE:
        return "complete"
    if state == TrialState.PRUNED:
        return "pruned"
    if message == "interrupted":
        queue_retry(study, frozen, resume=True, attempt=attempt_of(frozen), reason="interrupted")
        return "interrupted"
    if attempt_of(frozen) < max_retries:
        queue_retry(study, frozen, resume=False, attempt=attempt_of(frozen) + 1, reason=message)
    return "failed"


class _Leases:
    """Every ``interval`` seconds, confirm that the storage still has each point's trial
    ``RUNNING`` (:class:`~sb3_continuing.experiments.trials.TrialLease` for many trials): while it
    does not answer the run pauses with the checkpoint folders unlocked; a trial that another
    worker took over stops the population (:class:`TrialLost`) before anything is written."""

    def __init__(self, storage: Any, points: list[Point], interval: float | None) -> None:
        self.storage, self.points, self.interval = storage, points, interval
        self._last_ok = time.monotonic()

    def _states(self) -> list[TrialState]:
        states = []
        for p in self.points:
            self.storage.record_heartbeat(p.trial._trial_id)
            states.append(self.storage.get_trial(p.trial._trial_id).state)
        return states

    def check(self, force: bool = False) -> None:
        if self.interval is None:
            return
        if not force and time.monotonic() - self._last_ok < self.interval:
            return
        from sb3_continuing.runs.checkpoint_format import _lock_directory, _unlock_directory

        try:
            states = self._states()
        except storage_errors() as exc:
            folders = [p.folder / "checkpoints" for p in self.points]
            for folder in folders:
                _unlock_directory(folder)
            first = next((ln for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
            _say(f"population of {len(self.points)}: storage unreachable ({first.strip()}); paused")
            while True:
                time.sleep(self.interval)
                try:
                    states = self._states()
                    break
                except storage_errors():
                    continue
            if all(s == TrialState.RUNNING for s in states):
                for folder in folders:
                    _lock_directory(folder)
                _say(f"population of {len(self.points)}: storage answers again; run goes on")
        for p, state in zip(self.points, states, strict=True):
            if state != TrialState.RUNNING:
                raise TrialLost(
                    f"trial {p.trial.number} is {state.name} in the storage: another worker "
                    "took it over; stopped its population without writing"
                )
        self._last_ok = time.monotonic()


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


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


__all__ = [
    "members_held_elsewhere",
    "next_population",
    "population_key",
    "release",
    "take_population",
    "train_population",
    "work_population",
]
