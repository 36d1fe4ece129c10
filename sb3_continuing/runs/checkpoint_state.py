"""What a checkpoint saves beyond SB3's ``save``, and putting it back.

The replay buffer with only its filled rows (:func:`buffer_state`, :func:`restore_buffer`), and
``state.pkl`` (:func:`capture_state`, :func:`restore_state`): the random generators (python,
numpy, torch CPU and CUDA, the action space's), each simulator's state through
:func:`wrappers.state.get_env_state`, the ``Monitor``'s episode accumulators, ``VecNormalize``
statistics, the action noise and the other callbacks' schedules. The folder and its files are
:mod:`sb3_continuing.runs.checkpoint_format`; writing them is
:func:`sb3_continuing.runs.checkpoint.write_checkpoint`.
"""

from __future__ import annotations

import copy
import importlib
import random
import time
import warnings
from typing import Any

import cloudpickle
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize

from sb3_continuing.common.nan_guard import NonFiniteTrainingError, check_finite
from sb3_continuing.runs.checkpoint_format import CheckpointWarning

__all__ = [
    "buffer_state",
    "capture_state",
    "check_model_finite",
    "restore_buffer",
    "restore_state",
]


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
