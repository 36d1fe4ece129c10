"""Evaluation of a policy on a task that never ends, and deployed evaluation during training.

SB3's ``evaluate_policy`` (and so ``EvalCallback``) counts *episodes*: on a ``-noreset``
task an episode never ends (no time limit, and state-based resets may never come), so it
never returns, and says nothing. A continuing task is evaluated over a number of **steps**
instead. :func:`evaluate_continuing` runs the policy for ``n_steps`` steps and returns

========================= ==============================================================
key                       value
========================= ==============================================================
``avg_reward``            mean learning reward per step
``avg_original_reward``   mean ``info["original_reward"]`` per step (the stock task's reward)
``return_original``       mean original-reward return between resets that ended (the
                          unfinished stretch's if none did)
``goal_reaches``          steps with ``info["goal_reached"]`` (goal tasks; else 0)
``state_resets``          state-based resets (``terminated``, e.g. a fall)
``time_resets``           time-based resets (``truncated``; only ``-reset`` tasks have them)
``episodes``              resets of either kind (stretches between resets that ended)
``steps``                 steps evaluated (``n_steps`` times the number of envs)
========================= ==============================================================

The environment is reset once, before the first step; after that only the task resets it,
as it does while training (a ``-reset`` task's time-based resets, any task's state-based
resets, through SB3's ``VecEnv`` auto-reset). The command ``python -m sb3_continuing.evaluate
RUN_DIR --steps N`` does this for a run folder (:mod:`sb3_continuing.cli.evaluate`).

Online performance (the ``continuing/*`` curves) measures the agent while it learns, on the
one embodiment that never resets. The EARL benchmark (Sharma et al. 2021) also reports
*deployed* performance: the policy evaluated on a copy of the task that does reset.
:class:`DeployedEvalCallback` does that every ``eval_every_steps`` steps and logs each value
above as ``eval/<key>``.

The training environment is never touched: the copy has its own simulator and seed, and the
training run's observation and step count do not change. With ``deterministic=True`` (the
default) the policy's mean action is used, which draws no random numbers, so the training
trajectory is the same with and without the callback.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, unwrap_vec_normalize

from sb3_continuing.common.step_metrics import reset_kinds

__all__ = ["DeployedEvalCallback", "evaluate_continuing"]


def _as_vec_env(env: gym.Env | VecEnv) -> VecEnv:
    if isinstance(env, VecEnv):
        return env
    if isinstance(env, gym.Env):
        return DummyVecEnv([lambda: env])
    raise TypeError(f"env must be a gymnasium.Env or an SB3 VecEnv, got {env!r}")


def _positive_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive int, got {value!r}")


def _rollout(
    model: BaseAlgorithm,
    venv: VecEnv,
    obs: Any,
    deterministic: bool,
    n_steps: int | None = None,
    n_episodes: int | None = None,
    max_episode_steps: int | None = None,
) -> dict[str, float]:
    """Act from ``obs`` until ``n_steps`` steps (of every env) or ``n_episodes`` resets.

    The env resets itself when the task ends an episode (``VecEnv`` auto-reset); only a
    stretch longer than ``max_episode_steps`` is cut here, by ``venv.reset()`` (one env).
    """
    n_envs = venv.num_envs
    normalizer = unwrap_vec_normalize(venv)  # rewards as the task gives them, not normalized
    steps = episodes = state_resets = time_resets = goal_reaches = 0
    total = total_original = 0.0
    stretch_return = np.zeros(n_envs)
    stretch_steps = np.zeros(n_envs, dtype=int)
    returns: list[float] = []
    while True:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, rewards, dones, infos = venv.step(action)
        if normalizer is not None:
            rewards = normalizer.get_original_reward()
        rewards = np.asarray(rewards, dtype=np.float64).reshape(-1)
        original = np.array(
            [float(info.get("original_reward", r)) for r, info in zip(rewards, infos, strict=True)]
        )
        terminated, truncated = reset_kinds(dones, infos)
        state_resets += int(terminated.sum())
        time_resets += int(truncated.sum())
        goal_reaches += sum(int(bool(info.get("goal_reached", False))) for info in infos)
        total += float(rewards.sum())
        total_original += float(original.sum())
        stretch_return += original
        stretch_steps += 1
        steps += 1
        ended = np.asarray(dones, dtype=bool)
        cut = (
            ~ended & (stretch_steps >= max_episode_steps)
            if max_episode_steps is not None
            else np.zeros(n_envs, dtype=bool)
        )
        for i in np.flatnonzero(ended | cut):
            episodes += 1
            returns.append(float(stretch_return[i]))
            stretch_return[i] = 0.0
            stretch_steps[i] = 0
        if n_episodes is not None and episodes >= n_episodes:
            break
        if cut.any():
            obs = venv.reset()
        if n_steps is not None and steps >= n_steps:
            break
    n = steps * n_envs
    return {
        "avg_reward": total / n,
        "avg_original_reward": total_original / n,
        "return_original": float(np.mean(returns)) if returns else float(stretch_return.mean()),
        "goal_reaches": float(goal_reaches),
        "state_resets": float(state_resets),
        "time_resets": float(time_resets),
        "episodes": float(episodes),
        "steps": float(n),
    }


def evaluate_continuing(
    model: BaseAlgorithm,
    env: gym.Env | VecEnv,
    n_steps: int,
    deterministic: bool = True,
    seed: int | None = None,
) -> dict[str, float]:
    """Run the policy for ``n_steps`` steps on a task that may never end; return its averages.

    The continuing counterpart of SB3's ``evaluate_policy``, which waits for episodes to end
    and so never returns on a ``-noreset`` task. ``env`` is reset once, before the first step;
    after that only the task resets it (time-based resets of a ``-reset`` task, state-based
    resets of any task), and each reset is counted by its kind. With a ``VecNormalize``, the
    rewards are the task's own (``get_original_reward()``), not the normalized ones.

    >>> from sb3_continuing import ContinuingSAC, evaluate_continuing, make_env
    >>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"))
    >>> result = evaluate_continuing(model, make_env("ContinuingReacher-noreset"), 100, seed=0)
    >>> result["steps"], result["time_resets"]
    (100.0, 0.0)

    :param model: an SB3 model (anything with ``predict``).
    :param env: a ``gymnasium.Env`` (wrapped in a ``DummyVecEnv``) or a ``VecEnv``, not the
        one the model is training on (it is reset).
    :param n_steps: steps to run; with a ``VecEnv`` of ``k`` envs, ``n_steps`` steps of each.
    :param deterministic: act with the policy's mean action (no exploration noise).
    :param seed: seed of the reset before the first step (``None``: not seeded).
    :return: ``avg_reward``, ``avg_original_reward``, ``return_original``, ``goal_reaches``,
        ``state_resets``, ``time_resets``, ``episodes``, ``steps`` (the module's table).
    """
    _positive_int("n_steps", n_steps)
    venv = _as_vec_env(env)
    if seed is not None:
        venv.seed(int(seed))
    obs = venv.reset()
    return _rollout(model, venv, obs, deterministic, n_steps=int(n_steps))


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
        self._venv: VecEnv | None = None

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
        self._venv = _as_vec_env(self.eval_env)
        self._last_eval = self.num_timesteps

    def evaluate(self) -> dict[str, float]:
        """Run one evaluation now and return its values (keys without the ``eval/`` prefix).

        The copy is reset first (seeded with ``seed`` the first time only), so each
        evaluation starts from the task's start state.
        """
        assert self._venv is not None  # set in _on_training_start
        assert self.model is not None
        if not self._seeded:
            self._seeded = True
            if self.seed is not None:
                self._venv.seed(self.seed)
        return _rollout(
            self.model,
            self._venv,
            self._venv.reset(),
            self.deterministic,
            n_steps=self.n_eval_steps,
            n_episodes=self.n_episodes,
            max_episode_steps=self.max_episode_steps,
        )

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
            self._venv = None
