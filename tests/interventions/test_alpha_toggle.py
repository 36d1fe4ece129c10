"""α̃-toggle and Q-scaled objective: periods, the pause of temperature updates, η_Q by hand."""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC
from sb3_continuing.interventions.alpha_toggle import AlphaToggle
from sb3_continuing.interventions.q_scaling import QScale
from sb3_continuing.sac.callbacks import AlphaToggleCallback

TINY = dict(policy_kwargs=dict(net_arch=[16]), batch_size=8, seed=0)


class ScheduledRewardEnv(gym.Env[np.ndarray, np.ndarray]):
    """Reward ``rewards[t]`` at step t (then the last one forever); 2-D actions."""

    def __init__(self, rewards: list[float]) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.rewards = rewards
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action: np.ndarray):
        r = self.rewards[min(self.t, len(self.rewards) - 1)]
        self.t += 1
        return np.array([self.t, r], dtype=np.float32), r, False, False, {}


def test_toggle_turns_on_after_a_worse_period_and_off_after_a_better_one() -> None:
    toggle = AlphaToggle(alpha_tilde=0.05, period=3)
    toggle.observe_rewards(np.array([1.0, 2.0, 3.0]))  # period 1: mean 2
    assert not toggle.on
    assert toggle.newest_mean == pytest.approx(2.0)
    toggle.observe_rewards(np.array([1.0, 1.0]))  # period 2 not complete yet
    assert not toggle.on
    toggle.observe_rewards(np.array([1.0]))  # period 2: mean 1 ≤ 2 → on
    assert toggle.on
    assert toggle.previous_mean == pytest.approx(2.0)
    toggle.observe_rewards(np.array([1.0, 1.0, 1.0]))  # mean 1 ≤ 1 (equal) → stays on
    assert toggle.on
    toggle.observe_rewards(np.array([1.0, 1.0, 1.3]))  # mean 1.1 > 1 → off
    assert not toggle.on
    assert toggle.periods_completed == 4
    assert toggle.switches == 2


def test_toggle_window_fraction_counts_the_steps_after_the_switch() -> None:
    toggle = AlphaToggle(period=10)
    toggle.observe_rewards(np.r_[np.ones(10), np.zeros(20)])  # on from the end of step 20
    assert toggle.pop_window_fraction() == pytest.approx(11 / 30)
    toggle.observe_rewards(np.zeros(5))
    assert toggle.pop_window_fraction() == 1.0


def test_eta_q_after_hand_made_batches() -> None:
    scale = QScale()
    assert scale.eta_q == 1.0  # η_Q,−1
    # 0, 1, ..., 20: P5 = 1, P95 = 19 (linear interpolation) → 0.99·1 + 0.01·18
    assert scale.update(th.arange(21.0).reshape(-1, 1)) == pytest.approx(1.17)
    # spread 0.5 < 1 → floor 1: 0.99·1.17 + 0.01·1
    assert scale.update(th.tensor([3.0, 3.5, 3.25])) == pytest.approx(0.99 * 1.17 + 0.01)


def test_q_scaled_policy_loss_with_the_toggle_on_uses_alpha_tilde() -> None:
    model = ContinuingSAC(
        "MlpPolicy", ScheduledRewardEnv([0.0]), alpha_toggle=True, alpha_tilde=0.5, **TINY
    )
    assert model.q_scale is not None
    assert model.alpha_toggle_state is not None
    model.alpha_toggle_state.on = True
    min_q = th.arange(21.0).reshape(-1, 1)  # η_Q becomes 1.17
    log_prob = th.full((21, 1), -2.0)
    actions = th.zeros(21, 2)
    loss = model._policy_loss(min_q, log_prob, actions, th.tensor(0.9))
    # E[α̃·log π/|A| − Q/η_Q] = 0.5·(−2)/2 − mean(Q)/1.17 = −0.5 − 10/1.17
    assert float(loss) == pytest.approx(-0.5 - 10 / 1.17, rel=1e-6)
    model.alpha_toggle_state.on = False  # α = 0.9 instead; η_Q moves on to 0.99·1.17 + 0.18
    eta = 0.99 * 1.17 + 0.01 * 18
    loss = model._policy_loss(min_q, log_prob, actions, th.tensor(0.9))
    assert float(loss) == pytest.approx(0.9 * -1.0 - 10 / eta, rel=1e-6)


def test_q_scaling_can_be_switched_off_and_on_separately() -> None:
    assert ContinuingSAC("MlpPolicy", CountingEnv(), **TINY).q_scale is None
    assert (
        ContinuingSAC(
            "MlpPolicy", CountingEnv(), alpha_toggle=True, q_scaled_objective=False, **TINY
        ).q_scale
        is None
    )
    assert (
        ContinuingSAC("MlpPolicy", CountingEnv(), q_scaled_objective=True, **TINY).q_scale
        is not None
    )


def _toggle_model(rewards: list[float], **kwargs) -> ContinuingSAC:
    settings = dict(
        alpha_toggle=True, alpha_toggle_period=10, learning_starts=25, log_interval_steps=30
    )
    return ContinuingSAC("MlpPolicy", ScheduledRewardEnv(rewards), **{**TINY, **settings, **kwargs})


def test_temperature_updates_stop_while_the_toggle_is_on() -> None:
    # period 1 pays 1, period 2 pays 0: on from step 20 for good (0 ≤ 0 afterwards)
    model = _toggle_model([1.0] * 10 + [0.0])
    model.learn(20)
    assert model.alpha_toggle_state.on
    before = model.log_ent_coef.detach().clone()
    model.learn(40, reset_num_timesteps=False)  # 15 gradient steps, all with the toggle on
    assert th.equal(model.log_ent_coef.detach(), before)
    assert model.logger.name_to_value["train/eta_q"] > 0


def test_temperature_updates_go_on_while_the_toggle_is_off() -> None:
    model = _toggle_model(list(np.arange(1000.0)))  # every period beats the last: off
    model.learn(60)
    assert not model.alpha_toggle_state.on
    assert float(model.log_ent_coef.detach()) != 0.0  # log α moved from its initial log(1)
    assert model.last_window["continuing/toggle_on"] == 0.0


def test_toggle_on_is_logged_as_a_fraction_of_the_window() -> None:
    model = _toggle_model([1.0] * 10 + [0.0], learning_starts=10**6)
    model.learn(30)
    assert model.last_window["continuing/toggle_on"] == pytest.approx(11 / 30)


def test_toggle_state_and_eta_q_survive_save_and_load(tmp_path) -> None:
    model = _toggle_model([1.0] * 10 + [0.0] * 7 + [2.0])
    model.learn(47)  # 7 steps into the 5th period
    state = model.alpha_toggle_state
    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip", env=ScheduledRewardEnv([0.0]))
    got = loaded.alpha_toggle_state
    assert (got.on, got.period_steps, got.period_sum, got.newest_mean, got.previous_mean) == (
        state.on,
        7,
        state.period_sum,
        state.newest_mean,
        state.previous_mean,
    )
    assert loaded.q_scale.eta_q == model.q_scale.eta_q != 1.0
    assert loaded.alpha_tilde == 0.02
    assert loaded.alpha_toggle_period == 10


def test_callback_and_keyword_are_one_mechanism() -> None:
    rewards = [1.0] * 10 + [0.0] * 10 + [3.0]
    by_keyword = _toggle_model(rewards)
    by_keyword.learn(60)
    by_callback = ContinuingSAC(
        "MlpPolicy", ScheduledRewardEnv(rewards), learning_starts=25, log_interval_steps=30, **TINY
    )
    by_callback.learn(60, callback=AlphaToggleCallback(alpha_tilde=0.02, period=10))
    assert vars(by_callback.alpha_toggle_state) == vars(by_keyword.alpha_toggle_state)
    for a, b in zip(by_keyword.policy.parameters(), by_callback.policy.parameters(), strict=True):
        assert th.equal(a, b)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(alpha_tilde=0.0), "alpha_tilde must be a positive float"),
        (dict(alpha_toggle_period=0), "alpha_toggle_period must be a positive int"),
        (dict(alpha_toggle="yes"), "alpha_toggle must be a bool"),
    ],
)
def test_bad_toggle_arguments_name_the_culprit(kwargs: dict, message: str) -> None:
    with pytest.raises((ValueError, TypeError), match=re.escape(message)):
        ContinuingSAC("MlpPolicy", CountingEnv(), **{**TINY, **kwargs})
