"""ContinuingSAC: reset transitions, R̄, the differential TD target, save/load, learning smoke."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.sac.average_reward import AverageReward

TINY = dict(policy_kwargs=dict(net_arch=[16, 16]), batch_size=8, seed=0)


def _collect(env: gym.Env, steps: int, **kwargs) -> ContinuingSAC:
    """Random-action collection only (learning never starts)."""
    model = ContinuingSAC("MlpPolicy", env, learning_starts=10**9, **{**TINY, **kwargs})
    model.learn(steps)
    return model


def test_critic_target_matches_hand_computed_value(monkeypatch: pytest.MonkeyPatch) -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), gamma=0.5, ent_coef=0.1, **TINY)
    model.r_bar = 0.25
    batch = ReplayBufferSamples(
        observations=th.zeros(2, 2),
        actions=th.zeros(2, 1),
        next_observations=th.ones(2, 2),
        dones=th.zeros(2, 1),
        rewards=th.tensor([[1.0], [-2.0]]),
    )
    # a′ ~ π(·|s′) with log π(a′|s′) = −1 and −3; target critics give Q̄₁ = (2, 5), Q̄₂ = (3, 4)
    monkeypatch.setattr(
        model, "_action_log_prob", lambda obs: (th.zeros(2, 1), th.tensor([-1.0, -3.0]))
    )

    def target_critics(critic, obs, act):
        assert critic is model.critic_target
        return th.tensor([[2.0], [5.0]]), th.tensor([[3.0], [4.0]])

    monkeypatch.setattr(model, "_q_values", target_critics)
    target = model._critic_target(batch, model.ent_coef_tensor)
    # y = r − R̄ + γ·(min Q̄ − α·log π):  1 − 0.25 + 0.5·(2 + 0.1) = 1.8
    #                                    −2 − 0.25 + 0.5·(4 + 0.3) = −0.1
    np.testing.assert_allclose(target.numpy().ravel(), [1.8, -0.1], rtol=1e-6)


def test_r_bar_tracks_a_constant_reward_at_its_step_size() -> None:
    model = _collect(CountingEnv(reward=2.0), 300, r_bar_step_size=0.01)
    # R̄_N = c·(1 − (1 − α)^N) from R̄₀ = 0
    assert model.r_bar == pytest.approx(2.0 * (1 - 0.99**300), rel=1e-9)


def test_td_estimator_moves_r_bar_by_the_mean_td_error() -> None:
    r_bar = AverageReward(step_size=0.1, estimator="td")
    r_bar.observe_rewards(np.array([5.0]))  # ignored by the TD rule
    r_bar.observe_td_errors(2.0)
    assert r_bar.value == pytest.approx(0.2)


def test_state_based_reset_is_stored_as_a_transition_to_the_post_reset_state() -> None:
    model = _collect(CountingEnv(terminate_every=5), 12)
    buf = model.replay_buffer
    obs, next_obs = buf.observations[:12, 0], buf.next_observations[:12, 0]
    # step 5 ends in a state-based reset: next state is the first state after it, [0, 1]
    np.testing.assert_array_equal(obs[4], [4, 0])
    np.testing.assert_array_equal(next_obs[4], [0, 1])
    # everywhere the stored next observation is the next stored observation
    np.testing.assert_array_equal(next_obs[:-1], obs[1:])
    assert not buf.dones[:12].any()
    assert model.step_metrics.state_resets == 2


def test_time_based_reset_stores_the_pre_reset_observation() -> None:
    env = gym.wrappers.TimeLimit(CountingEnv(), max_episode_steps=7)
    model = _collect(env, 10)
    buf = model.replay_buffer
    np.testing.assert_array_equal(buf.observations[6, 0], [6, 0])
    np.testing.assert_array_equal(buf.next_observations[6, 0], [7, 0])  # s_T, not the reset state
    np.testing.assert_array_equal(buf.observations[7, 0], [0, 1])  # the agent goes on from reset
    assert not buf.dones[:10].any()
    samples = buf.sample(64)
    assert float(samples.dones.abs().sum()) == 0.0
    assert model.step_metrics.time_resets == 1


def test_a_fall_of_stock_hopper_becomes_a_reset_transition() -> None:
    model = _collect(gym.make("Hopper-v5"), 400)
    buf = model.replay_buffer
    n = 400
    assert model.step_metrics.state_resets > 0, "random actions should make the hopper fall"
    # no time limit reached in 400 steps: the stream is continuous across every fall
    np.testing.assert_array_equal(buf.next_observations[: n - 1, 0], buf.observations[1:n, 0])
    assert not buf.dones[:n].any()


def test_save_load_round_trip_keeps_r_bar_and_new_arguments(tmp_path) -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(reward=3.0),
        learning_starts=20,
        r_bar_step_size=0.05,
        r_bar_estimator="ema",
        log_interval_steps=17,
        critic_learning_rate=1e-4,
        ent_coef_learning_rate=2e-4,
        **TINY,
    )
    model.learn(60)
    path = tmp_path / "model.zip"
    model.save(path)
    loaded = ContinuingSAC.load(path, env=CountingEnv(reward=3.0))
    assert loaded.r_bar == model.r_bar != 0.0
    assert loaded.r_bar_step_size == 0.05
    assert loaded.log_interval_steps == 17
    assert loaded.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert loaded.ent_coef_optimizer.param_groups[0]["lr"] == pytest.approx(2e-4)
    assert loaded.actor.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4)
    obs = np.array([[1.0, 2.0]], dtype=np.float32)
    np.testing.assert_allclose(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    loaded.learn(30, reset_num_timesteps=False)  # and it goes on learning
    assert loaded.num_timesteps == 90


def test_separate_learning_rates_are_applied() -> None:
    model = ContinuingSAC(
        "MlpPolicy", CountingEnv(), critic_learning_rate=1e-4, ent_coef_learning_rate=1e-3, **TINY
    )
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.ent_coef_optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(r_bar_step_size=-1.0), "r_bar_step_size must be in (0, 1]"),
        (dict(r_bar_estimator="median"), "r_bar_estimator must be one of ema, td"),
        (dict(log_interval_steps=0), "log_interval_steps must be a positive int"),
        (dict(critic_learning_rate=-1e-3), "critic_learning_rate must be positive"),
    ],
)
def test_bad_arguments_name_the_culprit(kwargs: dict, message: str) -> None:
    args = {**TINY, **kwargs}
    with pytest.raises(ValueError, match=re.escape(message)):
        ContinuingSAC("MlpPolicy", CountingEnv(), **args)


def test_discrete_actions_are_refused() -> None:
    with pytest.raises((TypeError, AssertionError)):
        ContinuingSAC("MlpPolicy", gym.make("CartPole-v1"))


def test_learning_smoke_on_continuing_reacher() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        make_env("ContinuingReacher-reset"),
        learning_starts=100,
        batch_size=32,
        policy_kwargs=dict(net_arch=[32, 32]),
        log_interval_steps=100,
        seed=1,
    )
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(400)
    after = list(model.actor.parameters())
    assert any(not th.equal(a, b) for a, b in zip(before, after, strict=True))
    assert model.num_timesteps == 400
    assert np.isfinite(model.logger.name_to_value.get("train/critic_loss", 0.0))
    assert model.step_metrics.time_resets == 400 // 50


def test_load_without_an_env_predicts(tmp_path) -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), learning_starts=10, **TINY)
    model.learn(20)
    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip")
    obs = np.array([1.0, 0.0], dtype=np.float32)
    np.testing.assert_allclose(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    assert loaded.r_bar == model.r_bar
