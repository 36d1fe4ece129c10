"""Metrics of a run that never ends, recorded on a step schedule instead of at episode ends.

SB3's off-policy loop dumps its logs only when an episode ends, so a run without resets shows
nothing. :class:`StepMetrics` accumulates per-step statistics in non-overlapping windows of
``log_interval_steps`` steps, and :meth:`StepMetrics.record` writes them to an SB3 logger:

============================== ===========================================================
key                            value
============================== ===========================================================
``continuing/avg_reward``      mean learning reward of the window
``continuing/avg_task_reward`` mean reward of the task itself, before the agent's own reward
                               penalties (the same as ``avg_reward`` without them)
``continuing/avg_original_reward`` mean ``info["original_reward"]`` of the window
``continuing/state_variance``  variance of the observations of the window, summed over dims
``continuing/state_resets``    state-based resets (``terminated``) so far
``continuing/time_resets``     time-based resets (``truncated``) so far
``continuing/goal_reaches``    ``info["goal_reached"]`` so far (goal tasks only)
``continuing/return_original`` mean original-reward return between resets that ended in the
                               window (absent if none did)
============================== ===========================================================

Over the whole run it keeps the two online objectives that sweeps and tuning maximize
(:data:`ONLINE_OBJECTIVES`, ``--objective``): the mean learning reward of every step so far
(``avg_reward``) and the mean task reward, before the agent's own penalties
(``avg_task_reward``; the same number without penalties).

:class:`~sb3_continuing.ContinuingSAC` feeds it from the transitions it stores;
:class:`ContinuingMetricsCallback` gives plain SB3 algorithms (the episodic baseline) the same
logging from a callback.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

#: The online objectives of a run (``--objective`` of the sweep and tuning commands): name →
#: the property of :class:`StepMetrics` (and of the model) that holds its whole-run value.
ONLINE_OBJECTIVES = {
    "avg_reward": "online_average_reward",
    "avg_task_reward": "online_average_task_reward",
}
#: The objective a run is judged by unless told otherwise: the learning reward (as the authors).
DEFAULT_OBJECTIVE = "avg_reward"


def online_objective(source: Any, name: str) -> float:
    """The whole-run value of objective ``name`` of ``source`` (a :class:`StepMetrics`, a
    :class:`~sb3_continuing.ContinuingSAC` or a :class:`ContinuingMetricsCallback`).

    :raises ValueError: for a name not in :data:`ONLINE_OBJECTIVES` (naming them).
    """
    if name not in ONLINE_OBJECTIVES:
        accepted = ", ".join(ONLINE_OBJECTIVES)
        raise ValueError(f"unknown objective {name!r}; choose one of {accepted}")
    return float(getattr(source, ONLINE_OBJECTIVES[name]))


def flat_state(observations: np.ndarray | dict[str, np.ndarray], n_envs: int) -> np.ndarray:
    """Observations as ``(n_envs, dim)`` float64; images (uint8 entries) are left out."""
    if isinstance(observations, dict):
        parts = [
            np.asarray(v).reshape(n_envs, -1)
            for _, v in sorted(observations.items())
            if np.asarray(v).dtype != np.uint8
        ]
        if not parts:
            return np.zeros((n_envs, 0))
        return np.concatenate(parts, axis=1).astype(np.float64)
    obs = np.asarray(observations)
    if obs.dtype == np.uint8:
        return np.zeros((n_envs, 0))
    return obs.reshape(n_envs, -1).astype(np.float64)


def reset_kinds(dones: np.ndarray, infos: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Split a VecEnv's ``dones`` into state-based (``terminated``) and time-based resets."""
    dones = np.asarray(dones, dtype=bool)
    truncated = np.array(
        [
            bool(d) and bool(info.get("TimeLimit.truncated", False))
            for d, info in zip(dones, infos, strict=True)
        ],
        dtype=bool,
    )
    return dones & ~truncated, truncated


class StepMetrics:
    """Window and whole-run statistics of a continuing run (plain numpy, picklable).

    :param n_envs: number of parallel environments feeding it.
    """

    def __init__(self, n_envs: int = 1) -> None:
        self.n_envs = n_envs
        self.state_resets = 0
        self.time_resets = 0
        self.goal_reaches = 0
        self.has_goal = False
        self.total_reward = 0.0
        self.total_task_reward = 0.0
        self.total_steps = 0
        self._return_original = np.zeros(n_envs)
        self.last_window: dict[str, float] = {}
        self._new_window()

    def _new_window(self) -> None:
        self._w_steps = 0
        self._w_reward = 0.0
        self._w_task = 0.0
        self._w_original = 0.0
        self._w_obs_sum: np.ndarray | None = None
        self._w_obs_sq: np.ndarray | None = None
        self._w_returns: list[float] = []

    def __setstate__(self, state: dict[str, Any]) -> None:
        # a run saved before the task-reward column: its sums are the learning ones
        state.setdefault("_w_task", state.get("_w_reward", 0.0))
        state.setdefault("total_task_reward", state.get("total_reward", 0.0))
        self.__dict__.update(state)

    @property
    def online_average_reward(self) -> float:
        """Mean learning reward over every step so far (the online performance of the run)."""
        return self.total_reward / self.total_steps if self.total_steps else 0.0

    @property
    def online_average_task_reward(self) -> float:
        """Mean task reward over every step so far, before the agent's own reward penalties
        (``continuing/avg_task_reward`` over the whole run)."""
        return self.total_task_reward / self.total_steps if self.total_steps else 0.0

    def observe(
        self,
        rewards: np.ndarray,
        observations: np.ndarray | dict[str, np.ndarray],
        dones: np.ndarray,
        infos: list[dict[str, Any]],
        task_rewards: np.ndarray | None = None,
    ) -> None:
        """Add one VecEnv step: the learning rewards, the observations now visited, dones and
        infos; ``task_rewards``: the task's rewards before the agent's penalties (``None``: the
        learning rewards are the task's)."""
        rewards = np.asarray(rewards, dtype=np.float64).reshape(-1)
        task = rewards if task_rewards is None else np.asarray(task_rewards, dtype=np.float64)
        original = np.array(
            [float(info.get("original_reward", r)) for r, info in zip(rewards, infos, strict=True)]
        )
        terminated, truncated = reset_kinds(dones, infos)
        self.state_resets += int(terminated.sum())
        self.time_resets += int(truncated.sum())
        for info in infos:
            if "goal_reached" in info:
                self.has_goal = True
                self.goal_reaches += int(bool(info["goal_reached"]))
        self.total_reward += float(rewards.sum())
        self.total_task_reward += float(task.sum())
        self.total_steps += rewards.size
        self._w_steps += rewards.size
        self._w_reward += float(rewards.sum())
        self._w_task += float(task.sum())
        self._w_original += float(original.sum())
        state = flat_state(observations, self.n_envs)
        if self._w_obs_sum is None or self._w_obs_sq is None:
            self._w_obs_sum = np.zeros(state.shape[1])
            self._w_obs_sq = np.zeros(state.shape[1])
        self._w_obs_sum += state.sum(axis=0)
        self._w_obs_sq += np.square(state).sum(axis=0)
        self._return_original += original
        for i in np.flatnonzero(terminated | truncated):
            self._w_returns.append(float(self._return_original[i]))
            self._return_original[i] = 0.0

    def window_summary(self) -> dict[str, float]:
        """The current window's values (see the module docstring for the keys)."""
        n = max(self._w_steps, 1)
        summary = {
            "continuing/avg_reward": self._w_reward / n,
            "continuing/avg_task_reward": self._w_task / n,
            "continuing/avg_original_reward": self._w_original / n,
            "continuing/state_resets": float(self.state_resets),
            "continuing/time_resets": float(self.time_resets),
        }
        if self._w_obs_sum is not None and self._w_obs_sq is not None:
            mean = self._w_obs_sum / n
            variance = np.maximum(self._w_obs_sq / n - np.square(mean), 0.0)
            summary["continuing/state_variance"] = float(variance.sum())
        if self.has_goal:
            summary["continuing/goal_reaches"] = float(self.goal_reaches)
        if self._w_returns:
            summary["continuing/return_original"] = float(np.mean(self._w_returns))
        return summary

    def record(self, logger: Logger, step: int, extra: dict[str, float] | None = None) -> None:
        """Write the window to ``logger``, remember it as :attr:`last_window`, start a new one."""
        summary = self.window_summary()
        if extra:
            summary.update(extra)
        for key, value in summary.items():
            logger.record(key, value)
        self.last_window = {**summary, "step": float(step)}
        self._new_window()


class ContinuingMetricsCallback(BaseCallback):
    """Step-scheduled ``continuing/*`` logging for plain SB3 off-policy algorithms.

    :class:`~sb3_continuing.ContinuingSAC` logs this way by itself; this callback gives the
    episodic baseline (SB3 ``SAC``) the same curves. Call ``learn(..., log_interval=None)`` so
    that SB3's episode-end dumps do not interleave with the step schedule.

    >>> from stable_baselines3 import SAC
    >>> from sb3_continuing import make_env
    >>> model = SAC("MlpPolicy", make_env("ContinuingReacher-reset"), learning_starts=10)
    >>> callback = ContinuingMetricsCallback(log_interval_steps=50)
    >>> _ = model.learn(100, callback=callback, log_interval=None)
    >>> callback.last_window["step"]
    100.0

    :param log_interval_steps: steps per logging window.
    """

    def __init__(self, log_interval_steps: int = 1000, verbose: int = 0) -> None:
        super().__init__(verbose)
        if log_interval_steps <= 0:
            raise ValueError(f"log_interval_steps must be positive, got {log_interval_steps}")
        self.log_interval_steps = log_interval_steps
        self.metrics = StepMetrics()
        self._last_dump = 0
        self._start_time = 0.0
        self._start_steps = 0

    @property
    def online_average_reward(self) -> float:
        return self.metrics.online_average_reward

    @property
    def online_average_task_reward(self) -> float:
        return self.metrics.online_average_task_reward

    @property
    def last_window(self) -> dict[str, float]:
        return self.metrics.last_window

    def _on_training_start(self) -> None:
        self.metrics = StepMetrics(self.training_env.num_envs)
        self._last_dump = self.num_timesteps
        self._start_time = time.time()
        self._start_steps = self.num_timesteps

    def _on_step(self) -> bool:
        self.metrics.observe(
            self.locals["rewards"],
            self.locals["new_obs"],
            self.locals["dones"],
            self.locals["infos"],
        )
        if self.num_timesteps - self._last_dump >= self.log_interval_steps:
            elapsed = max(time.time() - self._start_time, 1e-9)
            fps = int((self.num_timesteps - self._start_steps) / elapsed)
            self.metrics.record(self.logger, self.num_timesteps, extra={"time/fps": fps})
            self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
            self.logger.dump(step=self.num_timesteps)
            self._last_dump = self.num_timesteps
        return True
