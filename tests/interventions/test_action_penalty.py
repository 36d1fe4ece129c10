"""Action penalties: −τ‖a‖² on the reward (wrapper and keyword agree), λ‖a‖₂ on the policy loss."""

from __future__ import annotations

import re
import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_continuing import ContinuingSAC
from wrappers.action_penalty import ActionPenaltyReward, action_penalty, unit_action

TINY = dict(policy_kwargs=dict(net_arch=[16]), batch_size=8, seed=0)


class WideActionEnv(gym.Env[np.ndarray, np.ndarray]):
    """Constant reward 1; actions in [−2, 2]²; observation [step, 0]."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float32)
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action: np.ndarray):
        self.t += 1
        return np.array([self.t, 0.0], dtype=np.float32), 1.0, False, False, {}


def test_wrapper_subtracts_tau_times_the_squared_unit_action_norm() -> None:
    env = ActionPenaltyReward(WideActionEnv(), tau=0.1)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([1.0, -2.0], dtype=np.float32))
    # a in [−1, 1]: (0.5, −1); ‖a‖² = 1.25; r = 1 − 0.1·1.25
    assert reward == pytest.approx(0.875)
    assert info["reward_action_penalty"] == pytest.approx(-0.125)
    assert info["original_reward"] == 1.0


def test_unit_action_and_penalty_by_hand() -> None:
    low, high = np.array([-2.0, 0.0]), np.array([2.0, 4.0])
    np.testing.assert_allclose(unit_action(np.array([1.0, 1.0]), low, high), [0.5, -0.5])
    np.testing.assert_allclose(action_penalty(np.array([[0.5, -0.5]]), 2.0), [-1.0])


def test_keyword_penalizes_stored_rewards_and_r_bar_follows_them() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        WideActionEnv(),
        reward_action_penalty=0.2,
        learning_starts=10**6,
        r_bar_step_size=0.1,
        **TINY,
    )
    model.learn(30)
    buf = model.replay_buffer
    actions = buf.actions[:30, 0]  # in [−1, 1]
    expected = 1.0 - 0.2 * np.square(actions).sum(axis=1)
    np.testing.assert_allclose(buf.rewards[:30, 0], expected, rtol=1e-6)
    assert (expected < 1.0).all()
    r_bar = 0.0
    for r in buf.rewards[:30, 0]:
        r_bar = 0.9 * r_bar + 0.1 * float(r)
    assert model.r_bar == pytest.approx(r_bar, rel=1e-6)
    # the logged learning reward is the penalized one; the task's reward stays 1 per step
    assert model.step_metrics.total_reward == pytest.approx(float(expected.sum()), rel=1e-5)
    window = model.step_metrics.window_summary()  # steps 1..30 of a 1,000-step window
    assert window["continuing/avg_task_reward"] == pytest.approx(1.0)
    assert window["continuing/avg_reward"] == pytest.approx(float(expected.mean()), rel=1e-5)


def test_wrapper_and_keyword_give_the_same_rewards() -> None:
    common = dict(learning_starts=10**6, **TINY)
    by_keyword = ContinuingSAC("MlpPolicy", WideActionEnv(), reward_action_penalty=0.05, **common)
    by_wrapper = ContinuingSAC(
        "MlpPolicy", ActionPenaltyReward(WideActionEnv(), tau=0.05), **common
    )
    by_keyword.learn(20)
    by_wrapper.learn(20)
    np.testing.assert_array_equal(
        by_keyword.replay_buffer.actions[:20], by_wrapper.replay_buffer.actions[:20]
    )
    np.testing.assert_allclose(
        by_keyword.replay_buffer.rewards[:20], by_wrapper.replay_buffer.rewards[:20], rtol=1e-6
    )


def test_policy_penalty_adds_lambda_times_the_mean_action_norm() -> None:
    model = ContinuingSAC("MlpPolicy", WideActionEnv(), **TINY)
    min_q, log_prob = th.tensor([[1.0], [2.0]]), th.tensor([[-1.0], [0.5]])
    actions = th.tensor([[0.6, 0.8], [0.0, 0.5]])  # norms 1 and 0.5
    base = model._policy_loss(min_q, log_prob, actions, th.tensor(0.1))
    model.policy_action_penalty = 0.3
    penalized = model._policy_loss(min_q, log_prob, actions, th.tensor(0.1))
    assert float(penalized - base) == pytest.approx(0.3 * 0.75, rel=1e-6)


def test_penalties_survive_save_and_load(tmp_path) -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        WideActionEnv(),
        reward_action_penalty=1e-3,
        policy_action_penalty=1e-4,
        **TINY,
    )
    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip", env=WideActionEnv())
    assert (loaded.reward_action_penalty, loaded.policy_action_penalty) == (1e-3, 1e-4)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(reward_action_penalty=-1.0), "reward_action_penalty must be a finite float >= 0"),
        (dict(policy_action_penalty=float("nan")), "policy_action_penalty must be a finite"),
    ],
)
def test_bad_penalties_name_the_culprit(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        ContinuingSAC("MlpPolicy", WideActionEnv(), **{**TINY, **kwargs})


def test_wrapper_refuses_a_negative_tau_and_loads_neither_torch_nor_sb3() -> None:
    with pytest.raises(ValueError, match="tau must be a finite float >= 0"):
        ActionPenaltyReward(WideActionEnv(), tau=-0.1)
    code = (
        "import sys, wrappers.action_penalty; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('torch', 'stable_baselines3')]; "
        "sys.exit(1 if bad else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False, timeout=120).returncode == 0
