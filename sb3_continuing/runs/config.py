"""Run configs: rl-zoo style hyper-parameter files resolved into one :class:`RunConfig`.

The **hyper-parameter files** under ``zoo_configs/`` (``continuing_sac.yml``, ``sac.yml``) are in
rl-zoo's format: one entry per task name plus a ``default:`` entry (used for tasks without their
own), YAML anchors for shared settings, and the zoo's keys ``n_timesteps``, ``policy``,
``policy_kwargs``, ``env_wrapper``, ``callback``, ``normalize`` (SB3's ``VecNormalize``),
``frame_stack`` (SB3's ``VecFrameStack``) and ``n_envs`` (1 only), plus ``env_kwargs`` (passed
to :func:`~wrappers.make_env`) and ``preset``. Every other key must be a keyword of the
algorithm's ``__init__`` (:mod:`sb3_continuing.runs.keywords`). A top-level ``presets:``
mapping names hyper-parameter sets; an entry's values are laid over its preset, so the merge
order is ``presets[preset] <- default <- task entry <- -params``. Top-level keys that start
with ``_`` only hold anchors and are ignored.

Files are read with :func:`yaml.safe_load` and literals parsed without evaluating them
(:mod:`sb3_continuing.runs.literal`). **Experiment files** (``zoo_configs/experiments/*.yml``),
one per figure of the paper, are read by :func:`sb3_continuing.runs.experiment.load_experiment`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sb3_continuing.runs.keywords import (
    ALGOS,
    SAC_CALLBACK_KEYS,
    check_keys,
    check_number,
    check_policy_kwargs,
    check_values,
    env_keys,
    linear_schedule,
    parse_class_specs,
    parse_replay_buffer_kwargs,
    replay_buffer_class,
)
from sb3_continuing.runs.literal import (
    ConfigError,
    parse_literal,
    parse_policy_kwargs,
    require_mapping,
    to_data,
)

#: Folder of the shipped configs (``zoo_configs/`` at the repository root).
ZOO_CONFIGS = Path(__file__).resolve().parents[2] / "zoo_configs"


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


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` laid on ``base``; nested mappings (``policy_kwargs``...) are merged key by key."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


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
        data = require_mapping(data, where)
        algo = str(data.get("algo", "continuing_sac"))
        hyper = require_mapping(data.get("hyperparams"), f"{where}: hyperparams")
        check_keys(hyper, algo, f"{where}: hyperparams")
        cfg = cls(
            algo=algo,
            env=str(data["env"]),
            n_timesteps=int(check_number("n_timesteps", data["n_timesteps"], where)),
            seed=None if data.get("seed") is None else int(data["seed"]),
            policy=str(data.get("policy", "MlpPolicy")),
            hyperparams=check_values(hyper, where),
            env_kwargs=require_mapping(data.get("env_kwargs"), f"{where}: env_kwargs"),
            env_wrapper=parse_class_specs(data.get("env_wrapper"), f"{where}: env_wrapper"),
            callback=parse_class_specs(data.get("callback"), f"{where}: callback"),
            preset=data.get("preset"),
            source=str(data.get("source", where)),
            extra=require_mapping(data.get("extra"), f"{where}: extra"),
        )
        cfg.normalize, cfg.frame_stack = env_keys(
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
    data = require_mapping(load_yaml(path), where)
    presets = require_mapping(data.pop("presets", None), f"{where}: presets")
    for name, values in presets.items():
        presets[name] = require_mapping(values, f"{where}: presets.{name}")
        check_keys(presets[name], algo, f"{where}: presets.{name}")
        presets[name] = _normalize_policy_kwargs(presets[name], f"{where}: presets.{name}")
    entries = {k: v for k, v in data.items() if not k.startswith("_")}
    if env in entries:
        entry_key = env
    elif "default" in entries:
        entry_key = "default"
    else:
        raise ConfigError(f"{where}: no entry for task {env!r} and no 'default' entry")
    entry = require_mapping(entries.get("default"), f"{where}: default")
    check_keys(entry, algo, f"{where}: default")
    entry = _normalize_policy_kwargs(entry, f"{where}: default")
    if entry_key != "default":
        own = require_mapping(entries[entry_key], f"{where}: {entry_key}")
        check_keys(own, algo, f"{where}: {entry_key}")
        entry = deep_merge(entry, _normalize_policy_kwargs(own, f"{where}: {entry_key}"))
    overrides = dict(hyperparams or {})
    check_keys(overrides, algo, overrides_where)
    overrides = check_values(_normalize_policy_kwargs(overrides, overrides_where), overrides_where)
    env_keys(dict(overrides), overrides_where)  # a bad n_envs/normalize there is blamed on it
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
    normalize, frame_stack = env_keys(merged, f"{where}: {entry_key}")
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
        env_kwargs=require_mapping(merged.pop("env_kwargs", None), f"{where}: env_kwargs"),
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
