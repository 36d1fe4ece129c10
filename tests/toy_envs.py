"""Tiny hand-made tasks whose every observation is known, for exact checks of stored transitions."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class CountingEnv(gym.Env[np.ndarray, np.ndarray]):
    """Observation ``[step count since reset, resets so far]``; reward ``reward``; the task
    reports ``terminated`` (a state-based reset) every ``terminate_every`` steps if set."""

    def __init__(self, reward: float = 1.0, terminate_every: int | None = None) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.reward = reward
        self.terminate_every = terminate_every
        self.t = 0
        self.resets = -1

    def _obs(self) -> np.ndarray:
        return np.array([self.t, self.resets], dtype=np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t = 0
        self.resets += 1
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.t += 1
        terminated = self.terminate_every is not None and self.t % self.terminate_every == 0
        return self._obs(), self.reward, terminated, False, {"original_reward": 2 * self.reward}


class ScriptedResetsEnv(gym.Env[np.ndarray, np.ndarray]):
    """Observation ``[k, resets so far]`` with ``k`` the steps taken since construction (it does
    not restart at a reset); the reward of step ``k`` is ``k``; step ``k`` is a state-based
    reset if ``k`` is in ``terminate_at`` and a time-based one if it is in ``truncate_at``."""

    def __init__(self, terminate_at: tuple[int, ...] = (), truncate_at: tuple[int, ...] = ()):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.terminate_at, self.truncate_at = set(terminate_at), set(truncate_at)
        self.k = 0
        self.resets = -1

    def _obs(self) -> np.ndarray:
        return np.array([self.k, self.resets], dtype=np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.resets += 1
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.k += 1
        terminated, truncated = self.k in self.terminate_at, self.k in self.truncate_at
        return self._obs(), float(self.k), terminated, truncated, {}


class StepRewardEnv(gym.Env[np.ndarray, np.ndarray]):
    """Reward ``t`` on the ``t``-th step since the last reset (1, 2, 3, ...), original reward
    ``10·t``, ``info["goal_reached"]`` when ``t`` is a multiple of ``goal_every``, and a
    state-based reset (``terminated``) at ``t == terminate_at`` if set. ``reset_calls`` counts
    every ``reset``. Wrap it in ``gymnasium.wrappers.TimeLimit`` for time-based resets."""

    def __init__(self, goal_every: int = 2, terminate_at: int | None = None) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.goal_every = goal_every
        self.terminate_at = terminate_at
        self.t = 0
        self.reset_calls = 0
        self.seeds: list[int | None] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t = 0
        self.reset_calls += 1
        self.seeds.append(seed)
        return np.array([0.0], dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.t += 1
        info = {"original_reward": 10.0 * self.t, "goal_reached": self.t % self.goal_every == 0}
        terminated = self.terminate_at is not None and self.t == self.terminate_at
        return np.array([self.t], dtype=np.float32), float(self.t), terminated, False, info
