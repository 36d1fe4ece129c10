"""Deployed evaluation on a separate copy of the task."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.evaluation import DeployedEvalCallback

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
