"""Resume a run from its checkpoints: the same trajectory as if it had never stopped.

>>> from sb3_continuing import make_env
>>> from sb3_continuing.runs.resume import resume
>>> model = resume("runs/ckpt", env=make_env("ContinuingReacher-noreset"))  # doctest: +SKIP

:func:`load_checkpoint` rebuilds the model from the newest intact checkpoint
(:func:`~sb3_continuing.runs.checkpoint.latest_checkpoint`: a damaged one is skipped with a
warning that names the file), puts the replay buffer, the simulator state and the random
generators back, and never resets the environment: ``_last_obs`` is the observation the
checkpointed run was about to act on. :func:`resume` then calls ``learn`` up to the run's
recorded total with ``reset_num_timesteps=False`` (so learning-rate schedules and
``_current_progress_remaining`` continue) and a
:class:`~sb3_continuing.runs.checkpoint.CheckpointCallback` on the same folder, which also
restores the action noise and the other callbacks' schedules when ``learn`` starts.

:func:`~sb3_continuing.common.logs.open_logger` (also importable from here) reopens a run folder's
logs for appending: the CSV rows and TensorBoard events after the checkpoint's step (written
before the crash, then lost) are dropped, so the curves have no doubled steps.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import get_latest_run_id
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_continuing.common.logs import open_logger, trim_progress_csv
from sb3_continuing.common.monitor import ContinuingMonitor
from sb3_continuing.runs.checkpoint import PENDING, CheckpointCallback
from sb3_continuing.runs.checkpoint_format import (
    BUFFER_FILE,
    MODEL_FILE,
    STATE_FILE,
    _load,
    checkpoint_step,
    latest_checkpoint,
    verify_checkpoint,
)
from sb3_continuing.runs.checkpoint_state import restore_buffer, restore_state

__all__ = [
    "load_checkpoint",
    "open_logger",
    "resume",
    "resume_run",
    "run_dir_of",
    "trim_progress_csv",
]

_TRUSTED_PACKAGES = ("stable_baselines3", "sb3_contrib", "sb3_continuing")
_SAME = object()


def _algo_class(name: str) -> type[BaseAlgorithm]:
    module, _, qualname = name.rpartition(".")
    if module.split(".")[0] not in _TRUSTED_PACKAGES:
        raise ValueError(
            f"the checkpoint's algorithm {name!r} is not from {', '.join(_TRUSTED_PACKAGES)}; "
            "pass algo_class= explicitly"
        )
    cls = getattr(importlib.import_module(module), qualname)
    if not (isinstance(cls, type) and issubclass(cls, BaseAlgorithm)):
        raise TypeError(f"{name} is not an SB3 algorithm class")
    return cls


def _env_from_state(state: dict[str, Any]) -> gym.Env | VecEnv:
    """Rebuild the environment of a checkpoint from its recorded specs (or pickles)."""
    envs = state["envs"]
    if envs is None:
        raise ValueError("the checkpoint holds no environment: pass env=")
    fns: list[Callable[[], gym.Env]] = []
    for i, entry in enumerate(envs["sub_envs"]):
        if "pickled_env" not in entry and entry.get("spec") is None:
            raise ValueError(f"sub-environment {i} of the checkpoint has no spec: pass env=")
        fns.append(functools.partial(_sub_env_from, entry))
    return DummyVecEnv(fns)


def _sub_env_from(entry: dict[str, Any]) -> gym.Env:
    if "pickled_env" in entry:
        import cloudpickle

        env: gym.Env = cloudpickle.loads(entry["pickled_env"])
        return env
    layers = entry.get("env_state", {}).get("layers", [{}])
    monitor_class = ContinuingMonitor if layers[0].get("class") == "ContinuingMonitor" else Monitor
    return monitor_class(gym.make(entry["spec"]))


def load_checkpoint(
    path: str | Path,
    env: gym.Env | VecEnv | None = None,
    *,
    device: str = "auto",
    algo_class: type[BaseAlgorithm] | None = None,
) -> BaseAlgorithm:
    """The model of the newest intact checkpoint under ``path``, ready to continue learning.

    The environment is not reset: its simulator, task and generators are set to the saved
    state. Continue with ``model.learn(n, reset_num_timesteps=False, callback=CheckpointCallback(
    ...))`` (the callback restores the action noise and the callbacks' schedules), or use
    :func:`resume`.

    :param path: a checkpoint folder, a folder of checkpoints, or a run folder holding
        ``checkpoints/``.
    :param env: a fresh environment built like the saved one (a ``gym.Env`` or a
        ``DummyVecEnv``); ``None`` rebuilds it from the saved ``env.spec``.
    :param device: torch device for the model.
    :param algo_class: the algorithm class (default: the one recorded in the manifest).
    :raises FileNotFoundError: if ``path`` holds no checkpoint.
    :raises CorruptCheckpointError: if every checkpoint there is damaged.
    """
    checkpoint = latest_checkpoint(path)
    manifest = verify_checkpoint(checkpoint)
    cls = algo_class if algo_class is not None else _algo_class(manifest["algo"])
    state = _load(checkpoint / STATE_FILE)
    if env is None:
        env = _env_from_state(state)
    model = cls.load(checkpoint / MODEL_FILE, env=env, device=device, force_reset=False)
    buffer = _load(checkpoint / BUFFER_FILE)
    if buffer is not None:
        restore_buffer(model.replay_buffer, buffer)  # type: ignore[attr-defined]
    restore_state(model, state)  # environments, then the generators (last)
    PENDING[model] = {
        "checkpoint": str(checkpoint),
        "manifest": manifest,
        "action_noise": state["action_noise"],
        "callbacks": state["callbacks"],
        "time_elapsed": state.get("time_elapsed", 0.0),
    }
    return model


def resume(
    path: str | Path,
    env: gym.Env | VecEnv | None = None,
    *,
    total_timesteps: int | None = None,
    callback: BaseCallback | Sequence[BaseCallback] | None = None,
    interval_steps: Any = _SAME,
    keep: int | None = None,
    device: str = "auto",
    **learn_kwargs: Any,
) -> BaseAlgorithm:
    """Load the newest intact checkpoint under ``path`` and continue the run to its total.

    :param path: as for :func:`load_checkpoint`; new checkpoints go to the same folder.
    :param env: as for :func:`load_checkpoint`.
    :param total_timesteps: the run's total (default: the total of the interrupted ``learn``);
        a larger one extends the run (a learning-rate schedule then follows the new total).
    :param callback: the run's other callbacks, in the same order as before (their schedules
        are restored).
    :param interval_steps: steps between checkpoints (default: as before).
    :param keep: checkpoints to keep (default: as before).
    :param device: torch device.
    :param learn_kwargs: more arguments of ``learn`` (``progress_bar``, ``tb_log_name``...).
    :return: the model after learning (see ``CheckpointCallback.interrupted``).
    """
    model = load_checkpoint(path, env, device=device)
    pending = PENDING[model]
    extra = pending["manifest"].get("extra", {})
    interval = extra.get("interval_steps", 10_000) if interval_steps is _SAME else interval_steps
    checkpointer = CheckpointCallback(
        Path(pending["checkpoint"]).parent,
        interval_steps=interval,
        keep=keep if keep is not None else int(extra.get("keep", 2)),
    )
    total = int(model._total_timesteps if total_timesteps is None else total_timesteps)
    remaining = total - int(model.num_timesteps)
    if remaining <= 0:
        return model
    if model.tensorboard_log is not None and not model._custom_logger:
        name = learn_kwargs.get("tb_log_name")
        if name is None:
            name = inspect.signature(model.learn).parameters["tb_log_name"].default
        run_id = get_latest_run_id(model.tensorboard_log, name)
        if run_id > 0:
            formats = ["stdout", "csv", "tensorboard"] if model.verbose else ["csv", "tensorboard"]
            folder = os.path.join(model.tensorboard_log, f"{name}_{run_id}")
            model.set_logger(open_logger(folder, formats, resume_step=int(model.num_timesteps)))
    others: list[BaseCallback]
    if callback is None:
        others = []
    elif isinstance(callback, BaseCallback):
        others = [callback]
    else:
        others = list(callback)
    try:
        model.learn(
            remaining,
            callback=CallbackList([*others, checkpointer]),
            reset_num_timesteps=False,
            **learn_kwargs,
        )
    finally:  # the caller cannot reach this callback; SB3's SAC skips it on a raise
        checkpointer.release()
    return model


# ------------------------------------------------------------------------------ run folders
def run_dir_of(path: str | Path) -> Path:
    """The run folder of a ``--resume`` path: the run folder itself, its ``checkpoints``
    folder, or one checkpoint in it.

    :raises FileNotFoundError: if ``path`` does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"--resume: {path} does not exist")
    if checkpoint_step(path) is not None:
        path = path.parent
    if path.name == "checkpoints" and not (path / "config.yml").exists():
        path = path.parent
    return path


def resume_run(
    path: str | Path, env: gym.Env | VecEnv, log_formats: Sequence[str], device: str = "auto"
) -> tuple[BaseAlgorithm, Path, int | None]:
    """The model of a run folder's newest intact checkpoint, its logs reopened for appending.

    Used by ``python -m sb3_continuing.train --resume DIR``; new checkpoints go to the same
    ``DIR/checkpoints``.

    :param path: the run folder, its ``checkpoints`` folder or one checkpoint.
    :param env: a fresh environment built from the run's config.
    :param log_formats: SB3 logger formats of the run.
    :param device: torch device for the model.
    :return: ``(model, run_dir, interval_steps)``, the last the run's checkpoint interval.
    """
    model = load_checkpoint(path, env, device=device)
    pending = PENDING[model]
    checkpoint = Path(pending["checkpoint"])
    run_dir = checkpoint.parent.parent
    model.set_logger(open_logger(run_dir, log_formats, resume_step=int(model.num_timesteps)))
    interval = pending["manifest"].get("extra", {}).get("interval_steps")
    return model, run_dir, interval
