"""The task registry behind :func:`make_env`.

Every continuing task is described once by a :class:`TaskSpec` and registered under two names,
``NAME-reset`` (time-based embodiment resets every ``reset_period`` steps, reported as
``truncated``) and ``NAME-noreset`` (no time limit at all). State-based resets (a fall) stay in
both and are reported as ``terminated``; the learner decides what to do with them.

Each name is also a registered Gymnasium id, so ``gymnasium.make("ContinuingReacher-noreset")``
works once :mod:`wrappers` has been imported.

This module imports neither Stable-Baselines3 nor torch.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

RESET_SUFFIX = "-reset"
NORESET_SUFFIX = "-noreset"

_ASSETS = Path(__file__).resolve().parent / "assets"


def asset_path(filename: str) -> str:
    """Absolute path of a MuJoCo model shipped in ``wrappers/assets`` (works after any install).

    :param filename: a file name such as ``"corridor_ant.xml"``.
    :raises ValueError: if no such asset ships with the package.
    """
    path = _ASSETS / filename
    if not path.is_file():
        shipped = sorted(p.name for p in _ASSETS.glob("*.xml"))
        raise ValueError(f"no asset {filename!r} in {_ASSETS}; shipped: {', '.join(shipped)}")
    return str(path)


@dataclass(frozen=True)
class TaskSpec:
    """Description of one continuing task.

    :param name: base name, e.g. ``"ContinuingReacher"``; registered as ``name-reset`` and
        ``name-noreset``.
    :param make: factory ``make(**kwargs) -> gym.Env`` that builds the task *without* a time
        limit (the registry adds ``TimeLimit`` for ``-reset``).
    :param reset_period: steps between time-based embodiment resets of the ``-reset`` version.
    :param base_task: the stock task it derives from (for :func:`list_tasks`).
    :param paper_name: the task's name in the paper.
    :param reset_penalty: reward added on the step of a state-based reset (0 if none).
    :param default_kwargs: keyword arguments passed to ``make`` unless overridden.
    """

    name: str
    make: Callable[..., gym.Env]
    reset_period: int
    base_task: str
    paper_name: str = ""
    reset_penalty: float = 0.0
    default_kwargs: dict[str, Any] = field(default_factory=dict)


_TASKS: dict[str, TaskSpec] = {}


def register_task(spec: TaskSpec) -> None:
    """Add a task to the registry and register its two Gymnasium ids."""
    if spec.name in _TASKS:
        raise ValueError(f"task {spec.name!r} is already registered")
    if spec.reset_period <= 0:
        raise ValueError(f"reset_period of {spec.name!r} must be positive, got {spec.reset_period}")
    _TASKS[spec.name] = spec
    for suffix, max_steps in ((RESET_SUFFIX, spec.reset_period), (NORESET_SUFFIX, None)):
        env_id = spec.name + suffix
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=_entry_point,
                max_episode_steps=max_steps,
                kwargs={"task": spec.name},
                disable_env_checker=True,
            )


def _entry_point(**kwargs: Any) -> gym.Env:
    spec = _TASKS[kwargs.pop("task")]
    return spec.make(**{**spec.default_kwargs, **kwargs})


def task_names() -> list[str]:
    """Every valid :func:`make_env` name, sorted."""
    return sorted(n + s for n in _TASKS for s in (RESET_SUFFIX, NORESET_SUFFIX))


def get_spec(name: str) -> tuple[TaskSpec, bool]:
    """Return ``(spec, with_time_resets)`` for a full task name, or raise ``ValueError``."""
    for suffix, with_resets in ((RESET_SUFFIX, True), (NORESET_SUFFIX, False)):
        if name.endswith(suffix) and name[: -len(suffix)] in _TASKS:
            return _TASKS[name[: -len(suffix)]], with_resets
    raise ValueError(unknown_task_message(name))


#: How many close names an unknown-name error shows after its suggestion.
CLOSEST_SHOWN = 4


def unknown_task_message(name: str) -> str:
    """One line for an unknown name: the closest valid name, a few more, and where all are listed.

    >>> unknown_task_message("ContinuingRecher-noreset")  # doctest: +ELLIPSIS
    "unknown task 'ContinuingRecher-noreset'. Did you mean 'ContinuingReacher-noreset'? ..."

    :param name: the name that is not registered.
    """
    valid = task_names()
    close = difflib.get_close_matches(name, valid, n=1 + CLOSEST_SHOWN, cutoff=0.5)
    if not close:  # a part of a name, e.g. "Hopper"
        close = [v for v in valid if name.lower() in v.lower()][: 1 + CLOSEST_SHOWN]
    hint = f" Did you mean {close[0]!r}?" if close else ""
    others = f" Also close: {', '.join(close[1:])}." if len(close) > 1 else ""
    return f"unknown task {name!r}.{hint}{others} All {len(valid)} names: python -m wrappers.list"


def make_env(name: str, **kwargs: Any) -> gym.Env:
    """Build a continuing task by name.

    ``NAME-reset`` has time-based embodiment resets every ``reset_period`` steps (Gymnasium's
    ``TimeLimit``, reported as ``truncated``); ``NAME-noreset`` never truncates. Keyword
    arguments go to the task's constructor.

    >>> from wrappers import make_env
    >>> env = make_env("ContinuingReacher-noreset")
    >>> obs, info = env.reset(seed=0)

    :param name: a name from :func:`task_names`, e.g. ``"ContinuingReacher-noreset"``.
    :raises ValueError: for an unknown name; the message suggests the closest valid names and
        points to ``python -m wrappers.list``.
    """
    get_spec(name)  # validates and explains
    return gym.make(name, **kwargs)


def list_tasks(pattern: str | None = None) -> list[dict[str, Any]]:
    """One row per registered name: name, paper name, base task, reset period, penalty, shapes.

    ``reset_period`` is ``None`` for ``-noreset`` names. Each base task is built once (both of
    its names share the spaces) to read its observation and action shapes; a ``Dict`` space's
    shape is a dict of its parts' shapes.

    >>> from wrappers import list_tasks
    >>> row = list_tasks("ContinuingReacher-reset")[0]
    >>> row["reset_period"], row["observation_shape"], row["action_shape"]
    (50, (10,), (2,))

    :param pattern: keep only names that contain this text (case-insensitive).
    """
    rows = []
    shapes: dict[str, tuple[Any, Any]] = {}
    for full in task_names():
        if pattern is not None and pattern.lower() not in full.lower():
            continue
        spec, with_resets = get_spec(full)
        if spec.name not in shapes:
            env = spec.make(**spec.default_kwargs)
            try:
                shapes[spec.name] = (_shape(env.observation_space), _shape(env.action_space))
            finally:
                env.close()
        obs_shape, act_shape = shapes[spec.name]
        rows.append(
            {
                "name": full,
                "paper_name": spec.paper_name,
                "base_task": spec.base_task,
                "reset_period": spec.reset_period if with_resets else None,
                "reset_penalty": spec.reset_penalty,
                "observation_shape": obs_shape,
                "action_shape": act_shape,
            }
        )
    return rows


def _shape(space: gym.Space) -> Any:
    if isinstance(space, gym.spaces.Dict):
        return {k: _shape(v) for k, v in space.spaces.items()}
    return tuple(space.shape) if space.shape is not None else None
