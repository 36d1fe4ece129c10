"""Checkpoints of a run that never ends: the whole learning state, written atomically.

A continuing run may go on for days, on a robot, so it must survive a crash, and resuming must
not reset the embodiment (a reset in disguise). A checkpoint is a folder
``DIR/step_000000010000`` that holds

================== ==========================================================================
file               what
================== ==========================================================================
``model.zip``      SB3's ``save``: the networks, the optimizers, and every model attribute
                   (``r_bar``, the logging windows, ``num_timesteps``, ``_last_obs``,
                   ``_n_updates``, ``_current_progress_remaining``, the interventions' state)
``replay_buffer.pkl`` the replay buffer (only its filled rows)
``state.pkl``      what SB3 does not save: the random generators (python, numpy, torch CPU and
                   CUDA, the action space's), each simulator's state through
                   :func:`wrappers.state.get_env_state` (positions, velocities, goal, the steps
                   toward the next time-based reset, the task's own generator), the
                   ``Monitor``'s episode accumulators, ``VecNormalize`` statistics, the
                   action noise and the other callbacks' schedules
``manifest.json``  written last: the step, each file's size and SHA-256, the versions
================== ==========================================================================

Each checkpoint is written into a temporary folder, every file is ``fsync``-ed, and the folder
is renamed into place (``os.replace``) and the parent ``fsync``-ed: a crash while writing leaves
the previous checkpoints untouched. The newest ``keep`` (default 2) are kept. On resume the
manifest is checked; a damaged checkpoint (a file missing, truncated or altered, or no
manifest) is skipped with a :class:`CheckpointWarning` that names the file, and the previous
one is used (:func:`latest_checkpoint`).

Checkpoints are taken at a *rollout boundary*, after the gradient steps of the last collected
step (SB3's ``on_rollout_start``), so that the resumed run does exactly what the uninterrupted
one would have done. :class:`CheckpointCallback` writes one every ``interval_steps`` steps, at
the end of ``learn``, and on SIGTERM or SIGINT (it finishes the current step, writes, and stops
``learn``; a second signal acts as usual). Resuming is :func:`sb3_continuing.runs.resume.resume`.

>>> from sb3_continuing import ContinuingSAC, make_env
>>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"), learning_starts=50)
>>> cb = CheckpointCallback("/tmp/sb3c_doctest_ckpt", interval_steps=100)  # doctest: +SKIP
>>> _ = model.learn(300, callback=cb)  # doctest: +SKIP
>>> [p.name for p in list_checkpoints("/tmp/sb3c_doctest_ckpt")]  # doctest: +SKIP
['step_000000000200', 'step_000000000300']

Checkpoints hold pickles: load only checkpoints you trust.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
import platform
import shutil
import signal
import sys
import time
import warnings
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from sb3_continuing.common.callbacks import flat_callbacks
from sb3_continuing.common.nan_guard import NonFiniteTrainingError
from sb3_continuing.runs.checkpoint_format import (
    _FILES,
    BUFFER_FILE,
    FORMAT_VERSION,
    MANIFEST,
    MODEL_FILE,
    PREFIX,
    STATE_FILE,
    CheckpointWarning,
    CorruptCheckpointError,
    _dump,
    _fsync_path,
    _lock_directory,
    _sha256,
    _unlock_directory,
    checkpoint_step,
    latest_checkpoint,
    list_checkpoints,
    verify_checkpoint,
)
from sb3_continuing.runs.checkpoint_state import (
    _callback_state,
    _set_callback_state,
    buffer_state,
    capture_state,
    check_model_finite,
    restore_buffer,
    restore_state,
)

__all__ = [
    "BUFFER_FILE",
    "FORMAT_VERSION",
    "MANIFEST",
    "MODEL_FILE",
    "PENDING",
    "STATE_FILE",
    "CheckpointCallback",
    "CheckpointWarning",
    "CorruptCheckpointError",
    "buffer_state",
    "capture_state",
    "check_model_finite",
    "checkpoint_step",
    "latest_checkpoint",
    "list_checkpoints",
    "release_checkpointers",
    "restore_buffer",
    "restore_state",
    "verify_checkpoint",
    "write_checkpoint",
]


def release_checkpointers(callback: Any) -> None:
    """Call :meth:`CheckpointCallback.release` on every checkpoint callback in ``callback``
    (one callback, a list or a ``CallbackList``, nested ones included). ``ContinuingSAC.learn``
    does it whatever ends it (:func:`~sb3_continuing.common.callbacks.release_callbacks`); with
    SB3's own algorithms, call it in a ``finally``."""
    for cb in flat_callbacks(callback):
        if isinstance(cb, CheckpointCallback):
            cb.release()


# ------------------------------------------------------------------------------ writing
def _versions() -> dict[str, str]:
    import gymnasium
    import mujoco
    import stable_baselines3

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": th.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
    }


def write_checkpoint(
    model: BaseAlgorithm,
    directory: str | Path,
    *,
    keep: int = 2,
    callbacks: list[BaseCallback] | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write the whole learning state of ``model`` as ``directory/step_<num_timesteps>``.

    Call it at a rollout boundary (between ``learn`` calls, or from
    :class:`CheckpointCallback`), never from a callback's ``_on_step``.

    :param model: the algorithm.
    :param directory: folder of the run's checkpoints (created if needed).
    :param keep: keep this many newest checkpoints, delete older ones (at least 1).
    :param callbacks: the run's callbacks whose schedules should be saved.
    :param extra: JSON-friendly values stored in the manifest under ``"extra"``.
    :return: the new checkpoint folder.
    :raises NonFiniteTrainingError: if a parameter or ``r_bar`` is not finite (nothing is
        written, so the last checkpoint stays the last good one).
    """
    if not isinstance(keep, int) or isinstance(keep, bool) or keep < 1:
        raise ValueError(f"keep must be an int >= 1, got {keep!r}")
    check_model_finite(model)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    step = int(model.num_timesteps)
    final = directory / f"{PREFIX}{step:012d}"
    tmp = directory / f".tmp-{final.name}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    start = time.perf_counter()
    try:  # a failed write takes its partial folder (a whole replay buffer) with it
        manifest = _write_files(model, tmp, step, callbacks, extra)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if final.exists():  # e.g. a damaged one that a resume skipped
        aside = directory / f".replaced-{final.name}-{time.time_ns()}"
        os.replace(final, aside)
        shutil.rmtree(aside, ignore_errors=True)
    os.replace(tmp, final)
    _fsync_path(directory)
    for old in list_checkpoints(directory)[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
    manifest["seconds"] = time.perf_counter() - start
    return final


def _write_files(
    model: BaseAlgorithm,
    tmp: Path,
    step: int,
    callbacks: list[BaseCallback] | None,
    extra: dict[str, Any] | None,
) -> dict[str, Any]:
    """Write and ``fsync`` every file of a checkpoint into ``tmp``; return the manifest."""
    model.save(tmp / MODEL_FILE)
    buffer = getattr(model, "replay_buffer", None)
    _dump(tmp / BUFFER_FILE, buffer_state(buffer) if buffer is not None else None)
    _dump(tmp / STATE_FILE, capture_state(model, callbacks))
    files = {}
    for name in _FILES:
        _fsync_path(tmp / name)
        files[name] = {"bytes": (tmp / name).stat().st_size, "sha256": _sha256(tmp / name)}
    manifest = {
        "format": FORMAT_VERSION,
        "step": step,
        "total_timesteps": int(model._total_timesteps),
        "algo": f"{type(model).__module__}.{type(model).__qualname__}",
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "host": platform.node(),
        "versions": _versions(),
        "files": files,
        "extra": extra or {},
    }
    with (tmp / MANIFEST).open("w") as f:
        json.dump(manifest, f, indent=2)
        f.flush()
        os.fsync(f.fileno())
    _fsync_path(tmp)
    return manifest


# ------------------------------------------------------------------------------ the callback
#: Learning state waiting for ``learn`` (set by :func:`sb3_continuing.runs.resume.load_checkpoint`).
PENDING: weakref.WeakKeyDictionary[BaseAlgorithm, dict[str, Any]] = weakref.WeakKeyDictionary()


def _release_on_raise(hook: Callable[[CheckpointCallback], None]) -> Any:
    """A hook of :class:`CheckpointCallback` that gives back what it holds when it raises."""

    @functools.wraps(hook)
    def wrapped(self: CheckpointCallback) -> None:
        try:
            hook(self)
        except BaseException:
            self.release()
            raise

    return wrapped


class CheckpointCallback(BaseCallback):
    """Write the whole learning state every ``interval_steps`` steps, at the end of ``learn``,
    and on SIGTERM / SIGINT; unlike SB3's callback of the same name, a resumed run continues
    exactly (see the module docstring).

    Checkpoints are taken when ``num_timesteps`` reaches a multiple of ``interval_steps`` at a
    rollout boundary (with ``train_freq=1``, every multiple). On SIGTERM or SIGINT the current
    step and its gradient steps finish, a checkpoint is written and ``learn`` returns; then
    :attr:`interrupted` holds the signal's name (the in-memory model has taken one more
    environment step than the checkpoint; resume from the checkpoint). A second signal acts as
    it would without this callback.

    At each rollout start it also checks the losses that the algorithm logged and
    stops with :class:`~sb3_continuing.common.nan_guard.NonFiniteTrainingError` at the first NaN.

    >>> from sb3_continuing import ContinuingSAC, make_env
    >>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"))
    >>> cb = CheckpointCallback("runs/ckpt", interval_steps=10_000)
    >>> model.learn(100_000, callback=cb)  # doctest: +SKIP

    :param directory: folder of this run's checkpoints (one run per folder; it is locked).
    :param interval_steps: steps between checkpoints (``None``: only at the end and on a
        signal).
    :param keep: how many newest checkpoints to keep (at least 2 gives a fallback).
    :param handle_signals: catch SIGTERM and SIGINT (only from the main thread).
    :param save_at_end: write one when ``learn`` reaches its total.
    :param verbose: 1 prints a line per checkpoint.
    """

    def __init__(
        self,
        directory: str | Path,
        interval_steps: int | None = 10_000,
        keep: int = 2,
        handle_signals: bool = True,
        save_at_end: bool = True,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if interval_steps is not None and (
            not isinstance(interval_steps, int)
            or isinstance(interval_steps, bool)
            or interval_steps <= 0
        ):
            raise ValueError(
                f"interval_steps must be a positive int or None, got {interval_steps!r}"
            )
        if not isinstance(keep, int) or isinstance(keep, bool) or keep < 1:
            raise ValueError(f"keep must be an int >= 1, got {keep!r}")
        if Path(directory).exists() and not Path(directory).is_dir():
            raise ValueError(f"checkpoint directory {directory} exists and is not a folder")
        self.directory = Path(directory)
        self.interval_steps = interval_steps
        self.keep = keep
        self.handle_signals = handle_signals
        self.save_at_end = save_at_end
        #: the newest checkpoint written or resumed from.
        self.last_checkpoint: Path | None = None
        #: ``"SIGTERM"`` / ``"SIGINT"`` after a signal stopped ``learn``, else None.
        self.interrupted: str | None = None
        #: seconds spent writing each checkpoint.
        self.write_seconds: list[float] = []
        self._signal: int | None = None
        self._stop = False
        self._previous_handlers: dict[int, Any] = {}
        self._saved_step = -1
        self._pending: dict[str, Any] | None = None
        self._siblings: list[BaseCallback] = []

    # -------------------------------------------------------------- signals
    def _handle(self, signum: int, frame: Any) -> None:
        if self._signal is not None:  # the second one: act as without this callback
            self._restore_handlers()
            signal.raise_signal(signum)
            return
        self._signal = signum
        print(
            f"{signal.Signals(signum).name} received: finishing the step, writing a checkpoint "
            f"to {self.directory} (again to stop at once)",
            file=sys.stderr,
            flush=True,
        )

    def _install_handlers(self) -> None:
        if not self.handle_signals or self._previous_handlers:
            return
        try:
            for signum in (signal.SIGTERM, signal.SIGINT):
                self._previous_handlers[signum] = signal.signal(signum, self._handle)
        except ValueError:  # not the main thread: no handlers
            self._restore_handlers()

    def _restore_handlers(self) -> None:
        for signum, handler in self._previous_handlers.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        self._previous_handlers = {}

    def release(self) -> None:
        """Give back the signal handlers and the directory lock (a second call does nothing).

        ``learn`` does so at its end, but SB3 skips ``_on_training_end`` when ``learn`` raises:
        :meth:`ContinuingSAC.learn <sb3_continuing.ContinuingSAC.learn>` then calls this, as
        does this callback when it raises itself (a NaN loss, a refused folder). With SB3's
        ``SAC``, call it in a ``finally`` if ``learn`` may raise and the process goes on;
        otherwise SIGTERM and SIGINT still go to this callback, which only stops a ``learn``.
        """
        self._restore_handlers()
        _unlock_directory(self.directory)

    # -------------------------------------------------------------- hooks
    @_release_on_raise
    def _on_training_start(self) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        _lock_directory(self.directory)
        for stale in self.directory.glob(".tmp-*"):
            shutil.rmtree(stale, ignore_errors=True)
        step = int(self.model.num_timesteps)
        newer = [p for p in list_checkpoints(self.directory) if (checkpoint_step(p) or 0) > step]
        if newer and step == 0:
            raise ValueError(
                f"checkpoint directory {self.directory} holds checkpoints of another run (up "
                f"to {newer[-1].name}); resume it or choose another directory"
            )
        for old in newer:  # a later timeline than the one resumed: keep aside, never load
            os.replace(old, old.with_name(f".superseded-{old.name}-{time.time_ns()}"))
        self._pending = PENDING.pop(self.model, None)
        if self._pending is not None:
            self.last_checkpoint = Path(self._pending["checkpoint"])
        self._saved_step = step
        self._siblings = [
            cb for cb in flat_callbacks(self.locals.get("callback")) if cb is not self
        ]
        self._signal, self._stop, self.interrupted = None, False, None
        self._install_handlers()

    @_release_on_raise
    def _on_rollout_start(self) -> None:
        model = self.model
        if self._pending is not None:  # after every callback has set itself up
            self._apply_pending(self._pending)
            self._pending = None
        self._check_logged_losses()
        step = int(model.num_timesteps)
        if step == self._saved_step:
            due = False
        elif self._signal is not None:
            due = True
        else:
            interval = self.interval_steps
            due = interval is not None and step // interval > self._saved_step // interval
        if due:
            self.save()
        if self._signal is not None:
            self.interrupted = signal.Signals(self._signal).name
            self._stop = True

    def _on_step(self) -> bool:
        return not self._stop

    def _on_training_end(self) -> None:
        try:
            finished = self.model.num_timesteps >= self.model._total_timesteps
            if (
                self.save_at_end
                and finished
                and not self._stop
                and self.model.num_timesteps != self._saved_step
            ):
                self._check_logged_losses()
                self.save()
        finally:
            self.release()

    # -------------------------------------------------------------- work
    def _apply_pending(self, pending: dict[str, Any]) -> None:
        self.model.action_noise = copy.deepcopy(pending["action_noise"])
        # time/time_elapsed and time/fps continue the run's (learn restarted SB3's clock)
        self.model.start_time -= int(pending.get("time_elapsed", 0.0) * 1e9)
        self.model._num_timesteps_at_start = 0
        saved = pending["callbacks"]
        stateful = [cb for cb in self._siblings if _callback_state(cb) is not None]
        for cb, state in zip(stateful, saved, strict=False):
            if type(cb).__name__ != state["class"]:
                warnings.warn(
                    f"callback {type(cb).__name__} does not match the checkpoint's "
                    f"{state['class']}; its schedule starts afresh",
                    CheckpointWarning,
                    stacklevel=2,
                )
                continue
            _set_callback_state(cb, state)

    def _check_logged_losses(self) -> None:
        values = getattr(self.model.logger, "name_to_value", {})
        for key, value in values.items():
            if "loss" in key and isinstance(value, (int, float)) and not math.isfinite(value):
                raise NonFiniteTrainingError(
                    key, float(value), int(self.model.num_timesteps)
                ).with_checkpoint(str(self.last_checkpoint) if self.last_checkpoint else None)

    def save(self) -> Path:
        """Write a checkpoint now (call it only at a rollout boundary)."""
        stateful = [cb for cb in self._siblings if _callback_state(cb) is not None]
        start = time.perf_counter()
        try:
            path = write_checkpoint(
                self.model,
                self.directory,
                keep=self.keep,
                callbacks=stateful,
                extra={"interval_steps": self.interval_steps, "keep": self.keep},
            )
        except NonFiniteTrainingError as exc:
            raise exc.with_checkpoint(
                str(self.last_checkpoint) if self.last_checkpoint else None
            ) from None
        self.write_seconds.append(time.perf_counter() - start)
        self.last_checkpoint = path
        self._saved_step = int(self.model.num_timesteps)
        if self.verbose:
            print(f"checkpoint {path} ({self.write_seconds[-1]:.2f} s)")
        return path
