"""Hindsight experience replay (HER) in a continuing task: the resets are the episode ends.

SB3's :class:`~stable_baselines3.HerReplayBuffer` relabels a transition with a goal achieved
later in the same *episode*, and it learns where an episode ends from the ``done`` it is handed.
:class:`~sb3_continuing.ContinuingSAC` stores ``done = 0`` everywhere (a continuing task has no
terminal states), so HER would never see an episode end. With a HER buffer the task's resets,
time-based (``truncated``) and state-based (``terminated``), are handed to the buffer as its
episode ends: HER relabels within the stretch of experience between two resets. The critic
target ignores ``dones`` (it is ``r − R̄ + γ·V(s′)`` for every transition), so the resets
change what HER relabels, not what the critic learns from a transition.

A task with no resets at all has no stretch to relabel within: once learning starts without a
single reset on a task without a time limit, training stops with a one-line error that says
so. On a task with a time limit the first gradient steps wait for the first reset (at most one
reset period; SB3 stops with an error there).

>>> import numpy as np
>>> buffer_dones(None, np.array([True, False]))  # any other buffer: no terminal states
array([0., 0.], dtype=float32)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.wrappers import TimeLimit
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.vec_env import VecEnv


def is_her(buffer: Any) -> bool:
    """Whether ``buffer`` is a HER buffer (it needs the resets as episode ends)."""
    return isinstance(buffer, HerReplayBuffer)


def buffer_dones(buffer: Any, dones: np.ndarray) -> np.ndarray:
    """The ``done`` flags to store: the resets for a HER buffer, else zeros.

    :param buffer: the model's replay buffer.
    :param dones: the VecEnv's ``dones`` (a reset of either kind).
    """
    if is_her(buffer):
        return np.asarray(dones, dtype=np.float32)
    return np.zeros_like(dones, dtype=np.float32)


def has_time_limit(env: VecEnv | None) -> bool:
    """Whether every environment of ``env`` has a time limit (time-based resets)."""
    if env is None:
        return False
    if all(env.env_is_wrapped(TimeLimit)):
        return True
    specs = env.get_attr("spec")
    return all(s is not None and s.max_episode_steps is not None for s in specs)


def her_can_sample(buffer: Any, env: VecEnv | None, num_timesteps: int) -> bool:
    """Whether a batch can be drawn from ``buffer`` now; ``False`` while a HER buffer waits
    for the first reset of a task with a time limit.

    :param buffer: the model's replay buffer.
    :param env: the model's environment (for the time limit).
    :param num_timesteps: steps taken so far (for the message).
    :raises ValueError: for a HER buffer on a task without a time limit that has not reset.
    """
    if not is_her(buffer) or np.any(buffer.ep_length > 0):
        return True
    if has_time_limit(env):
        return False
    name = _env_id(env)
    with_resets = (
        repr(name.removesuffix("-noreset") + "-reset")
        if name is not None and name.endswith("-noreset")
        else "NAME-reset"
    )
    task = repr(name) if name is not None else "the task"
    raise ValueError(
        f"HerReplayBuffer relabels goals between resets, and {task} has no time limit and "
        f"made no reset in its first {num_timesteps} steps: use a task with resets "
        f"({with_resets}) or another replay buffer"
    )


def _env_id(env: VecEnv | None) -> str | None:
    try:
        spec = env.get_attr("spec", indices=0)[0]  # type: ignore[union-attr]
        return spec.id if spec is not None else None
    except Exception:  # a custom VecEnv without specs
        return None
