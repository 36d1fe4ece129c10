"""What a config may set, and the checks of its keys and values.

Every key of a hyper-parameter entry that is not one of :data:`META_KEYS` must be a keyword of
the algorithm's ``__init__`` (checked with :func:`inspect.signature`, so a keyword added to
:class:`~sb3_continuing.ContinuingSAC` is accepted at once); numeric values are coerced and
range-checked (:func:`check_values`); classes (replay buffers, wrappers, callbacks) are looked
up by name in fixed tables or packages, and rl-zoo's environment keys (``n_envs``,
``normalize``, ``frame_stack``) are checked here. Problems are one-line
:class:`~sb3_continuing.runs.literal.ConfigError`.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import math
from collections.abc import Callable, Mapping
from typing import Any

from sb3_continuing.common.suggest import did_you_mean
from sb3_continuing.runs.literal import ConfigError, parse_literal, require_mapping

ALGOS: tuple[str, ...] = ("continuing_sac", "sac")


# ---------------------------------------------------------------- algorithms and keywords
def algo_class(algo: str) -> type:
    """The model class of an algorithm name (``continuing_sac`` or ``sac``)."""
    if algo == "continuing_sac":
        from sb3_continuing.sac.continuing_sac import ContinuingSAC

        return ContinuingSAC
    if algo == "sac":
        from stable_baselines3 import SAC

        return SAC
    raise ConfigError(f"unknown algo {algo!r}; accepted: {', '.join(ALGOS)}")


#: Keys of a hyper-parameter entry that are not model keywords (rl-zoo's, plus ours).
META_KEYS: frozenset[str] = frozenset(
    {
        "n_timesteps",
        "policy",
        "policy_kwargs",
        "env_wrapper",
        "callback",
        "env_kwargs",
        "preset",
        "n_envs",
        "normalize",
        "frame_stack",
    }
)
#: Model keywords the runner sets itself; a config may not set them.
RUNNER_KEYS: frozenset[str] = frozenset(
    {"self", "env", "tensorboard_log", "seed", "_init_setup_model"}
)
#: Keywords the episodic baseline takes although SB3's SAC does not: they go to
#: :class:`~sb3_continuing.common.step_metrics.ContinuingMetricsCallback`.
SAC_CALLBACK_KEYS: frozenset[str] = frozenset({"log_interval_steps"})


def model_keywords(algo: str) -> set[str]:
    """Keywords a config may set for ``algo`` (from the class's ``__init__`` signature)."""
    cls: Any = algo_class(algo)
    params = inspect.signature(cls.__init__).parameters
    names = {n for n, p in params.items() if p.kind is not inspect.Parameter.VAR_KEYWORD}
    if algo == "sac":
        names |= SAC_CALLBACK_KEYS
    return names - RUNNER_KEYS


def check_keys(entry: Mapping[str, Any], algo: str, where: str) -> None:
    """Raise :class:`ConfigError` naming the first key that is neither a meta key nor a keyword."""
    allowed = model_keywords(algo) | META_KEYS
    for key in entry:
        if key in RUNNER_KEYS - {"self", "_init_setup_model"}:
            raise ConfigError(f"{where}: key {key!r} is set by the runner, not by a config")
        if key not in allowed:
            hint = did_you_mean(key, allowed)
            raise ConfigError(f"{where}: unknown key {key!r} for algo {algo!r}{hint}")


def policy_keywords(algo: str, policy: str) -> set[str] | None:
    """Keywords of the policy class behind ``policy`` (None if unknown or it takes ``**kwargs``)."""
    cls: Any = algo_class(algo)
    policy_cls = getattr(cls, "policy_aliases", {}).get(policy)
    if policy_cls is None:
        return None
    params = inspect.signature(policy_cls.__init__).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return None
    return set(params) - {"self", "observation_space", "action_space", "lr_schedule"}


#: SB3's policy names, each for one kind of observation space (rl-zoo's choice for Dict spaces).
SPACE_POLICIES: tuple[str, ...] = ("MlpPolicy", "CnnPolicy", "MultiInputPolicy")


def policy_for_space(policy: str, observation_space: Any) -> str:
    """The SB3 policy name that fits an observation space, as the rl-zoo chooses it.

    ``Dict`` → ``MultiInputPolicy``; an image ``Box`` (SB3's ``is_image_space``: uint8, three
    dimensions) → ``CnnPolicy``; any other space → ``MlpPolicy``. A config's ``policy`` that
    fits is kept, one of :data:`SPACE_POLICIES` that does not is replaced (so the shared
    ``default:`` entry's ``MlpPolicy`` works for every task), and any other name is left alone.

    >>> from gymnasium import spaces
    >>> box = spaces.Box(-1, 1, (3,))
    >>> space = spaces.Dict({"observation": box, "desired_goal": box})
    >>> policy_for_space("MlpPolicy", space)
    'MultiInputPolicy'
    >>> policy_for_space("MlpPolicy", spaces.Box(-1, 1, (3,)))
    'MlpPolicy'

    :param policy: the config's policy name.
    :param observation_space: the task's observation space.
    """
    from gymnasium import spaces
    from stable_baselines3.common.preprocessing import is_image_space

    if policy not in SPACE_POLICIES:
        return policy
    if isinstance(observation_space, spaces.Dict):
        return "MultiInputPolicy"
    if is_image_space(observation_space, check_channels=False):
        return "CnnPolicy"
    return "MlpPolicy"


def check_policy_kwargs(
    policy_kwargs: Mapping[str, Any], algo: str, policy: str, where: str
) -> None:
    """Raise :class:`ConfigError` naming a ``policy_kwargs`` key the policy does not take."""
    allowed = policy_keywords(algo, policy)
    if allowed is None:
        return
    for key in policy_kwargs:
        if key not in allowed:
            hint = did_you_mean(key, allowed)
            raise ConfigError(f"{where}: unknown policy_kwargs key {key!r} for {policy}{hint}")


# Value checks: (predicate, description). Only numeric keys the user commonly sets.
_INT_KEYS = {
    "n_timesteps",
    "buffer_size",
    "batch_size",
    "learning_starts",
    "gradient_steps",
    "target_update_interval",
    "log_interval_steps",
    "n_steps",
    "policy_delay",
}
_POSITIVE = {
    "n_timesteps",
    "buffer_size",
    "batch_size",
    "learning_rate",
    "critic_learning_rate",
    "ent_coef_learning_rate",
    "r_bar_step_size",
    "log_interval_steps",
    "alpha_tilde",
    "tau",
    "gamma",
    "policy_delay",
}
_NON_NEGATIVE = {
    "learning_starts",
    "gradient_steps",
    "reward_action_penalty",
    "policy_action_penalty",
}
_AT_MOST_ONE = {"tau", "gamma", "r_bar_step_size"}


def check_number(key: str, value: Any, where: str) -> float | int:
    """``value`` as a finite number (an int for the integer keys); "1e6" strings are read too."""
    if isinstance(value, str):
        try:
            value = float(value)  # PyYAML reads "1e6" as a string (YAML 1.1)
        except ValueError:
            raise ConfigError(f"{where}: {key} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: {key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: {key} must be finite, got {value!r}")
    if key in _INT_KEYS:
        if float(value) != int(value):
            raise ConfigError(f"{where}: {key} must be an integer, got {value!r}")
        return int(value)
    return value


def check_values(kwargs: dict[str, Any], where: str) -> dict[str, Any]:
    """Coerce and range-check the numeric keys; returns a copy with ints where ints belong."""
    out = dict(kwargs)
    for key, value in kwargs.items():
        if key not in _INT_KEYS | _POSITIVE | _NON_NEGATIVE:
            continue
        if key == "learning_rate" and isinstance(value, str) and value.startswith("lin_"):
            check_number(key, value[4:], where)
            continue
        number = check_number(key, value, where)
        out[key] = number
        if key in _POSITIVE and number <= 0:
            raise ConfigError(f"{where}: {key} must be > 0, got {value!r}")
        if key in _NON_NEGATIVE and number < 0:
            raise ConfigError(f"{where}: {key} must be >= 0, got {value!r}")
        if key in _AT_MOST_ONE and number > 1:
            raise ConfigError(f"{where}: {key} must be in (0, 1], got {value!r}")
    return out


def replay_buffer_classes() -> dict[str, type]:
    """The replay buffers a config may name in ``replay_buffer_class`` (rl-zoo's
    ``replay_buffer_class: HerReplayBuffer``), by class name (the full dotted name that
    :func:`~sb3_continuing.runs.literal.to_data` writes is accepted too)."""
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.buffers import (
        DictReplayBuffer,
        NStepReplayBuffer,
        ReplayBuffer,
    )

    from sb3_continuing.common.buffers import CompactReplayBuffer

    classes = [ReplayBuffer, DictReplayBuffer, NStepReplayBuffer, HerReplayBuffer]
    return {cls.__name__: cls for cls in [*classes, CompactReplayBuffer]}


def replay_buffer_class(name: str, where: str = "replay_buffer_class") -> type:
    """The replay buffer class of a config's ``replay_buffer_class`` name.

    >>> replay_buffer_class("HerReplayBuffer").__name__
    'HerReplayBuffer'

    :param name: a key of :func:`replay_buffer_classes`.
    :param where: file and key, for the error message.
    :raises ConfigError: for any other name, listing the accepted ones.
    """
    classes = replay_buffer_classes()
    dotted = {f"{c.__module__}.{c.__qualname__}": c for c in classes.values()}
    if name in dotted:
        return dotted[name]
    if isinstance(name, str) and name.startswith("sb3_continuing.") and name not in classes:
        # a name from before the package's rooms (sb3_continuing.buffers.CompactReplayBuffer)
        module, _, qualname = name.rpartition(".")
        with contextlib.suppress(ImportError):
            found: Any = getattr(importlib.import_module(module), qualname, None)
            if found in classes.values():
                return found
    if name not in classes:
        raise ConfigError(
            f"{where}: unknown replay buffer {name!r}; accepted: {', '.join(sorted(classes))}"
        )
    return classes[name]


def parse_replay_buffer_kwargs(value: Any, where: str = "replay_buffer_kwargs") -> dict[str, Any]:
    """``replay_buffer_kwargs`` from a YAML mapping or a literal string such as
    ``"dict(n_sampled_goal=4, goal_selection_strategy='future')"`` (rl-zoo's form)."""
    if value is None:
        return {}
    if isinstance(value, str):
        value = parse_literal(value, where)
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: replay_buffer_kwargs must be a mapping, got {value!r}")
    return {str(k): v for k, v in value.items()}


def linear_schedule(initial_value: float) -> Callable[[float], float]:
    """rl-zoo's ``lin_X`` learning rate: ``X`` times the remaining progress (1 → 0)."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial_value

    return schedule


# ------------------------------------------------------------- wrappers and callbacks by name
#: Modules a config may name wrappers and callbacks from (importing is not evaluating code,
#: but it stays within the packages a run needs).
IMPORTABLE_PREFIXES: tuple[str, ...] = (
    "wrappers.",
    "sb3_continuing.",
    "gymnasium.wrappers.",
    "stable_baselines3.common.",
)


def import_by_name(name: str, where: str) -> Any:
    """Import ``package.module.Name`` from :data:`IMPORTABLE_PREFIXES`."""
    if not isinstance(name, str) or not name.startswith(IMPORTABLE_PREFIXES) or "." not in name:
        raise ConfigError(
            f"{where}: {name!r} is not importable from a config; accepted: dotted names under "
            + ", ".join(p.rstrip(".") for p in IMPORTABLE_PREFIXES)
        )
    module_name, _, attr = name.rpartition(".")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"{where}: cannot import {name!r}: {exc}") from None


def parse_class_specs(value: Any, where: str) -> list[tuple[str, dict[str, Any]]]:
    """rl-zoo's ``env_wrapper`` / ``callback`` forms as ``[(dotted_name, kwargs), ...]``.

    Accepted: a name, a list of names, ``{name: kwargs}``, or a list mixing both.
    """
    if value is None:
        return []
    items = value if isinstance(value, list) else [value]
    specs: list[tuple[str, dict[str, Any]]] = []
    for item in items:
        if isinstance(item, str):
            specs.append((item, {}))
        elif isinstance(item, Mapping) and len(item) == 1:
            ((name, kwargs),) = item.items()
            specs.append((str(name), require_mapping(kwargs, f"{where}.{name}")))
        else:
            raise ConfigError(f"{where}: expected a class name or {{name: kwargs}}, got {item!r}")
    for name, _ in specs:
        import_by_name(name, where)
    return specs


# ------------------------------------------------------- rl-zoo's environment keys (VecEnv)
def check_n_envs(value: Any, where: str) -> None:
    """rl-zoo's ``n_envs``: only 1 is accepted (continuing SAC trains on one environment).

    :raises ConfigError: for any other value, saying what to use instead.
    """
    if value is None or (isinstance(value, int) and not isinstance(value, bool) and value == 1):
        return
    raise ConfigError(
        f"{where}: n_envs must be 1, got {value!r}: a run steps one environment (its step "
        "logging, reset counts and checkpoints follow one embodiment); run several seeds side "
        "by side with python -m sb3_continuing.sweep --n-jobs K"
    )


def _vec_normalize_keywords() -> list[str]:
    from stable_baselines3.common.vec_env import VecNormalize

    params = inspect.signature(VecNormalize.__init__).parameters
    return [n for n in params if n not in ("self", "venv")]


def parse_normalize(value: Any, where: str) -> dict[str, Any] | None:
    """rl-zoo's ``normalize``: ``true``, ``false``, or VecNormalize keywords (mapping or string).

    >>> parse_normalize("{'norm_obs': True, 'norm_reward': False}", "-params")
    {'norm_obs': True, 'norm_reward': False}
    >>> parse_normalize(True, "-params"), parse_normalize(False, "-params")
    ({}, None)

    :param value: the key's value.
    :param where: file and entry, for the error message.
    :return: keyword arguments of SB3's ``VecNormalize`` (``{}``: its defaults), or None (off).
    :raises ConfigError: for another value or an unknown keyword (with a suggestion).
    """
    if isinstance(value, str):
        value = parse_literal(value, where)
    if value is None or value is False:
        return None
    if value is True:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"{where}: normalize must be true, false or a mapping of VecNormalize keywords, "
            f"got {value!r}"
        )
    accepted = _vec_normalize_keywords()
    for key in value:
        if key not in accepted:
            raise ConfigError(
                f"{where}: unknown normalize keyword {key!r}{did_you_mean(str(key), accepted)}; "
                f"accepted: {', '.join(accepted)}"
            )
    return {str(k): v for k, v in value.items()}


def parse_frame_stack(value: Any, where: str) -> int | None:
    """rl-zoo's ``frame_stack``: the number of stacked observations (SB3's ``VecFrameStack``).

    :raises ConfigError: unless ``value`` is None, false or a positive int.
    """
    if value is None or value is False:
        return None
    if isinstance(value, int) and not isinstance(value, bool) and value >= 1:
        return value
    raise ConfigError(f"{where}: frame_stack must be a positive int, got {value!r}")


def env_keys(merged: dict[str, Any], where: str) -> tuple[dict[str, Any] | None, int | None]:
    """Pop and check ``n_envs``, ``normalize`` and ``frame_stack`` of a merged entry."""
    check_n_envs(merged.pop("n_envs", None), where)
    normalize = parse_normalize(merged.pop("normalize", None), where)
    frame_stack = parse_frame_stack(merged.pop("frame_stack", None), where)
    if normalize is not None and frame_stack is not None:
        raise ConfigError(
            f"{where}: normalize and frame_stack cannot be combined: SB3's off-policy "
            "algorithms store VecNormalize's original observations, which are below the stack"
        )
    if normalize is not None and "gamma" not in normalize and "gamma" in merged:
        normalize["gamma"] = merged["gamma"]  # as the rl-zoo: the return's discount
    return normalize, frame_stack
