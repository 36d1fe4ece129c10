"""Evaluation over steps (evaluate_continuing) and deployed evaluation on a separate copy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
from toy_envs import StepRewardEnv

from sb3_continuing import ContinuingSAC, DeployedEvalCallback, evaluate_continuing, make_env

TINY = dict(
    learning_starts=50,
    batch_size=32,
    buffer_size=1000,
    log_interval_steps=100,
    policy_kwargs=dict(net_arch=[32]),
)


def _model(seed: int = 0) -> ContinuingSAC:
    return ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"), seed=seed, **TINY)


def test_training_trajectory_is_untouched() -> None:
    plain = _model().learn(200)
    cb = DeployedEvalCallback("ContinuingReacher-reset", eval_every_steps=100, n_episodes=2)
    evaluated = _model().learn(200, callback=cb)
    n = plain.replay_buffer.pos
    assert n == evaluated.replay_buffer.pos == 200
    np.testing.assert_array_equal(
        plain.replay_buffer.observations[:n], evaluated.replay_buffer.observations[:n]
    )
    np.testing.assert_array_equal(
        plain.replay_buffer.actions[:n], evaluated.replay_buffer.actions[:n]
    )
    assert cb.n_evaluations == 2
    # two whole episodes of the -reset task (time-based reset every 50 steps)
    assert (cb.last_result["steps"], cb.last_result["episodes"]) == (100.0, 2.0)


def test_values_match_a_replay_by_hand() -> None:
    model = _model().learn(100)
    cb = DeployedEvalCallback(
        "ContinuingReacher-reset", eval_every_steps=10, n_eval_steps=70, seed=5
    )
    cb.init_callback(model)
    cb._on_training_start()
    result = cb.evaluate()
    env = make_env("ContinuingReacher-reset")
    obs, _ = env.reset(seed=5)
    rewards, originals, returns, ret = [], [], [], 0.0
    for _ in range(70):
        action, _ = model.predict(obs, deterministic=True)
        obs, r, terminated, truncated, info = env.step(action)
        rewards.append(r)
        originals.append(info["original_reward"])
        ret += info["original_reward"]
        if terminated or truncated:
            returns.append(ret)
            ret = 0.0
            obs, _ = env.reset()
    assert result["steps"] == 70
    assert result["episodes"] == 1  # one time-based reset at step 50
    assert result["avg_reward"] == pytest.approx(np.mean(rewards))
    assert result["avg_original_reward"] == pytest.approx(np.mean(originals))
    assert result["return_original"] == pytest.approx(returns[0])


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="exactly one of n_eval_steps and n_episodes"):
        DeployedEvalCallback("ContinuingReacher-reset", 100)
    with pytest.raises(ValueError, match="no time-based resets"):
        DeployedEvalCallback("ContinuingReacher-noreset", 100, n_episodes=1)
    with pytest.raises(ValueError, match="eval_every_steps must be a positive int"):
        DeployedEvalCallback("ContinuingReacher-reset", 0, n_eval_steps=10)
    with pytest.raises(ValueError, match="unknown task"):
        DeployedEvalCallback("Nope-reset", 10, n_eval_steps=10)


def _toy_model(env: gym.Env) -> ContinuingSAC:
    return ContinuingSAC("MlpPolicy", env, seed=0, **TINY)


def test_evaluate_continuing_state_based_resets_by_hand() -> None:
    env = StepRewardEnv(goal_every=2, terminate_at=4)
    result = evaluate_continuing(_toy_model(StepRewardEnv()), env, n_steps=10, seed=3)
    # rewards 1 2 3 4 | 1 2 3 4 | 1 2: a state-based reset after every 4th step
    assert result == {
        "avg_reward": 23 / 10,
        "avg_original_reward": 230 / 10,
        "return_original": 100.0,  # 10 + 20 + 30 + 40, both finished stretches
        "goal_reaches": 5.0,  # t = 2, 4, 2, 4, 2
        "state_resets": 2.0,
        "time_resets": 0.0,
        "episodes": 2.0,
        "steps": 10.0,
    }
    # reset once before the first step (seeded), then only by the task's two resets
    assert env.reset_calls == 3
    assert env.seeds == [3, None, None]


def test_evaluate_continuing_time_based_resets_by_hand() -> None:
    env = gym.wrappers.TimeLimit(StepRewardEnv(goal_every=5), max_episode_steps=3)
    result = evaluate_continuing(_toy_model(StepRewardEnv()), env, n_steps=7)
    # rewards 1 2 3 | 1 2 3 | 1: a time-based reset every 3 steps, no goal (t never reaches 5)
    assert result["avg_reward"] == pytest.approx(13 / 7)
    assert result["avg_original_reward"] == pytest.approx(130 / 7)
    assert (result["state_resets"], result["time_resets"], result["goal_reaches"]) == (0, 2, 0)
    assert result["return_original"] == 60.0


def test_evaluate_continuing_without_any_reset() -> None:
    env = StepRewardEnv(goal_every=2)
    result = evaluate_continuing(_toy_model(StepRewardEnv()), env, n_steps=5)
    assert result["avg_reward"] == 3.0  # 1 + 2 + 3 + 4 + 5 over 5 steps
    assert result["return_original"] == 150.0  # the unfinished stretch
    assert (result["episodes"], result["goal_reaches"], env.reset_calls) == (0, 2, 1)


def test_evaluate_continuing_reports_the_task_reward_under_vec_normalize() -> None:
    venv = VecNormalize(DummyVecEnv([lambda: StepRewardEnv(terminate_at=4)]), norm_reward=True)
    result = evaluate_continuing(_toy_model(StepRewardEnv()), venv, n_steps=10)
    assert result["avg_reward"] == pytest.approx(2.3)


def test_evaluate_continuing_returns_on_a_noreset_task_and_matches_a_replay() -> None:
    model = _model().learn(100)
    result = evaluate_continuing(model, make_env("ContinuingReacher-noreset"), 300, seed=1)
    env = make_env("ContinuingReacher-noreset")
    obs, _ = env.reset(seed=1)
    rewards, originals, reaches = [], [], 0
    for _ in range(300):
        action, _ = model.predict(obs, deterministic=True)
        obs, r, terminated, truncated, info = env.step(action)
        assert not terminated
        assert not truncated
        rewards.append(r)
        originals.append(info["original_reward"])
        reaches += int(info["goal_reached"])
    assert result["steps"] == 300
    assert result["avg_reward"] == pytest.approx(np.mean(rewards))
    assert result["avg_original_reward"] == pytest.approx(np.mean(originals))
    assert result["goal_reaches"] == reaches
    assert (result["state_resets"], result["time_resets"]) == (0, 0)


def test_evaluate_continuing_bad_input() -> None:
    model = _toy_model(StepRewardEnv())
    with pytest.raises(ValueError, match="n_steps must be a positive int, got 0"):
        evaluate_continuing(model, StepRewardEnv(), 0)
    with pytest.raises(TypeError, match=r"env must be a gymnasium\.Env or an SB3 VecEnv"):
        evaluate_continuing(model, "ContinuingReacher-noreset", 10)  # type: ignore[arg-type]


def test_deployed_eval_logs_resets_and_goal_reaches() -> None:
    cb = DeployedEvalCallback(
        gym.wrappers.TimeLimit(StepRewardEnv(goal_every=2, terminate_at=4), 3),
        eval_every_steps=100,
        n_eval_steps=9,
    )
    _toy_model(StepRewardEnv()).learn(100, callback=cb)
    # 1 2 3 (time) | 1 2 3 (time) | 1 2 3 (time): termination at 4 never comes
    assert cb.last_result["time_resets"] == 3
    assert cb.last_result["state_resets"] == 0
    assert cb.last_result["goal_reaches"] == 3


class _StepBudget(gym.Wrapper):
    """Raises once the wrapped env has taken ``budget`` steps: a bound on a loop that hangs."""

    def __init__(self, env: gym.Env, budget: int) -> None:
        super().__init__(env)
        self.budget, self.steps = budget, 0

    def step(self, action):  # type: ignore[no-untyped-def]
        self.steps += 1
        if self.steps > self.budget:
            raise TimeoutError(f"no episode ended in {self.budget} steps")
        return self.env.step(action)


def test_sb3_evaluate_policy_never_returns_on_a_noreset_task() -> None:
    """What README says: SB3's evaluate_policy waits for an episode that never ends."""
    from stable_baselines3.common.evaluation import evaluate_policy

    model = _model()
    bounded = _StepBudget(make_env("ContinuingReacher-noreset"), 2000)
    with pytest.raises(TimeoutError, match="no episode ended in 2000 steps"):
        evaluate_policy(model, bounded, n_eval_episodes=1, warn=False)
    env = _StepBudget(make_env("ContinuingReacher-noreset"), 2000)
    assert evaluate_continuing(model, env, 2000)["steps"] == 2000
