"""The life of one trial on a shared Optuna storage: run, beat, hold, retry, resume.

:mod:`sb3_continuing.experiments.sweep` and :mod:`sb3_continuing.experiments.tune` run their trials
through :func:`run_trial`, which drives Optuna's ``ask`` / ``tell`` itself (not
``study.optimize``) so that each way a trial can end leaves the study in a state that the *same
command, run again*, finishes:

=================================== ===================================================
how the trial ends                  what the study holds afterwards
=================================== ===================================================
the run completes                   ``COMPLETE`` with the online average reward
Ctrl-C / SIGTERM                    ``FAIL`` with ``interrupted``; a ``WAITING`` copy
                                    that resumes from the run's checkpoint (not counted
                                    as a failure)
an error in the run                 ``FAIL`` with ``error`` (one line); a ``WAITING``
                                    copy that reruns the point from the start, while
                                    fewer than ``max_retries`` retries were made
the worker dies (SIGKILL, power,    ``FAIL`` once its heartbeat is older than the grace
its host loses the network)         period (:func:`RetryStale`); a ``WAITING`` copy that
                                    resumes from the checkpoint, counted as a failure
=================================== ===================================================

A point whose retries ran out stays ``FAIL``; :func:`revive` (called when a command starts)
queues it again with a fresh count, so a point that failed for a reason since fixed runs on
the next run of the command.

While it trains, a trial holds a *lease* (:class:`TrialLease`): every heartbeat interval it
beats and checks that the storage still has it ``RUNNING``. If the storage cannot be reached,
training pauses, the run's files are flushed and the checkpoint folder's lock is given up;
when the storage answers again, the trial goes on if it is still its own, or stops at once
without writing anything more (:class:`TrialLost`) if another worker took it over meanwhile.
So two hosts never write one run folder at the same time, even when they share it.
"""

from __future__ import annotations

import math
import socket
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState
from stable_baselines3.common.callbacks import BaseCallback

from sb3_continuing.common.step_metrics import DEFAULT_OBJECTIVE

#: User attributes of a trial that describe one attempt only (not copied into its retry).
_ATTEMPT_ATTRS = ("error", "interrupted", "contact", "skipped", "num_timesteps", "hostname")


class TrialLost(RuntimeError):
    """Another worker took this trial over while this one could not reach the storage."""


class TrialInterrupted(RuntimeError):
    """SIGINT / SIGTERM stopped the trial's run after a checkpoint."""


def storage_errors() -> tuple[type[BaseException], ...]:
    """What a storage that cannot be reached raises: SQLAlchemy's errors (the driver's socket
    errors among them) and Optuna's wrapping of them. Not ``OSError``: a run folder that cannot
    be written is the point's failure, not the network's."""
    import sqlalchemy.exc

    return (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError)


def storage_message(exc: BaseException) -> str:
    """The first line of a storage error, from the driver's error that Optuna wrapped (its own
    message speaks of "invalid data in the commit" for a network that is down)."""
    while isinstance(exc, optuna.exceptions.StorageInternalError) and exc.__cause__ is not None:
        exc = exc.__cause__
    text = str(getattr(exc, "orig", None) or exc)
    return next((ln.strip() for ln in text.splitlines() if ln.strip()), type(exc).__name__)


class StorageWait:
    """Say once that the storage does not answer (and once that it answers again)."""

    def __init__(self, who: str) -> None:
        self.who = who
        self.down_since: float | None = None

    def failed(self, exc: BaseException) -> None:
        if self.down_since is None:
            self.down_since = time.monotonic()
            _say(f"{self.who}: storage unreachable ({storage_message(exc)}); trying again")

    def ok(self) -> None:
        if self.down_since is not None:
            _say(f"{self.who}: storage answers again after {_since(self.down_since):.0f} s")
            self.down_since = None


# ------------------------------------------------------------------------------ retries
def attempt_of(trial: FrozenTrial) -> int:
    """Failed attempts before this one in its chain of retries (0 for a first attempt)."""
    return int(trial.user_attrs.get("attempt", 0))


def queue_retry(
    study: optuna.Study, trial: FrozenTrial, *, resume: bool, attempt: int, reason: str
) -> None:
    """Queue a ``WAITING`` copy of ``trial`` (same parameters, grid point and run folder).

    :param study: the study.
    :param trial: the trial that ended without a result.
    :param resume: the copy continues from the run's newest checkpoint (else from the start).
    :param attempt: failed attempts before the copy in its chain (see :func:`attempt_of`).
    :param reason: why, recorded as the copy's ``retry_reason``.
    """
    user_attrs = {k: v for k, v in trial.user_attrs.items() if k not in _ATTEMPT_ATTRS}
    user_attrs.update(
        retry_of=trial.number,
        attempt=attempt,
        resume=resume,
        retry_reason=reason,
    )
    study.add_trial(
        optuna.trial.create_trial(
            state=TrialState.WAITING,
            params=trial.params,
            distributions=trial.distributions,
            user_attrs=user_attrs,
            system_attrs=dict(trial.system_attrs),
        )
    )


class RetryStale:
    """Heartbeat-stale callback of the storage: the dead worker's trial resumes elsewhere.

    :param max_retries: retries of one point after failures (a stale trial is one).
    """

    def __init__(self, max_retries: int) -> None:
        self.max_retries = max_retries

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        if attempt_of(trial) < self.max_retries:
            queue_retry(
                study,
                trial,
                resume=True,
                attempt=attempt_of(trial) + 1,
                reason="its worker stopped beating",
            )


def revive(study: optuna.Study, key: Callable[[FrozenTrial], Any], done: set[Any]) -> list[Any]:
    """Queue again every chain whose last trial failed with no retry left (a fresh count).

    :param study: the study.
    :param key: a trial's chain (the grid point of a sweep, the first trial of a tuning chain).
    :param done: chains that need nothing more.
    :return: the chains queued.
    """
    last: dict[Any, FrozenTrial] = {}
    busy: set[Any] = set()
    for t in study.get_trials(deepcopy=False):
        k = key(t)
        if k is None or "skipped" in t.user_attrs:
            continue
        if t.state in (TrialState.WAITING, TrialState.RUNNING):
            busy.add(k)
        if k not in last or t.number > last[k].number:
            last[k] = t
    queued = []
    for k, t in sorted(last.items(), key=lambda kv: kv[1].number):
        if k in done or k in busy or t.state != TrialState.FAIL:
            continue
        resume = "error" not in t.user_attrs
        queue_retry(study, t, resume=resume, attempt=0, reason="the command ran again")
        queued.append(k)
    return queued


# ------------------------------------------------------------------------------ heartbeat
class _Heartbeat:
    """Optuna's heartbeat thread, but one that outlives a storage that does not answer (Optuna's
    dies at the first error, and a trial that lived through a short network cut would then be
    taken for dead)."""

    def __init__(self, storage: Any, trial_id: int, interval: float | None) -> None:
        self.storage, self.trial_id, self.interval = storage, trial_id, interval
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> _Heartbeat:
        if self.interval is not None:
            self._thread = threading.Thread(target=self._run, daemon=True, name="heartbeat")
            self._thread.start()
        return self

    def _run(self) -> None:
        assert self.interval is not None
        while True:
            try:
                self.storage.record_heartbeat(self.trial_id)
            except storage_errors():
                pass  # the lease notices, and pauses the run
            if self._stop.wait(self.interval):
                return

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


def _checkpointers(callback: Any) -> Iterable[Any]:
    from sb3_continuing.common.callbacks import flat_callbacks
    from sb3_continuing.runs.checkpoint import CheckpointCallback

    return [cb for cb in flat_callbacks(callback) if isinstance(cb, CheckpointCallback)]


class TrialLease(BaseCallback):
    """Train only while the storage confirms that the trial is this worker's.

    Every ``interval`` seconds (wall clock) it beats and reads the trial's state. If the
    storage does not answer, the run pauses (nothing is written while paused): the logs are
    flushed, the checkpoint folder's lock is given up, and the storage is asked again every
    ``interval`` seconds. When it answers, the run goes on (lock taken back) if the trial is
    still ``RUNNING``, else :class:`TrialLost` is raised and the run stops without writing.

    :param storage: the study's storage.
    :param trial_id: the storage's id of the trial.
    :param number: the trial's number (for messages).
    :param interval: seconds between checks (the heartbeat interval).
    """

    def __init__(self, storage: Any, trial_id: int, number: int, interval: float) -> None:
        super().__init__()
        self.storage, self.trial_id, self.number = storage, trial_id, number
        self.interval = interval
        self._last_ok = time.monotonic()
        #: seconds spent paused, waiting for the storage.
        self.paused_s = 0.0

    def _state(self) -> TrialState:
        self.storage.record_heartbeat(self.trial_id)  # first: a reader then sees us alive
        state: TrialState = self.storage.get_trial(self.trial_id).state
        return state

    def check(self) -> None:
        """Confirm the lease now (pausing while the storage does not answer)."""
        try:
            state = self._state()
        except storage_errors() as exc:
            state = self._pause(exc)
        if state != TrialState.RUNNING:
            raise TrialLost(
                f"trial {self.number} is {state.name} in the storage: another worker took it "
                "over; stopped it without writing"
            )
        self._last_ok = time.monotonic()

    def _pause(self, exc: BaseException) -> TrialState:
        from sb3_continuing.runs.checkpoint_format import _lock_directory, _unlock_directory

        start = time.monotonic()
        for fmt in getattr(self.model.logger, "output_formats", []):
            writer = getattr(fmt, "writer", None) or getattr(fmt, "file", None)
            flush = getattr(writer, "flush", None)
            if callable(flush):
                flush()
        folders = [cb.directory for cb in _checkpointers(self.locals.get("callback"))]
        for folder in folders:
            _unlock_directory(folder)
        _say(f"trial {self.number}: storage unreachable ({storage_message(exc)}); run paused")
        while True:
            time.sleep(self.interval)
            try:
                state = self._state()
                break
            except storage_errors():
                continue
        self.paused_s += time.monotonic() - start
        if state == TrialState.RUNNING:
            for folder in folders:
                _lock_directory(folder)
            _say(f"trial {self.number}: storage answers again; run goes on")
        return state

    def _on_step(self) -> bool:
        if time.monotonic() - self._last_ok >= self.interval:
            self.check()
        return True

    def _on_training_end(self) -> None:
        self.check()  # before the final checkpoint and model.zip


# ------------------------------------------------------------------------------ one trial
@dataclass
class Outcome:
    """How :func:`run_trial` ended: ``state`` is ``complete``, ``pruned``, ``skipped``,
    ``failed``, ``interrupted``, ``contact`` (the storage did not answer before or after the
    run: queued to resume, not counted as a failure) or ``lost``."""

    state: str
    trial: FrozenTrial
    value: float | None = None
    seconds: float = 0.0
    message: str = ""


ObjectiveFn = Callable[[optuna.Trial, list[BaseCallback]], float]


def run_trial(
    study: optuna.Study,
    objective: ObjectiveFn,
    *,
    heartbeat_interval: float | None,
    max_retries: int,
) -> Outcome:
    """Ask the study for a trial, run ``objective`` under a heartbeat and a lease, tell.

    :param study: the study.
    :param objective: ``objective(trial, callbacks) -> value``; it passes ``callbacks`` (the
        lease) to the run, raises :class:`TrialInterrupted` when a signal stopped the run,
        and ``optuna.TrialPruned`` to skip or prune.
    :param heartbeat_interval: seconds between heartbeats (None: no heartbeat, no lease).
    :param max_retries: retries of a failed point.
    """
    from sb3_continuing.runs.command_line import one_line

    with warnings.catch_warnings():  # "Heartbeat ... supposed to be used with Study.optimize"
        warnings.simplefilter("ignore", UserWarning)
        trial = study.ask()
    trial.set_user_attr("hostname", socket.gethostname())
    storage = study._storage
    lease: list[BaseCallback] = []
    if heartbeat_interval is not None:
        lease.append(TrialLease(storage, trial._trial_id, trial.number, heartbeat_interval))
    start = time.monotonic()
    state, value, message = TrialState.FAIL, None, ""
    kind = "failed"
    attrs: dict[str, str] = {}
    with _Heartbeat(storage, trial._trial_id, heartbeat_interval):
        try:
            value = float(objective(trial, lease))
            state, kind = TrialState.COMPLETE, "complete"
        except optuna.TrialPruned as exc:
            state, kind, message = TrialState.PRUNED, "pruned", str(exc)
        except TrialLost as exc:
            return Outcome("lost", _frozen(study, trial), seconds=_since(start), message=str(exc))
        except (TrialInterrupted, KeyboardInterrupt) as exc:
            kind, message = "interrupted", "interrupted"
            attrs["interrupted"] = str(exc) or "KeyboardInterrupt"
        except storage_errors() as exc:  # before or after the run: not the point's fault
            kind, message = "contact", f"storage unreachable ({type(exc).__name__})"
            attrs["contact"] = message
        except Exception as exc:
            message = f"{type(exc).__name__}: {one_line(exc)}"
            attrs["error"] = message
    seconds = _since(start)
    if value is not None and not math.isfinite(value):
        state, kind, message = TrialState.FAIL, "failed", f"non-finite objective {value}"
        attrs["error"] = message
    wait = StorageWait(f"trial {trial.number}")
    told = False
    while True:  # the run is over: its result waits for the storage
        try:
            if not told:
                for key, text in attrs.items():
                    trial.set_user_attr(key, text)
                study.tell(trial, value if state == TrialState.COMPLETE else None, state=state)
                told = True
            frozen = _frozen(study, trial)
            if kind in ("interrupted", "contact"):
                queue_retry(study, frozen, resume=True, attempt=attempt_of(frozen), reason=kind)
            elif kind == "failed" and attempt_of(frozen) < max_retries:
                retry = attempt_of(frozen) + 1
                queue_retry(study, frozen, resume=False, attempt=retry, reason=message)
            break
        except optuna.exceptions.UpdateFinishedTrialError:
            message = f"trial {trial.number} was taken over by another worker before its end"
            return Outcome("lost", _frozen(study, trial), seconds=seconds, message=message)
        except storage_errors() as exc:
            wait.failed(exc)
            time.sleep(heartbeat_interval or 1.0)
    wait.ok()
    if kind == "pruned" and "skipped" in frozen.user_attrs:
        kind = "skipped"
    if kind == "failed":
        if attempt_of(frozen) < max_retries:
            message += f" (retry {attempt_of(frozen) + 1} of {max_retries} queued)"
        else:
            message += f" (no retry left of {max_retries}; the same command again retries it)"
    return Outcome(kind, frozen, value=value, seconds=seconds, message=message)


def _since(start: float) -> float:
    return time.monotonic() - start


def _frozen(study: optuna.Study, trial: optuna.Trial) -> FrozenTrial:
    return study._storage.get_trial(trial._trial_id)


def wait_for_folder_lock(folder: Path, timeout: float) -> None:
    """Wait until no process holds ``folder``'s checkpoint lock (a worker that lost its trial
    gives it up within a heartbeat interval of noticing).

    :raises ValueError: if it is still held after ``timeout`` seconds.
    """
    import fcntl
    import os

    lock = folder / ".lock"
    deadline = time.monotonic() + timeout
    while lock.exists():
        fd = os.open(lock, os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(fd, fcntl.LOCK_UN)
            return
        except BlockingIOError:
            if time.monotonic() > deadline:
                raise ValueError(
                    f"checkpoint folder {folder} is still locked by another process"
                ) from None
        finally:
            os.close(fd)
        time.sleep(0.5)


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def resume_folder(folder: Path, config: Any, wanted: bool, lock_timeout: float) -> Path | None:
    """``folder`` if the trial should continue the run there: ``wanted`` (an interrupted or
    dead worker's trial), an intact checkpoint, and the same config; else None (start afresh).

    :param folder: the trial's run folder.
    :param config: the trial's :class:`~sb3_continuing.runs.config.RunConfig`.
    :param wanted: the trial asks to resume (its ``resume`` user attribute).
    :param lock_timeout: seconds to wait for a worker that lost the trial to let go.
    """
    if not wanted:
        return None
    from sb3_continuing.runs.checkpoint_format import CorruptCheckpointError, latest_checkpoint
    from sb3_continuing.runs.driver import load_run_dir_config

    try:
        latest_checkpoint(folder)
        saved = load_run_dir_config(folder)
    except (FileNotFoundError, CorruptCheckpointError, ValueError):
        return None
    if saved.to_dict() != config.to_dict():
        _say(f"{folder}: its config.yml differs from the experiment's now; starting it afresh")
        return None
    wait_for_folder_lock(folder / "checkpoints", lock_timeout)
    return folder


def train_in_folder(
    trial: optuna.Trial, spec: Any, config: Any, folder: Path, **run_kwargs: Any
) -> Any:
    """Train ``config`` into the trial's run folder, continuing the folder's run where the trial
    asks to resume (:func:`resume_folder`), else starting the folder afresh; record ``run_dir``
    and ``num_timesteps`` on the trial.

    :param trial: the running trial.
    :param spec: the sweep's or tuning's spec (``grace_period``, ``checkpoint_interval_steps``).
    :param config: the run's :class:`~sb3_continuing.runs.config.RunConfig`.
    :param folder: the run folder.
    :param run_kwargs: more keywords of :func:`sb3_continuing.runs.driver.run_experiment`.
    :return: the :class:`~sb3_continuing.runs.driver.RunResult`.
    :raises TrialInterrupted: when SIGINT / SIGTERM stopped the run after a checkpoint.
    """
    import shutil

    from sb3_continuing.runs.driver import run_experiment

    trial.set_user_attr("run_dir", str(folder))
    wanted = bool(trial.user_attrs.get("resume"))
    resume = resume_folder(folder, config, wanted, lock_timeout=2.0 * (spec.grace_period or 60))
    if resume is None and folder.exists():
        shutil.rmtree(folder)
    result = run_experiment(
        config,
        run_dir=folder,
        checkpoint_interval_steps=spec.checkpoint_interval_steps,
        resume=resume,
        **run_kwargs,
    )
    trial.set_user_attr("num_timesteps", result.num_timesteps)
    if result.interrupted:
        raise TrialInterrupted(f"{result.interrupted} at step {result.num_timesteps}")
    return result


# ------------------------------------------------------------------------------ progress
class Reporter:
    """A line per finished trial and a progress bar (on a terminal) of finished units.

    :param total: units to finish (grid points, trials).
    :param describe: a trial's parameters as text.
    :param finished: how many units the study has finished.
    :param max_retries: retries of a failed trial (to say whether one is queued).
    :param metric: the objective's name.
    """

    def __init__(
        self,
        total: int,
        describe: Callable[[FrozenTrial], str],
        finished: Callable[[list[FrozenTrial]], int],
        max_retries: int,
        metric: str = DEFAULT_OBJECTIVE,
    ) -> None:
        self.total, self.describe, self.finished, self.metric = total, describe, finished, metric
        self.max_retries = max_retries
        self._seen: set[int] = set()
        self._bar: Any = None

    def start(self, trials: list[FrozenTrial]) -> None:
        """Take the trials finished before this command as seen; open the bar."""
        self._seen = {t.number for t in trials if t.state.is_finished()}
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total, initial=self.finished(trials), unit="run", dynamic_ncols=True
            )

    def _print(self, line: str) -> None:
        if self._bar is not None:
            self._bar.write(line)
        else:
            print(line, flush=True)

    def poll(self, trials: list[FrozenTrial]) -> None:
        """Print a line for each trial finished since the last poll."""
        done = self.finished(trials)
        for t in sorted(trials, key=lambda t: t.number):
            if t.number in self._seen or not t.state.is_finished() or "skipped" in t.user_attrs:
                continue
            self._seen.add(t.number)
            took = t.duration.total_seconds() if t.duration is not None else 0.0
            where = f"in {took:.1f} s on {t.user_attrs.get('hostname', '?')}"
            if t.state == TrialState.COMPLETE:
                what = f"{self.metric}={t.value:.6g} {where}"
            elif "interrupted" in t.user_attrs:
                what = f"interrupted {where}, checkpointed; it resumes on the next run"
            elif "contact" in t.user_attrs:
                what = f"stopped {where}: {t.user_attrs['contact']}; queued to resume"
            elif t.state == TrialState.PRUNED:
                what = f"pruned at step {t.last_step} {where}"
            else:
                why = t.user_attrs.get("error", "its worker stopped beating")
                then = "retry queued" if attempt_of(t) < self.max_retries else "no retry left"
                what = f"failed {where}: {why} ({then})"
            self._print(
                f"trial {t.number} {self.describe(t)}: {what}; "
                f"{done}/{self.total} done, {self.total - done} left"
            )
        if self._bar is not None:
            self._bar.n = done
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
