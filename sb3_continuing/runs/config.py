"""Experiments as data: rl-zoo style YAML read safely and turned into model keyword arguments.

Two kinds of file live under ``zoo_configs/``:

**Hyper-parameter files** (``continuing_sac.yml``, ``sac.yml``), in rl-zoo's format: one entry
per task name plus a ``default:`` entry (used for tasks without their own), YAML anchors for
shared settings, and the zoo's keys ``n_timesteps``, ``policy``, ``policy_kwargs``,
``env_wrapper``, ``callback``, ``normalize`` (SB3's ``VecNormalize``), ``frame_stack`` (SB3's
``VecFrameStack``) and ``n_envs`` (1 only), plus ``env_kwargs`` (passed to
:func:`~wrappers.make_env`) and ``preset``. Every other key must be a keyword of the
algorithm's ``__init__`` (checked with :func:`inspect.signature`, so a keyword added to
:class:`~sb3_continuing.ContinuingSAC` is accepted at once). A top-level ``presets:``
mapping names hyper-parameter sets; an entry's values are laid over its preset, so the merge
order is ``presets[preset] <- default <- task entry <- -params``. Top-level keys that start
with ``_`` only hold anchors and are ignored.

**Experiment files** (``zoo_configs/experiments/*.yml``), one per figure of the paper, see
:func:`load_experiment`.

Nothing is evaluated: files are read with :func:`yaml.safe_load`; a ``policy_kwargs`` string
such as ``"dict(net_arch=[256, 256], activation_fn=nn.ReLU)"`` is parsed with :mod:`ast` into
literals, and names go through :data:`NAME_TABLE` (activation functions, norms, optimizers).
Anything else (a call other than ``dict``, an attribute that is not in the table, an operator)
is refused with a one-line :class:`ConfigError` naming the file.

>>> kwargs = parse_policy_kwargs("dict(net_arch=[32, 32], activation_fn=nn.Tanh)")
>>> kwargs["net_arch"], kwargs["activation_fn"].__name__
([32, 32], 'Tanh')
"""

from __future__ import annotations

import ast
import contextlib
import copy
import importlib
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from torch import nn, optim

from sb3_continuing.common.suggest import did_you_mean

#: Folder of the shipped configs (``zoo_configs/`` at the repository root).
ZOO_CONFIGS = Path(__file__).resolve().parents[2] / "zoo_configs"
EXPERIMENTS_DIR = ZOO_CONFIGS / "experiments"
ALGOS: tuple[str, ...] = ("continuing_sac", "sac")
BUDGETS: tuple[str, ...] = ("smoke", "short", "medium", "paper")
#: budgets an experiment file may leave out (the others fall back on the file's top level)
OPTIONAL_BUDGETS: tuple[str, ...] = ("medium",)


class ConfigError(ValueError):
    """A config that cannot be used; the message is one line and names the file and the key."""


# ----------------------------------------------------------------------------- name table
def _names(module_prefixes: tuple[str, ...], classes: list[type]) -> dict[str, type]:
    table: dict[str, type] = {}
    for cls in classes:
        for prefix in module_prefixes:
            table[f"{prefix}{cls.__name__}"] = cls
    return table


_ACTIVATIONS: list[type] = [
    nn.ReLU,
    nn.Tanh,
    nn.ELU,
    nn.LeakyReLU,
    nn.SiLU,
    nn.GELU,
    nn.Sigmoid,
    nn.Softplus,
    nn.Mish,
    nn.Identity,
]
_NORMS: list[type] = [nn.LayerNorm, nn.BatchNorm1d, nn.RMSNorm]
_OPTIMIZERS: list[type] = [optim.Adam, optim.AdamW, optim.SGD, optim.RMSprop]

#: Names a config may use for classes (activation functions, norms, optimizers). The bare class
#: name (``ReLU``) is accepted inside a ``policy_kwargs`` expression and for class-valued keys.
NAME_TABLE: dict[str, type] = {
    **_names(("nn.", "th.nn.", "torch.nn.", ""), _ACTIVATIONS + _NORMS),
    **_names(("optim.", "th.optim.", "torch.optim.", ""), _OPTIMIZERS),
}
#: Canonical name written back to ``config.yml`` for each class.
CANONICAL_NAME: dict[type, str] = {
    **{cls: f"nn.{cls.__name__}" for cls in _ACTIVATIONS + _NORMS},
    **{cls: f"th.optim.{cls.__name__}" for cls in _OPTIMIZERS},
}
#: ``policy_kwargs`` keys whose value is a class; a string value there must be in the table.
CLASS_KEYS: frozenset[str] = frozenset({"activation_fn", "optimizer_class", "norm_class"})
_DOTTED_PREFIXES = ("nn.", "th.nn.", "torch.nn.", "optim.", "th.optim.", "torch.optim.")


def _accepted_names() -> str:
    return ", ".join(sorted(n for n in NAME_TABLE if n.startswith(("nn.", "th.optim."))))


# ------------------------------------------------------------------- literal parsing (no eval)
def parse_literal(text: str, where: str = "<string>") -> Any:
    """Parse a Python literal expression without evaluating it.

    Accepted: numbers, strings, ``True``/``False``/``None``, lists, tuples, dicts,
    ``dict(key=value, ...)``, unary minus, and names of :data:`NAME_TABLE`.

    >>> parse_literal("dict(net_arch=dict(pi=[64], qf=[64, 64]), log_std_init=-3)")
    {'net_arch': {'pi': [64], 'qf': [64, 64]}, 'log_std_init': -3}

    :param text: the expression.
    :param where: file and key, for the error message.
    :raises ConfigError: for anything that is not a literal.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{where}: cannot parse {text!r}: {exc.msg}") from None
    return _literal(tree.body, text, where)


def _literal(node: ast.AST, text: str, where: str) -> Any:
    if isinstance(node, ast.Constant) and isinstance(
        node.value, (int, float, str, bool, type(None))
    ):
        return node.value
    if isinstance(node, ast.List | ast.Tuple):
        return [_literal(e, text, where) for e in node.elts]
    if isinstance(node, ast.Dict):
        out = {}
        for k, v in zip(node.keys, node.values, strict=False):
            if k is None:
                break
            out[_literal(k, text, where)] = _literal(v, text, where)
        else:
            return out
    if (
        isinstance(node, ast.UnaryOp)
        and isinstance(node.op, ast.USub | ast.UAdd)
        and isinstance(node.operand, ast.Constant)
        and isinstance(node.operand.value, int | float)
        and not isinstance(node.operand.value, bool)
    ):
        value = node.operand.value
        return -value if isinstance(node.op, ast.USub) else value
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "dict"
        and not node.args
        and all(kw.arg is not None for kw in node.keywords)
    ):
        return {str(kw.arg): _literal(kw.value, text, where) for kw in node.keywords}
    if isinstance(node, ast.Name | ast.Attribute):
        name = ast.unparse(node)
        if name in NAME_TABLE:
            return NAME_TABLE[name]
        raise ConfigError(
            f"{where}: unknown name {name!r} in {text!r}; accepted names: {_accepted_names()}"
        )
    raise ConfigError(
        f"{where}: {ast.unparse(node)!r} in {text!r} is not a literal; configs are data, not code "
        "(accepted: numbers, strings, lists, dicts, dict(...), and names such as nn.ReLU)"
    )


def parse_policy_kwargs(value: Any, where: str = "policy_kwargs") -> dict[str, Any]:
    """``policy_kwargs`` from a YAML mapping or a literal string, with classes resolved.

    :param value: a mapping, or a string such as ``"dict(net_arch=[256, 256])"``.
    :param where: file and key, for error messages.
    :raises ConfigError: for code, unknown names, or a value that is not a mapping.
    """
    if value is None:
        return {}
    if isinstance(value, str):
        value = parse_literal(value, where)
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: policy_kwargs must be a mapping, got {value!r}")
    return {str(k): _resolve_classes(str(k), v, where) for k, v in value.items()}


def _resolve_classes(key: str, value: Any, where: str) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _resolve_classes(str(k), v, where) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_resolve_classes(key, v, where) for v in value]
    if isinstance(value, str) and (key in CLASS_KEYS or value.startswith(_DOTTED_PREFIXES)):
        if value in NAME_TABLE:
            return NAME_TABLE[value]
        if key in CLASS_KEYS:
            raise ConfigError(
                f"{where}: unknown {key} {value!r}; accepted names: {_accepted_names()}"
            )
        if value.startswith(_DOTTED_PREFIXES):
            raise ConfigError(
                f"{where}: unknown name {value!r} in {key}; accepted names: {_accepted_names()}"
            )
    return value


def to_data(value: Any) -> Any:
    """Classes back to their canonical names, so a resolved config can be written as YAML."""
    if isinstance(value, Mapping):
        return {str(k): to_data(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_data(v) for v in value]
    if isinstance(value, type):
        if value in CANONICAL_NAME:
            return CANONICAL_NAME[value]
        return f"{value.__module__}.{value.__qualname__}"
    return value


# ------------------------------------------------------------------------- YAML reading
def load_yaml(path: str | Path) -> Any:
    """Read a YAML file with the safe loader; errors are one-line :class:`ConfigError`.

    :param path: the file.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        with path.open() as f:
            return yaml.safe_load(f)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        pos = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = exc.problem or exc.context or "malformed YAML"
        raise ConfigError(f"{path}{pos}: malformed YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: malformed YAML: {str(exc).splitlines()[0]}") from None


def _require_mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__} {value!r}")
    return {str(k): v for k, v in value.items()}


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` laid on ``base``; nested mappings (``policy_kwargs``...) are merged key by key."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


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


def _number(key: str, value: Any, where: str) -> float | int:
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
            _number(key, value[4:], where)
            continue
        number = _number(key, value, where)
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
    :func:`to_data` writes is accepted too)."""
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
            found = getattr(importlib.import_module(module), qualname, None)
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
            specs.append((str(name), _require_mapping(kwargs, f"{where}.{name}")))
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


def _env_keys(merged: dict[str, Any], where: str) -> tuple[dict[str, Any] | None, int | None]:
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


# ------------------------------------------------------------------ the resolved run config
@dataclass
class RunConfig:
    """Everything one run needs, as data (YAML-dumpable) plus :meth:`model_kwargs`.

    :param algo: ``continuing_sac`` or ``sac``.
    :param env: task name for :func:`~wrappers.make_env`.
    :param n_timesteps: steps to train.
    :param seed: the run's seed.
    :param policy: policy name (``MlpPolicy``...).
    :param hyperparams: model keywords in data form (classes as names).
    :param env_kwargs: keywords of :func:`~wrappers.make_env`.
    :param env_wrapper: ``[(dotted_name, kwargs), ...]``.
    :param callback: ``[(dotted_name, kwargs), ...]``.
    :param preset: preset name, if any.
    :param source: the hyper-parameter file.
    :param extra: free-form values recorded with the run (experiment, setting...).
    :param normalize: keywords of SB3's ``VecNormalize`` around the task (rl-zoo's
        ``normalize``), or None.
    :param frame_stack: observations stacked by SB3's ``VecFrameStack`` (rl-zoo's
        ``frame_stack``), or None.
    """

    algo: str
    env: str
    n_timesteps: int
    seed: int | None = None
    policy: str = "MlpPolicy"
    hyperparams: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    env_wrapper: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    callback: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    preset: str | None = None
    source: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    normalize: dict[str, Any] | None = None
    frame_stack: int | None = None

    def model_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the model class, with classes and schedules resolved."""
        kwargs = copy.deepcopy(self.hyperparams)
        if self.algo == "sac":
            for key in SAC_CALLBACK_KEYS:
                kwargs.pop(key, None)
        if "policy_kwargs" in kwargs:
            kwargs["policy_kwargs"] = parse_policy_kwargs(
                kwargs["policy_kwargs"], f"{self.source}: policy_kwargs"
            )
        lr = kwargs.get("learning_rate")
        if isinstance(lr, str) and lr.startswith("lin_"):
            kwargs["learning_rate"] = linear_schedule(float(lr[4:]))
        if isinstance(kwargs.get("train_freq"), list):
            kwargs["train_freq"] = tuple(kwargs["train_freq"])
        if isinstance(kwargs.get("replay_buffer_class"), str):
            kwargs["replay_buffer_class"] = replay_buffer_class(
                kwargs["replay_buffer_class"], f"{self.source}: replay_buffer_class"
            )
        if "replay_buffer_kwargs" in kwargs:
            kwargs["replay_buffer_kwargs"] = parse_replay_buffer_kwargs(
                kwargs["replay_buffer_kwargs"], f"{self.source}: replay_buffer_kwargs"
            )
        return kwargs

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as plain data (what ``config.yml`` of a run holds)."""
        return {
            "algo": self.algo,
            "env": self.env,
            "n_timesteps": self.n_timesteps,
            "seed": self.seed,
            "policy": self.policy,
            "preset": self.preset,
            "source": self.source,
            "hyperparams": to_data(self.hyperparams),
            "env_kwargs": to_data(self.env_kwargs),
            "env_wrapper": [{n: k} for n, k in self.env_wrapper],
            "callback": [{n: k} for n, k in self.callback],
            "normalize": to_data(self.normalize),
            "frame_stack": self.frame_stack,
            "extra": to_data(self.extra),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "config.yml") -> RunConfig:
        """Inverse of :meth:`to_dict` (validates again)."""
        data = _require_mapping(data, where)
        algo = str(data.get("algo", "continuing_sac"))
        hyper = _require_mapping(data.get("hyperparams"), f"{where}: hyperparams")
        check_keys(hyper, algo, f"{where}: hyperparams")
        cfg = cls(
            algo=algo,
            env=str(data["env"]),
            n_timesteps=int(_number("n_timesteps", data["n_timesteps"], where)),
            seed=None if data.get("seed") is None else int(data["seed"]),
            policy=str(data.get("policy", "MlpPolicy")),
            hyperparams=check_values(hyper, where),
            env_kwargs=_require_mapping(data.get("env_kwargs"), f"{where}: env_kwargs"),
            env_wrapper=parse_class_specs(data.get("env_wrapper"), f"{where}: env_wrapper"),
            callback=parse_class_specs(data.get("callback"), f"{where}: callback"),
            preset=data.get("preset"),
            source=str(data.get("source", where)),
            extra=_require_mapping(data.get("extra"), f"{where}: extra"),
        )
        cfg.normalize, cfg.frame_stack = _env_keys(
            {"normalize": data.get("normalize"), "frame_stack": data.get("frame_stack")}, where
        )
        cfg.model_kwargs()  # parse policy_kwargs now, so errors show at load time
        return cfg


def _normalize_policy_kwargs(layer: dict[str, Any], where: str) -> dict[str, Any]:
    """A layer with its ``policy_kwargs`` as a data mapping, so that layers merge key by key."""
    if "policy_kwargs" in layer:
        layer = dict(layer)
        layer["policy_kwargs"] = to_data(
            parse_policy_kwargs(layer["policy_kwargs"], f"{where}.policy_kwargs")
        )
    return layer


def shipped_path(path: str | Path) -> Path:
    """``path`` itself, or, if a relative path such as ``zoo_configs/sac.yml`` is not there, the
    shipped file it names (so the README's commands work outside a checkout, after a wheel
    install).

    :param path: a config path as given on a command line.
    """
    path = Path(path)
    if not path.exists() and not path.is_absolute():
        for base in (ZOO_CONFIGS.parent, ZOO_CONFIGS):
            if (base / path).is_file():
                return base / path
    return path


def default_conf_file(algo: str) -> Path:
    """``zoo_configs/{algo}.yml``."""
    return ZOO_CONFIGS / f"{algo}.yml"


def parse_hyperparams_overrides(items: list[str] | None, where: str = "-params") -> dict[str, Any]:
    """rl-zoo's ``-params key:value ...`` with values parsed as literals (never evaluated).

    >>> parse_hyperparams_overrides(["learning_starts:50", "policy_kwargs:dict(net_arch=[32])"])
    {'learning_starts': 50, 'policy_kwargs': {'net_arch': [32]}}
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition(":")
        if not sep or not key:
            raise ConfigError(f"{where}: expected key:value, got {item!r}")
        try:
            value = parse_literal(text, f"{where} {key}")
        except ConfigError:
            value = text  # a bare word such as `auto` or `MlpPolicy` is a string
        if key == "policy_kwargs" and isinstance(value, Mapping):
            value = to_data(value)
        out[key] = value
    return out


def load_run_config(
    env: str,
    conf_file: str | Path | None = None,
    algo: str = "continuing_sac",
    *,
    preset: str | None = None,
    hyperparams: Mapping[str, Any] | None = None,
    n_timesteps: int | None = None,
    seed: int | None = None,
    extra: Mapping[str, Any] | None = None,
    overrides_where: str = "-params",
    replace_policy_kwargs: bool = False,
) -> RunConfig:
    """Resolve the config of one run from a hyper-parameter file.

    >>> cfg = load_run_config("ContinuingReacher-noreset", algo="continuing_sac", preset="paper")
    >>> cfg.hyperparams["critic_learning_rate"], cfg.hyperparams["batch_size"]
    (0.0001, 256)

    :param env: task name (its entry, else ``default``, is used).
    :param conf_file: hyper-parameter file; ``zoo_configs/{algo}.yml`` if None.
    :param algo: ``continuing_sac`` or ``sac``.
    :param preset: overrides the entry's ``preset`` key.
    :param hyperparams: overrides laid on last (rl-zoo's ``-params``).
    :param n_timesteps: overrides the entry's ``n_timesteps``.
    :param seed: recorded in the config.
    :param extra: recorded with the run.
    :param overrides_where: where ``hyperparams`` come from, for error messages (a bad value
        there is blamed on it, not on the file).
    :param replace_policy_kwargs: a ``policy_kwargs`` in ``hyperparams`` replaces the file's
        and preset's as a whole (rl-zoo's ``-params``; the training command's choice), instead
        of being merged into them key by key (what experiment switches such as ``net_norm``
        need).
    :raises ConfigError: naming the file and key of any problem.
    """
    if algo not in ALGOS:
        raise ConfigError(f"unknown algo {algo!r}; accepted: {', '.join(ALGOS)}")
    path = shipped_path(conf_file) if conf_file is not None else default_conf_file(algo)
    where = str(path)
    data = _require_mapping(load_yaml(path), where)
    presets = _require_mapping(data.pop("presets", None), f"{where}: presets")
    for name, values in presets.items():
        presets[name] = _require_mapping(values, f"{where}: presets.{name}")
        check_keys(presets[name], algo, f"{where}: presets.{name}")
        presets[name] = _normalize_policy_kwargs(presets[name], f"{where}: presets.{name}")
    entries = {k: v for k, v in data.items() if not k.startswith("_")}
    if env in entries:
        entry_key = env
    elif "default" in entries:
        entry_key = "default"
    else:
        raise ConfigError(f"{where}: no entry for task {env!r} and no 'default' entry")
    entry = _require_mapping(entries.get("default"), f"{where}: default")
    check_keys(entry, algo, f"{where}: default")
    entry = _normalize_policy_kwargs(entry, f"{where}: default")
    if entry_key != "default":
        own = _require_mapping(entries[entry_key], f"{where}: {entry_key}")
        check_keys(own, algo, f"{where}: {entry_key}")
        entry = deep_merge(entry, _normalize_policy_kwargs(own, f"{where}: {entry_key}"))
    overrides = dict(hyperparams or {})
    check_keys(overrides, algo, overrides_where)
    overrides = check_values(_normalize_policy_kwargs(overrides, overrides_where), overrides_where)
    _env_keys(dict(overrides), overrides_where)  # a bad n_envs/normalize there is blamed on it
    chosen = preset if preset is not None else entry.get("preset")
    base: dict[str, Any] = {}
    if chosen is not None:
        if chosen not in presets:
            raise ConfigError(
                f"{where}: unknown preset {chosen!r}; accepted: {', '.join(presets) or 'none'}"
            )
        base = presets[chosen]
    merged = deep_merge(base, entry)
    if replace_policy_kwargs and "policy_kwargs" in overrides:
        merged.pop("policy_kwargs", None)
    merged = deep_merge(merged, overrides)
    merged.pop("preset", None)
    if n_timesteps is not None:
        merged["n_timesteps"] = n_timesteps
    if "n_timesteps" not in merged:
        raise ConfigError(f"{where}: entry {entry_key!r} has no n_timesteps and none was given")
    merged = check_values(merged, f"{where}: {entry_key}")
    normalize, frame_stack = _env_keys(merged, f"{where}: {entry_key}")
    if "policy_kwargs" in merged:
        merged["policy_kwargs"] = to_data(
            parse_policy_kwargs(merged["policy_kwargs"], f"{where}: {entry_key}.policy_kwargs")
        )
        check_policy_kwargs(
            merged["policy_kwargs"],
            algo,
            str(merged.get("policy", "MlpPolicy")),
            f"{where}: {entry_key}.policy_kwargs",
        )
    cfg = RunConfig(
        algo=algo,
        env=env,
        n_timesteps=int(merged.pop("n_timesteps")),
        seed=seed,
        policy=str(merged.pop("policy", "MlpPolicy")),
        env_kwargs=_require_mapping(merged.pop("env_kwargs", None), f"{where}: env_kwargs"),
        env_wrapper=parse_class_specs(merged.pop("env_wrapper", None), f"{where}: env_wrapper"),
        callback=parse_class_specs(merged.pop("callback", None), f"{where}: callback"),
        preset=chosen,
        source=where,
        extra=dict(extra or {}),
        normalize=normalize,
        frame_stack=frame_stack,
    )
    cfg.hyperparams = merged
    cfg.model_kwargs()
    return cfg


# ------------------------------------------------------------------------------ switches
@dataclass(frozen=True)
class Switch:
    """One experiment switch: a stable name in experiment files and its model keywords.

    :param doc: what it does.
    :param to_kwargs: ``value -> patch`` laid on the model keywords (nested ``policy_kwargs``
        are merged).
    """

    doc: str
    to_kwargs: Callable[[Any], dict[str, Any]]


def _kw(name: str) -> Callable[[Any], dict[str, Any]]:
    return lambda v: {name: v}


def _pkw(name: str) -> Callable[[Any], dict[str, Any]]:
    return lambda v: {"policy_kwargs": {name: v}}


#: The one place where experiment switch names meet model keyword names. Experiment files and
#: the tuner use the switch names on the left; when an intervention's keyword is renamed, only
#: the right-hand side here changes (and ``tests/runs/test_config.py`` checks every shipped file
#: against :class:`~sb3_continuing.ContinuingSAC`'s signature).
SWITCHES: dict[str, Switch] = {
    # SAC / continuing SAC hyper-parameters that figures sweep
    "gamma": Switch("discount rate γ", _kw("gamma")),
    "r_bar_step_size": Switch("average-reward step size α_R̄", _kw("r_bar_step_size")),
    "r_bar_estimator": Switch("'ema' (paper) or 'td' (value-based)", _kw("r_bar_estimator")),
    "target_entropy": Switch("target entropy H̄ (a number)", _kw("target_entropy")),
    "ent_coef_learning_rate": Switch("temperature step size", _kw("ent_coef_learning_rate")),
    # interventions (paper sections 4-5, appendix)
    "net_norm": Switch("'layer' (layer norm) or 'pnorm' in the critic", _pkw("net_norm")),
    "norm_actor": Switch("also normalize the actor (else critic only)", _pkw("norm_actor")),
    "alpha_toggle": Switch("α̃-toggle on/off", _kw("alpha_toggle")),
    "alpha_tilde": Switch("the fixed temperature α̃ of the toggle", _kw("alpha_tilde")),
    "toggle_period": Switch("steps per period of the α̃-toggle", _kw("alpha_toggle_period")),
    "q_scaled_objective": Switch("policy objective Q/η_Q − α̂ log π/|A|", _kw("q_scaled_objective")),
    "reward_penalty": Switch("τ of the reward action penalty −τ‖a‖²", _kw("reward_action_penalty")),
    "policy_penalty": Switch("λ of the policy action penalty λ‖a‖₂", _kw("policy_action_penalty")),
    "c_int": Switch("RND on, with intrinsic reward coefficient c_int", _kw("rnd_coef")),
    "network_reset_period": Switch(
        "re-initialize actor and critics every N steps", _kw("network_reset_interval")
    ),
    "network_reset_variant": Switch(
        "'keep_alpha', 'alpha' or 'target_entropy'", _kw("network_reset_variant")
    ),
    # diagnostics of section 4
    "policy_objective": Switch(
        "'sac', 'no_entropy' (drop −α log π) or 'entropy_only' (J^H = −α^s log π)",
        _kw("policy_objective"),
    ),
    "critic_mode": Switch(
        "'learned', 'fixed' (never trained) or 'reinitialized' (every step)", _kw("critic_mode")
    ),
    "fixed_mu": Switch("act with a = tanh(x), x ~ N(μ̃, σ̃): the fixed mean μ̃", _kw("mu_tilde")),
    "fixed_sigma": Switch("the fixed standard deviation σ̃", _kw("sigma_tilde")),
    # the authors' code (docs/interventions.md, "The authors' code")
    "adaptive_target_entropy": Switch(
        "the authors' adaptive target entropy (None: with the α̃-toggle)",
        _kw("adaptive_target_entropy"),
    ),
    "policy_delay": Switch(
        "actor and temperature learn on every N-th gradient step, N times in a row",
        _kw("policy_delay"),
    ),
}


def switch_kwargs(switches: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Model keyword patch of a ``{switch: value}`` mapping."""
    patch: dict[str, Any] = {}
    for name, value in switches.items():
        if name not in SWITCHES:
            hint = did_you_mean(name, SWITCHES)
            raise ConfigError(
                f"{where}: unknown switch {name!r}{hint}; accepted: {', '.join(sorted(SWITCHES))}"
            )
        patch = deep_merge(patch, SWITCHES[name].to_kwargs(value))
    return patch


# ------------------------------------------------------------------------------ experiments
@dataclass
class Setting:
    """One curve of a figure: algorithm, task, switches and extra hyper-parameters."""

    name: str
    algo: str
    env: str
    switches: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    label: str = ""


@dataclass
class Experiment:
    """A figure of the paper at one budget: its settings, seeds and steps.

    :param name: file stem.
    :param path: the experiment file.
    :param figure: the paper's figure label.
    :param settings: one per curve (grids already expanded).
    :param seeds: seeds of every setting.
    :param n_timesteps: steps per run.
    :param conf: hyper-parameter file per algo.
    :param preset: preset of every run.
    :param budget: the budget name.
    :param budget_hyperparams: overrides of the budget (tiny networks for ``smoke``...).
    :param plot: how to plot it (``kind``, ``metric``, ``x``...).
    """

    name: str
    path: str
    figure: str
    settings: list[Setting]
    seeds: list[int]
    n_timesteps: int
    conf: dict[str, str]
    preset: str | None
    budget: str
    budget_hyperparams: dict[str, Any] = field(default_factory=dict)
    plot: dict[str, Any] = field(default_factory=dict)
    description: str = ""

    def setting(self, name: str) -> Setting:
        for s in self.settings:
            if s.name == name:
                return s
        raise ConfigError(f"{self.path}: no setting {name!r}")

    def grid(self) -> list[tuple[str, int]]:
        """Every ``(setting name, seed)`` pair, the sweep's grid."""
        return [(s.name, seed) for s in self.settings for seed in self.seeds]

    def run_config(self, setting_name: str, seed: int) -> RunConfig:
        """The resolved :class:`RunConfig` of one ``(setting, seed)``."""
        s = self.setting(setting_name)
        where = f"{self.path}: settings.{s.name}"
        patch = deep_merge(switch_kwargs(s.switches, where), s.hyperparams)
        patch = deep_merge(patch, self.budget_hyperparams)
        conf = self.conf.get(s.algo) or str(default_conf_file(s.algo))
        return load_run_config(
            s.env,
            conf,
            s.algo,
            preset=self.preset,
            hyperparams=patch,
            n_timesteps=self.n_timesteps,
            seed=seed,
            overrides_where=where,
            extra={
                "experiment": self.name,
                "figure": self.figure,
                "setting": s.name,
                "label": s.label or s.name,
                "switches": s.switches,
                "budget": self.budget,
            },
        )


_EXPERIMENT_KEYS = frozenset(
    {
        "figure",
        "description",
        "conf",
        "preset",
        "seeds",
        "n_timesteps",
        "budget",
        "settings",
        "plot",
    }
)
_SETTING_KEYS = frozenset({"name", "label", "algo", "env", "switches", "hyperparams", "grid"})
_BUDGET_KEYS = frozenset({"n_timesteps", "seeds", "hyperparams"})


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def load_experiment(
    path: str | Path, budget: str = "paper", preset: str | None = None
) -> Experiment:
    """Read an experiment file at a budget.

    An experiment file has ``figure`` (the paper's label), ``description``, ``conf`` (a
    hyper-parameter file, or ``{algo: file}``, relative to ``zoo_configs/``), ``preset``,
    ``seeds`` (a count or a list), ``n_timesteps``, ``budget`` (``smoke``/``short``/
    ``medium``/``paper``, each ``{n_timesteps, seeds, hyperparams}`` overriding the top
    level), ``plot`` and ``settings``: a list of ``{name, label, algo, env, switches,
    hyperparams, grid}`` where ``grid: {switch: [values]}`` expands one entry into the product
    of its values (named ``name_switch=value``).

    :param path: the file (a bare stem is looked up in ``zoo_configs/experiments``).
    :param budget: ``smoke``, ``short``, ``medium`` (only in the files that define it: the
        central claims' 200,000 × 5 or 100,000 × 3) or ``paper``.
    :param preset: replaces the file's ``preset`` for every run (``paper``, ``authors_code``...:
        a figure under the paper's text or the authors' code).
    :raises ConfigError: naming the file and key of any problem.
    """
    path = shipped_path(path)
    if not path.exists() and not path.suffix and (EXPERIMENTS_DIR / f"{path}.yml").exists():
        path = EXPERIMENTS_DIR / f"{path}.yml"
    where = str(path)
    if budget not in BUDGETS:
        raise ConfigError(f"unknown budget {budget!r}; accepted: {', '.join(BUDGETS)}")
    data = _require_mapping(load_yaml(path), where)
    for key in data:
        if key not in _EXPERIMENT_KEYS and not key.startswith("_"):
            raise ConfigError(
                f"{where}: unknown key {key!r}; accepted: {', '.join(sorted(_EXPERIMENT_KEYS))}"
            )
    budgets = _require_mapping(data.get("budget"), f"{where}: budget")
    for name, values in budgets.items():
        if name not in BUDGETS:
            raise ConfigError(f"{where}: unknown budget {name!r}; accepted: {', '.join(BUDGETS)}")
        for key in _require_mapping(values, f"{where}: budget.{name}"):
            if key not in _BUDGET_KEYS:
                raise ConfigError(
                    f"{where}: unknown key {key!r} in budget.{name}; "
                    f"accepted: {', '.join(sorted(_BUDGET_KEYS))}"
                )
    if budget in OPTIONAL_BUDGETS and budget not in budgets:
        raise ConfigError(
            f"{where}: no budget {budget!r} in this file; its budgets: "
            f"{', '.join(b for b in BUDGETS if b in budgets or b not in OPTIONAL_BUDGETS)}"
        )
    chosen = _require_mapping(budgets.get(budget), f"{where}: budget.{budget}")
    seeds_value = chosen.get("seeds", data.get("seeds", 10))
    if isinstance(seeds_value, int) and not isinstance(seeds_value, bool) and seeds_value > 0:
        seeds = list(range(seeds_value))
    elif isinstance(seeds_value, list) and all(isinstance(s, int) for s in seeds_value):
        seeds = list(seeds_value)
    else:
        raise ConfigError(f"{where}: seeds must be a positive count or a list of ints")
    if "n_timesteps" not in chosen and "n_timesteps" not in data:
        raise ConfigError(f"{where}: no n_timesteps (top level or budget.{budget})")
    steps = int(_number("n_timesteps", chosen.get("n_timesteps", data.get("n_timesteps")), where))
    if steps <= 0:
        raise ConfigError(f"{where}: n_timesteps must be > 0, got {steps}")
    conf_value = data.get("conf", {})
    if isinstance(conf_value, str):
        conf_map = {a: conf_value for a in ALGOS}
    else:
        conf_map = {
            str(k): str(v) for k, v in _require_mapping(conf_value, f"{where}: conf").items()
        }
    conf_paths = {}
    for algo, file in conf_map.items():
        p = Path(file)
        conf_paths[algo] = str(p if p.is_absolute() or p.exists() else ZOO_CONFIGS / p)
    raw_settings = data.get("settings")
    if not isinstance(raw_settings, list) or not raw_settings:
        raise ConfigError(f"{where}: settings must be a non-empty list")
    settings: list[Setting] = []
    for i, raw in enumerate(raw_settings):
        s_where = f"{where}: settings[{i}]"
        raw = _require_mapping(raw, s_where)
        for key in raw:
            if key not in _SETTING_KEYS:
                raise ConfigError(
                    f"{s_where}: unknown key {key!r}; accepted: {', '.join(sorted(_SETTING_KEYS))}"
                )
        for key in ("name", "env"):
            if key not in raw:
                raise ConfigError(f"{s_where}: missing key {key!r}")
        algo = str(raw.get("algo", "continuing_sac"))
        if algo not in ALGOS:
            raise ConfigError(f"{s_where}: unknown algo {algo!r}; accepted: {', '.join(ALGOS)}")
        switches = _require_mapping(raw.get("switches"), f"{s_where}.switches")
        switch_kwargs(switches, s_where)
        grid = _require_mapping(raw.get("grid"), f"{s_where}.grid")
        switch_kwargs({k: None for k in grid}, f"{s_where}.grid")
        combos: list[dict[str, Any]] = [{}]
        for key, values in grid.items():
            if not isinstance(values, list) or not values:
                raise ConfigError(f"{s_where}.grid.{key}: expected a non-empty list of values")
            combos = [{**c, key: v} for c in combos for v in values]
        for combo in combos:
            suffix = "".join(f"_{k}={_fmt(v)}" for k, v in combo.items())
            label = str(raw.get("label", raw["name"]))
            settings.append(
                Setting(
                    name=f"{raw['name']}{suffix}",
                    algo=algo,
                    env=str(raw["env"]),
                    switches={**switches, **combo},
                    hyperparams=_require_mapping(raw.get("hyperparams"), f"{s_where}.hyperparams"),
                    label=label + "".join(f", {k}={_fmt(v)}" for k, v in combo.items()),
                )
            )
    if preset is not None:
        for algo in sorted({s.algo for s in settings}):
            conf = conf_paths.get(algo) or str(default_conf_file(algo))
            known = _require_mapping(load_yaml(conf), conf).get("presets") or {}
            if preset not in known:
                raise ConfigError(
                    f"{conf}: unknown preset {preset!r}; accepted: {', '.join(known) or 'none'}"
                )
    names = [s.name for s in settings]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ConfigError(f"{where}: duplicate setting names {sorted(dup)}")
    exp = Experiment(
        name=path.stem,
        path=where,
        figure=str(data.get("figure", "")),
        settings=settings,
        seeds=seeds,
        n_timesteps=steps,
        conf=conf_paths,
        preset=preset if preset is not None else data.get("preset"),
        budget=budget,
        budget_hyperparams=_require_mapping(chosen.get("hyperparams"), f"{where}: budget.{budget}"),
        plot=_require_mapping(data.get("plot"), f"{where}: plot"),
        description=str(data.get("description", "")),
    )
    return exp


def shipped_experiments() -> list[Path]:
    """Every experiment file under ``zoo_configs/experiments``."""
    return sorted(EXPERIMENTS_DIR.glob("*.yml"))
