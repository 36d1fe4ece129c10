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
import fcntl
import functools
import hashlib
import importlib
import json
import math
import os
import platform
import random
import re
import shutil
import signal
import sys
import time
import warnings
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cloudpickle
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize

from sb3_continuing.common.callbacks import flat_callbacks
from sb3_continuing.common.nan_guard import NonFiniteTrainingError, check_finite

__all__ = [
    "FORMAT_VERSION",
    "CheckpointCallback",
    "CheckpointWarning",
    "CorruptCheckpointError",
    "capture_state",
    "latest_checkpoint",
    "list_checkpoints",
    "release_checkpointers",
    "restore_state",
    "verify_checkpoint",
    "write_checkpoint",
]

#: Version of the checkpoint layout.
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
MODEL_FILE = "model.zip"
BUFFER_FILE = "replay_buffer.pkl"
STATE_FILE = "state.pkl"
PREFIX = "step_"
_NAME = re.compile(rf"^{PREFIX}(\d+)$")
_FILES = (MODEL_FILE, BUFFER_FILE, STATE_FILE)


class CheckpointWarning(UserWarning):
    """A damaged checkpoint was skipped, or part of the state could not be saved."""


class CorruptCheckpointError(ValueError):
    """A checkpoint folder is damaged or partial (the message names the file)."""


# ------------------------------------------------------------------------------ files
def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def _dump(path: Path, obj: Any) -> None:
    with path.open("wb") as f:
        cloudpickle.dump(obj, f, protocol=5)


def _load(path: Path) -> Any:
    with path.open("rb") as f:
        return cloudpickle.load(f)


def checkpoint_step(path: str | Path) -> int | None:
    """The step of a checkpoint folder's name (``step_000000001000`` -> 1000), else None."""
    match = _NAME.match(Path(path).name)
    return int(match.group(1)) if match else None


def list_checkpoints(directory: str | Path) -> list[Path]:
    """Checkpoint folders of ``directory`` (complete or not), oldest first.

    :param directory: a folder written by :func:`write_checkpoint`.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [(checkpoint_step(p), p) for p in directory.iterdir() if p.is_dir()]
    return [p for step, p in sorted((s, p) for s, p in found if s is not None)]


def verify_checkpoint(path: str | Path) -> dict[str, Any]:
    """Check a checkpoint against its manifest and return the manifest.

    :param path: a checkpoint folder (``.../step_N``).
    :raises CorruptCheckpointError: naming the missing, truncated or altered file.
    """
    path = Path(path)
    manifest_path = path / MANIFEST
    if not manifest_path.is_file():
        raise CorruptCheckpointError(f"{manifest_path} is missing (partial checkpoint)")
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptCheckpointError(f"{manifest_path} is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict):
        raise CorruptCheckpointError(f"{manifest_path} has no 'files' table")
    if manifest.get("format") != FORMAT_VERSION:
        raise CorruptCheckpointError(
            f"{manifest_path} has format {manifest.get('format')!r}; this version reads "
            f"format {FORMAT_VERSION}"
        )
    for name in _FILES:
        entry = manifest["files"].get(name)
        file = path / name
        if entry is None:
            raise CorruptCheckpointError(f"{manifest_path} does not list {name}")
        if not file.is_file():
            raise CorruptCheckpointError(f"{file} is missing")
        size = file.stat().st_size
        if size != entry.get("bytes"):
            raise CorruptCheckpointError(
                f"{file} has {size} bytes, the manifest says {entry.get('bytes')} (truncated?)"
            )
        if _sha256(file) != entry.get("sha256"):
            raise CorruptCheckpointError(f"{file} does not match its SHA-256 (altered bytes)")
    return manifest


def latest_checkpoint(path: str | Path) -> Path:
    """The newest intact checkpoint under ``path``; damaged ones are skipped with a warning.

    :param path: a checkpoint folder (used as is, no fallback), a folder of checkpoints, or a
        run folder with a ``checkpoints`` sub-folder.
    :raises FileNotFoundError: if ``path`` does not exist or holds no checkpoint.
    :raises CorruptCheckpointError: if every checkpoint there is damaged.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint directory {path} does not exist")
    if checkpoint_step(path) is not None or (path / MANIFEST).exists():
        verify_checkpoint(path)
        return path
    directory = path
    if not list_checkpoints(directory) and (path / "checkpoints").is_dir():
        directory = path / "checkpoints"
    candidates = list_checkpoints(directory)
    if not candidates:
        raise FileNotFoundError(
            f"no checkpoint in {path} (expected folders named {PREFIX}<step> with a {MANIFEST})"
        )
    problems = []
    for candidate in reversed(candidates):
        try:
            verify_checkpoint(candidate)
        except CorruptCheckpointError as exc:
            problems.append(str(exc))
            warnings.warn(
                f"skipping damaged checkpoint {candidate.name}: {exc}",
                CheckpointWarning,
                stacklevel=2,
            )
            continue
        return candidate
    raise CorruptCheckpointError(f"every checkpoint in {directory} is damaged: {problems[0]}")


# ------------------------------------------------------------------------------ directory lock
_LOCKS: dict[str, int] = {}


def _lock_directory(directory: Path) -> None:
    """Hold an exclusive lock on ``directory`` for this process (released when it exits)."""
    key = str(directory.resolve())
    if key in _LOCKS:
        return
    fd = os.open(directory / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise ValueError(
            f"checkpoint directory {directory} is in use by another process (pid {owner}); "
            "one run per directory"
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, str(os.getpid()).encode(), 0)
    _LOCKS[key] = fd


def _unlock_directory(directory: Path) -> None:
    fd = _LOCKS.pop(str(directory.resolve()), None)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def release_checkpointers(callback: Any) -> None:
    """Call :meth:`CheckpointCallback.release` on every checkpoint callback in ``callback``
    (one callback, a list or a ``CallbackList``, nested ones included). ``ContinuingSAC.learn``
    does it whatever ends it (:func:`~sb3_continuing.common.callbacks.release_callbacks`); with
    SB3's own algorithms, call it in a ``finally``."""
    for cb in flat_callbacks(callback):
        if isinstance(cb, CheckpointCallback):
            cb.release()


# ------------------------------------------------------------------------------ replay buffer
def _rows(buffer: Any) -> int:
    size = int(buffer.buffer_size)
    # One row beyond pos: with optimize_memory_usage the next observation of the newest
    # transition lives there.
    return size if buffer.full else min(int(buffer.pos) + 1, size)


def _buffer_part(value: Any, size: int, n: int) -> Any:
    if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == size:
        return {"__rows__": np.ascontiguousarray(value[:n]), "shape": value.shape}
    if isinstance(value, th.Tensor) and value.ndim >= 1 and value.shape[0] == size:
        return {"__rows__": value[:n].detach().cpu().clone(), "shape": tuple(value.shape)}
    if isinstance(value, dict):
        return {"__dict__": {k: _buffer_part(v, size, n) for k, v in value.items()}}
    return {"__value__": value}


def buffer_state(buffer: Any) -> dict[str, Any]:
    """A replay buffer's attributes with only the filled rows of its arrays (picklable)."""
    size, n = int(buffer.buffer_size), _rows(buffer)
    return {
        "class": f"{type(buffer).__module__}.{type(buffer).__qualname__}",
        "rows": n,
        "attrs": {k: _buffer_part(v, size, n) for k, v in vars(buffer).items()},
    }


def _restore_part(current: Any, saved: dict[str, Any]) -> Any:
    if "__value__" in saved:
        return saved["__value__"]
    if "__dict__" in saved:
        current = current if isinstance(current, dict) else {}
        return {k: _restore_part(current.get(k), v) for k, v in saved["__dict__"].items()}
    rows = saved["__rows__"]
    shape = tuple(saved["shape"])
    if isinstance(rows, th.Tensor):
        if not (isinstance(current, th.Tensor) and tuple(current.shape) == shape):
            current = th.zeros(shape, dtype=rows.dtype)
        current[: rows.shape[0]] = rows.to(current.device)
        return current
    if not (isinstance(current, np.ndarray) and current.shape == shape):
        current = np.zeros(shape, dtype=rows.dtype)
    current[: rows.shape[0]] = rows
    return current


def _names_class(name: str, cls: type) -> bool:
    """Whether the dotted ``name`` (a checkpoint's record) is ``cls``, also under a module name
    that the class had before the package's rooms (``sb3_continuing.buffers``...)."""
    if name == f"{cls.__module__}.{cls.__qualname__}":
        return True
    module, _, qualname = name.rpartition(".")
    if module.split(".")[0] != "sb3_continuing":
        return False
    try:
        return getattr(importlib.import_module(module), qualname, None) is cls
    except ImportError:
        return False


def restore_buffer(buffer: Any, state: dict[str, Any]) -> None:
    """Put :func:`buffer_state` back into a replay buffer of the same class and size."""
    here = f"{type(buffer).__module__}.{type(buffer).__qualname__}"
    if not _names_class(state["class"], type(buffer)):
        raise ValueError(
            f"the checkpoint's replay buffer is a {state['class']}, the model's {here}"
        )
    for key, saved in state["attrs"].items():
        setattr(buffer, key, _restore_part(getattr(buffer, key, None), saved))


# ------------------------------------------------------------------------------ the state
def _rng_state(generator: np.random.Generator) -> dict[str, Any]:
    return copy.deepcopy(dict(generator.bit_generator.state))


def _rng_from(state: dict[str, Any]) -> np.random.Generator:
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = copy.deepcopy(state)
    return np.random.Generator(bit_generator)


def _vec_layers(venv: VecEnv) -> tuple[list[VecEnvWrapper], VecEnv]:
    layers = []
    while isinstance(venv, VecEnvWrapper):
        layers.append(venv)
        venv = venv.venv
    return layers, venv


_VEC_SKIP = {"venv", "class_attributes", "observation_space", "action_space", "render_mode"}


def _vec_layer_state(layer: VecEnvWrapper) -> dict[str, Any]:
    if isinstance(layer, VecNormalize):
        keys = ["obs_rms", "ret_rms", "returns", "old_obs", "old_reward", "training"]
        return {
            "class": "VecNormalize",
            "attrs": copy.deepcopy({k: getattr(layer, k) for k in keys}),
        }
    attrs = {k: v for k, v in vars(layer).items() if k not in _VEC_SKIP}
    try:
        return {"class": type(layer).__name__, "attrs": copy.deepcopy(attrs)}
    except Exception as exc:  # an unpicklable wrapper: say so, keep going
        warnings.warn(
            f"{type(layer).__name__} cannot be copied ({exc}); its state is not checkpointed",
            CheckpointWarning,
            stacklevel=3,
        )
        return {"class": type(layer).__name__, "attrs": {}}


_MONITOR_ATTRS = (
    "rewards",
    "needs_reset",
    "episode_returns",
    "episode_lengths",
    "episode_times",
    "total_steps",
    "current_reset_info",
)


def _outer_spec(env: Any) -> Any:
    """The ``EnvSpec`` that rebuilds the stack below SB3's ``Monitor`` (``None`` if unknown)."""
    from wrappers.state import wrapper_chain

    for layer in wrapper_chain(env):
        if not isinstance(layer, Monitor):
            try:
                return copy.deepcopy(layer.spec)
            except Exception:  # a wrapper that cannot describe itself
                return None
    return None


def _sub_env_state(env: Any) -> dict[str, Any]:
    from wrappers.state import get_env_state, wrapper_chain

    entry: dict[str, Any] = {}
    try:
        entry["env_state"] = get_env_state(env)
    except TypeError as exc:
        # Not a MuJoCo task and no get_sim_state(): a pure-Python env is pickled whole.
        try:
            entry["pickled_env"] = cloudpickle.dumps(env, protocol=5)
        except Exception as pickle_exc:
            raise TypeError(
                f"cannot checkpoint the environment {type(env).__name__}: {exc}; pickling it "
                f"failed too ({pickle_exc})"
            ) from None
        return entry
    entry["monitors"] = [
        copy.deepcopy({k: getattr(layer, k) for k in _MONITOR_ATTRS if hasattr(layer, k)})
        for layer in wrapper_chain(env)
        if isinstance(layer, Monitor)
    ]
    entry["spec"] = _outer_spec(env)
    return entry


#: Attributes saved for known callbacks that do not define ``get_checkpoint_state``.
CALLBACK_ATTRS: dict[str, tuple[str, ...]] = {
    "ContinuingMetricsCallback": ("metrics", "_last_dump"),
    "DeployedEvalCallback": ("_last_eval", "n_evaluations", "last_result"),
    "_WindowWatcher": ("_last_step",),
}


def _callback_state(callback: BaseCallback) -> dict[str, Any] | None:
    getter = getattr(callback, "get_checkpoint_state", None)
    if callable(getter):
        return {"protocol": copy.deepcopy(getter())}
    attrs = CALLBACK_ATTRS.get(type(callback).__name__)
    if attrs is None:
        return None
    return {
        "attrs": copy.deepcopy({a: getattr(callback, a) for a in attrs if hasattr(callback, a)})
    }


def _set_callback_state(callback: BaseCallback, state: dict[str, Any]) -> None:
    if "protocol" in state:
        callback.set_checkpoint_state(copy.deepcopy(state["protocol"]))  # type: ignore[attr-defined]
        return
    for key, value in state["attrs"].items():
        setattr(callback, key, copy.deepcopy(value))


def check_model_finite(model: BaseAlgorithm) -> None:
    """Raise :class:`NonFiniteTrainingError` if a parameter, ``r_bar`` or α is not finite."""
    step = int(model.num_timesteps)
    r_bar = getattr(model, "r_bar", None)
    if isinstance(r_bar, float):
        check_finite("r_bar", r_bar, step)
    for name, param in model.policy.named_parameters():
        if not bool(th.isfinite(param).all()):
            bad = param[~th.isfinite(param)].flatten()[0].item()
            raise NonFiniteTrainingError(f"parameter {name}", bad, step)
    log_ent_coef = getattr(model, "log_ent_coef", None)
    if isinstance(log_ent_coef, th.Tensor):
        check_finite("log_ent_coef", float(log_ent_coef.detach().sum()), step)


def capture_state(
    model: BaseAlgorithm, callbacks: list[BaseCallback] | None = None
) -> dict[str, Any]:
    """What a checkpoint needs beyond SB3's ``save``: generators, simulators, callbacks.

    :param model: the algorithm, at a rollout boundary.
    :param callbacks: the run's other callbacks (their schedules are saved).
    :raises TypeError: if the VecEnv is not a ``DummyVecEnv`` (other processes' simulators
        cannot be captured) or a sub-environment cannot be captured.
    """
    venv = model.get_env()
    envs: dict[str, Any] | None = None
    if venv is not None:
        layers, base = _vec_layers(venv)
        if not isinstance(base, DummyVecEnv):
            raise TypeError(
                f"checkpoints need a DummyVecEnv (the simulators live in this process), got "
                f"{type(base).__name__}"
            )
        envs = {
            "n_envs": base.num_envs,
            "layers": [_vec_layer_state(layer) for layer in layers],
            "sub_envs": [_sub_env_state(env) for env in base.envs],
            "seeds": list(base._seeds),
            "options": copy.deepcopy(base._options),
        }
    rng: dict[str, Any] = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),  # noqa: NPY002 (the legacy global one)
        "torch": th.get_rng_state(),
        "cuda": th.cuda.get_rng_state_all() if th.cuda.is_available() else None,
        "action_space": _rng_state(model.action_space.np_random),
    }
    callback_states: list[dict[str, Any]] = []
    for cb in callbacks or []:
        state = _callback_state(cb)
        if state is not None:
            callback_states.append(
                {"index": len(callback_states), "class": type(cb).__name__, **state}
            )
    return {
        "rng": rng,
        "envs": envs,
        "action_noise": copy.deepcopy(model.action_noise),
        "callbacks": callback_states,
        "total_timesteps": int(model._total_timesteps),
        # wall time of the run so far, so that time/time_elapsed goes on after a resume
        "time_elapsed": max(time.time_ns() - model.start_time, 0) / 1e9
        if model.start_time
        else 0.0,
    }


def _set_vec_layer(layer: VecEnvWrapper, state: dict[str, Any]) -> None:
    if type(layer).__name__ != state["class"]:
        raise ValueError(
            f"the VecEnv wrapper {type(layer).__name__} differs from the saved {state['class']}"
        )
    for key, value in state["attrs"].items():
        setattr(layer, key, copy.deepcopy(value))


def restore_state(model: BaseAlgorithm, state: dict[str, Any]) -> None:
    """Put :func:`capture_state`'s environments and generators back (generators last).

    Callback schedules and the action noise are restored by :class:`CheckpointCallback` when
    ``learn`` starts (``learn`` resets the noise and the callbacks set themselves up there).
    """
    from wrappers.state import set_env_state, wrapper_chain

    envs = state["envs"]
    venv = model.get_env()
    if envs is not None and venv is not None:
        layers, base = _vec_layers(venv)
        if not isinstance(base, DummyVecEnv) or base.num_envs != envs["n_envs"]:
            raise ValueError(
                f"the checkpoint holds {envs['n_envs']} environment(s) in a DummyVecEnv, the "
                f"given env is a {type(base).__name__} of {base.num_envs}"
            )
        if len(layers) != len(envs["layers"]):
            raise ValueError(
                f"the given VecEnv has wrappers {[type(x).__name__ for x in layers]}, the "
                f"checkpoint's had {[x['class'] for x in envs['layers']]}"
            )
        for layer, layer_state in zip(layers, envs["layers"], strict=True):
            _set_vec_layer(layer, layer_state)
        for i, entry in enumerate(envs["sub_envs"]):
            if "pickled_env" in entry:
                base.envs[i] = cloudpickle.loads(entry["pickled_env"])
                continue
            set_env_state(base.envs[i], entry["env_state"])
            monitors = [x for x in wrapper_chain(base.envs[i]) if isinstance(x, Monitor)]
            for monitor, saved in zip(monitors, entry["monitors"], strict=False):
                for key, value in saved.items():
                    setattr(monitor, key, copy.deepcopy(value))
        base._seeds = list(envs["seeds"])
        base._options = copy.deepcopy(envs["options"])
        # As in a fresh run, the model samples from the environment's own action space.
        model.action_space = venv.action_space
        model.observation_space = venv.observation_space
    rng = state["rng"]
    model.action_space._np_random = _rng_from(rng["action_space"])
    random.setstate(rng["python"])
    np.random.set_state(rng["numpy"])  # noqa: NPY002
    th.set_rng_state(rng["torch"])
    if rng["cuda"] is not None and th.cuda.is_available():
        if len(rng["cuda"]) == th.cuda.device_count():
            th.cuda.set_rng_state_all(rng["cuda"])
        else:
            warnings.warn(
                f"the checkpoint has {len(rng['cuda'])} CUDA generator states, this machine "
                f"{th.cuda.device_count()} GPUs: CUDA generators are not restored",
                CheckpointWarning,
                stacklevel=2,
            )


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
