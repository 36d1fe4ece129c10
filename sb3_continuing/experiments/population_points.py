"""The points of a population sweep: grouping them into populations and their trials.

A point is one grid point (a setting and a seed) held by this worker as a running trial
(:class:`Point`); points that can share a
:class:`~sb3_continuing.population.population.ContinuingSACPopulation` have the same
:func:`population_key`, and :func:`take_population` and :func:`next_population` pick up to K
of them. :func:`ask_point`, :func:`release` and :func:`settle` ask, give back and finish their
trials on the study; :class:`_Leases` keeps every trial of a running population its worker's.
The training is :mod:`sb3_continuing.experiments.population_sweep`.
"""

from __future__ import annotations

import json
import math
import socket
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import optuna
from optuna.trial import TrialState

from sb3_continuing.experiments.trials import (
    TrialInterrupted,
    TrialLost,
    _Heartbeat,
    attempt_of,
    queue_retry,
    resume_folder,
    storage_errors,
)
from sb3_continuing.population.keywords import (
    PER_AGENT_KEYWORDS,
    check_population_keywords,
)
from sb3_continuing.runs.config import RunConfig, to_data

if TYPE_CHECKING:
    pass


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


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
