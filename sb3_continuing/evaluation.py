"""Deployed evaluation: how well the current policy does on a separate copy of the task.

Online performance (the ``continuing/*`` curves) measures the agent while it learns, on the
one embodiment that never resets. The EARL benchmark (Sharma et al. 2021) also reports
*deployed* performance: the policy evaluated on a copy of the task that does reset.
:class:`DeployedEvalCallback` does that every ``eval_every_steps`` steps and logs

================================ =========================================================
key                              value
================================ =========================================================
``eval/avg_reward``              mean learning reward per evaluation step
``eval/avg_original_reward``     mean ``info["original_reward"]`` per evaluation step
``eval/return_original``         mean original-reward return of the evaluation episodes
                                 (the unfinished one if no episode ended)
``eval/episodes``                episodes that ended during the evaluation
``eval/steps``                   evaluation steps
================================ =========================================================

The training environment is never touched: the copy has its own simulator and seed, and the
training run's observation and step count do not change. With ``deterministic=True`` (the
default) the policy's mean action is used, which draws no random numbers, so the training
trajectory is the same with and without the callback.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback


class DeployedEvalCallback(BaseCallback):
    """Every ``eval_every_steps`` steps, evaluate the current policy on a separate task copy.

    >>> from sb3_continuing import ContinuingSAC, make_env
    >>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"),
    ...                       learning_starts=10, log_interval_steps=50)
    >>> cb = DeployedEvalCallback("ContinuingReacher-reset", eval_every_steps=50, n_eval_steps=60)
    >>> _ = model.learn(100, callback=cb)
    >>> cb.last_result["steps"], cb.n_evaluations
    (60.0, 2)

    :param eval_env: a task name for :func:`~wrappers.make_env` (a ``-reset`` task, so that
        episodes end) or an environment of its own (not the training one).
    :param eval_every_steps: steps of training between evaluations.
    :param n_eval_steps: evaluate this many steps (resetting whenever an episode ends);
        give this or ``n_episodes``.
    :param n_episodes: evaluate this many whole episodes (needs a task whose episodes end).
    :param deterministic: act with the policy's mean.
    :param seed: seed of the copy's first reset.
    :param max_episode_steps: with ``n_episodes``, stop an episode after this many steps.
    """

    def __init__(
        self,
        eval_env: str | gym.Env,
        eval_every_steps: int,
        n_eval_steps: int | None = None,
        n_episodes: int | None = None,
        deterministic: bool = True,
        seed: int | None = 0,
        max_episode_steps: int = 100_000,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if not isinstance(eval_every_steps, int) or eval_every_steps <= 0:
            raise ValueError(f"eval_every_steps must be a positive int, got {eval_every_steps!r}")
        if (n_eval_steps is None) == (n_episodes is None):
            raise ValueError("give exactly one of n_eval_steps and n_episodes")
        for name, value in (("n_eval_steps", n_eval_steps), ("n_episodes", n_episodes)):
            if value is not None and (not isinstance(value, int) or value <= 0):
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if isinstance(eval_env, str):
            from wrappers import get_spec

            _, with_resets = get_spec(eval_env)
            if n_episodes is not None and not with_resets:
                raise ValueError(
                    f"eval_env {eval_env!r} has no time-based resets, so episodes may never end; "
                    "use its -reset version or n_eval_steps"
                )
        elif not isinstance(eval_env, gym.Env):
            raise TypeError(f"eval_env must be a task name or a gymnasium.Env, got {eval_env!r}")
        self._eval_env_arg = eval_env
        self.eval_env: gym.Env | None = None
        self.eval_every_steps = eval_every_steps
        self.n_eval_steps = n_eval_steps
        self.n_episodes = n_episodes
        self.deterministic = deterministic
        self.seed = seed
        self.max_episode_steps = max_episode_steps
        self.n_evaluations = 0
        self.last_result: dict[str, float] = {}
        self._last_eval = 0
        self._seeded = False

    def _on_training_start(self) -> None:
        if self.eval_env is None:
            if isinstance(self._eval_env_arg, str):
                from wrappers import make_env

                self.eval_env = make_env(self._eval_env_arg)
            else:
                self.eval_env = self._eval_env_arg
        training = self.training_env.envs[0] if hasattr(self.training_env, "envs") else None
        if training is not None and self.eval_env is getattr(training, "unwrapped", None):
            raise ValueError("eval_env must be a separate copy, not the training environment")
        self._last_eval = self.num_timesteps

    def _reset(self) -> Any:
        assert self.eval_env is not None  # set in _on_training_start
        if not self._seeded:
            self._seeded = True
            obs, _ = self.eval_env.reset(seed=self.seed)
        else:
            obs, _ = self.eval_env.reset()
        return obs

    def evaluate(self) -> dict[str, float]:
        """Run one evaluation now and return its values (keys without the ``eval/`` prefix)."""
        assert self.eval_env is not None
        assert self.model is not None
        obs = self._reset()
        steps = episodes = episode_steps = 0
        total = total_original = episode_return = 0.0
        returns: list[float] = []
        while True:
            action, _ = self.model.predict(obs, deterministic=self.deterministic)
            obs, reward, terminated, truncated, info = self.eval_env.step(action)
            original = float(info.get("original_reward", reward))
            steps += 1
            episode_steps += 1
            total += float(reward)
            total_original += original
            episode_return += original
            if terminated or truncated or episode_steps >= self.max_episode_steps:
                episodes += 1
                returns.append(episode_return)
                episode_return = 0.0
                episode_steps = 0
                if self.n_episodes is not None and episodes >= self.n_episodes:
                    break
                obs = self._reset()
            if self.n_eval_steps is not None and steps >= self.n_eval_steps:
                break
        return {
            "avg_reward": total / steps,
            "avg_original_reward": total_original / steps,
            "return_original": float(np.mean(returns)) if returns else episode_return,
            "episodes": float(episodes),
            "steps": float(steps),
        }

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last_eval >= self.eval_every_steps:
            self._last_eval = self.num_timesteps
            result = self.evaluate()
            for key, value in result.items():
                self.logger.record(f"eval/{key}", value)
            self.last_result = {**result, "step": float(self.num_timesteps)}
            self.n_evaluations += 1
            if self.verbose:
                print(f"step {self.num_timesteps}: deployed avg reward {result['avg_reward']:.4f}")
        return True

    def _on_training_end(self) -> None:
        if self.eval_env is not None and isinstance(self._eval_env_arg, str):
            self.eval_env.close()
            self.eval_env = None
