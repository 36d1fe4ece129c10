"""Periodic network resets: what is re-drawn, what is kept, the variants, the saved schedule."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC
from sb3_continuing.interventions.network_reset import NetworkReset, reinitialize_
from sb3_continuing.sac.callbacks import NetworkResetCallback

TINY = dict(policy_kwargs=dict(net_arch=[16]), batch_size=8, seed=0, learning_starts=20)


def _params(module: th.nn.Module) -> list[th.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def _model(**kwargs) -> ContinuingSAC:
    return ContinuingSAC("MlpPolicy", CountingEnv(), **{**TINY, **kwargs})


def test_a_reset_redraws_actor_and_critics_and_keeps_alpha() -> None:
    model = _model(network_reset_interval=50)
    model.learn(49)
    actor, critic = _params(model.actor), _params(model.critic)
    log_alpha = model.log_ent_coef.detach().clone()
    assert model.actor.optimizer.state  # Adam has moments before the reset
    model.learning_starts = 10**6  # no gradient step after the reset, to see its result alone
    model.learn(1, reset_num_timesteps=False)  # step 50: the reset
    assert model.network_reset_state.resets_done == 1
    assert model.network_reset_state.next_reset_step == 100
    assert all(not th.equal(a, b) for a, b in zip(actor, model.actor.parameters(), strict=True))
    assert all(not th.equal(a, b) for a, b in zip(critic, model.critic.parameters(), strict=True))
    for p, q in zip(model.critic.parameters(), model.critic_target.parameters(), strict=True):
        assert th.equal(p, q)  # targets copied from the new critics
    assert not model.actor.optimizer.state  # fresh optimizers
    assert not model.critic.optimizer.state
    assert th.equal(model.log_ent_coef.detach(), log_alpha)  # α kept


def test_reinitialize_draws_from_the_layers_own_initializer() -> None:
    layer = th.nn.Linear(200, 50)
    with th.no_grad():
        layer.weight.fill_(7.0)
    assert reinitialize_(layer) == 1
    bound = 1 / np.sqrt(200)  # kaiming-uniform(a=√5) of nn.Linear: U(−1/√fan_in, 1/√fan_in)
    assert float(layer.weight.abs().max()) <= bound
    assert float(layer.weight.std()) == pytest.approx(bound / np.sqrt(3), rel=0.05)


class ScaledExtractor(BaseFeaturesExtractor):
    """A learned scale on the observation: a parameter, but no reset_parameters()."""

    def __init__(self, observation_space: spaces.Box) -> None:
        super().__init__(observation_space, features_dim=int(observation_space.shape[0]))
        self.scale = th.nn.Parameter(th.ones(self.features_dim))

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return observations * self.scale


def test_a_layer_without_reset_parameters_changes_nothing() -> None:
    net = th.nn.Sequential(th.nn.Linear(3, 4), ScaledExtractor(spaces.Box(-1, 1, (4,))))
    before = _params(net)
    message = "cannot re-initialize net.1 (ScaledExtractor): it has parameters but no reset"
    with pytest.raises(TypeError, match=re.escape(message)):
        reinitialize_(net, "net")
    assert all(th.equal(a, b) for a, b in zip(before, net.parameters(), strict=True))


def test_network_resets_on_such_a_layer_are_refused_when_switched_on() -> None:
    """At construction and at enable_network_resets, not at the first reset steps later."""
    scaled = dict(policy_kwargs=dict(net_arch=[16], features_extractor_class=ScaledExtractor))
    message = r"^cannot re-initialize actor\.features_extractor \(ScaledExtractor\)"
    with pytest.raises(TypeError, match=message):
        _model(network_reset_interval=50, **scaled)
    model = _model(**scaled)
    with pytest.raises(TypeError, match=message):
        model.enable_network_resets(50)
    assert model.network_reset_state is None
    model.learn(30)  # and it trains on without resets


def test_alpha_variant_draws_alpha_and_stops_tuning_it() -> None:
    model = _model(network_reset_interval=30, network_reset_variant="alpha")
    model.learn(29)
    assert float(model.log_ent_coef.detach()) == 0.0  # not tuned before the first reset either
    model.learn(1, reset_num_timesteps=False)
    alpha = float(model.log_ent_coef.detach().exp())
    assert 0.01 <= alpha <= 1.0
    assert alpha != pytest.approx(1.0)
    model.learn(20, reset_num_timesteps=False)  # 20 gradient steps, no temperature update
    assert float(model.log_ent_coef.detach().exp()) == pytest.approx(alpha, rel=1e-6)


def test_target_entropy_variant_draws_the_target_and_keeps_tuning() -> None:
    model = _model(network_reset_interval=30, network_reset_variant="target_entropy")
    assert model.target_entropy == -1.0  # SB3's −|A| until the first reset
    model.learn(30)
    assert -1.0 <= model.target_entropy <= 0.675
    assert model.target_entropy != -1.0
    log_alpha = model.log_ent_coef.detach().clone()
    model.learn(10, reset_num_timesteps=False)
    assert not th.equal(model.log_ent_coef.detach(), log_alpha)  # still auto-tuned


def test_draws_come_from_their_ranges() -> None:
    schedule = NetworkReset(interval=1, seed=0)
    alphas = [schedule.draw_alpha() for _ in range(2000)]
    entropies = [schedule.draw_target_entropy(4) for _ in range(2000)]
    assert 0.01 <= min(alphas) < 0.03
    assert 0.98 < max(alphas) <= 1.0
    assert -4.0 <= min(entropies) < -3.9
    assert 2.6 < max(entropies) <= 2.7


def test_schedule_and_generator_survive_save_and_load(tmp_path) -> None:
    model = _model(network_reset_interval=40, network_reset_variant="alpha")
    model.learn(45)
    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip", env=CountingEnv())
    assert loaded.network_reset_state.next_reset_step == 80
    assert loaded.network_reset_state.resets_done == 1
    assert loaded.network_reset_state.draw_alpha() == model.network_reset_state.draw_alpha()
    alpha = float(model.log_ent_coef.detach())
    assert float(loaded.log_ent_coef.detach()) == alpha


def test_callback_and_keyword_reset_at_the_same_steps() -> None:
    by_keyword = _model(network_reset_interval=25)
    by_keyword.learn(60)
    by_callback = _model()
    by_callback.learn(60, callback=NetworkResetCallback(25))
    for model in (by_keyword, by_callback):
        assert model.network_reset_state.resets_done == 2
        assert model.network_reset_state.next_reset_step == 75
    for a, b in zip(by_keyword.actor.parameters(), by_callback.actor.parameters(), strict=True):
        assert th.equal(a, b)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(network_reset_interval=0), "network_reset_interval must be a positive int"),
        (
            dict(network_reset_interval=10, network_reset_variant="entropy"),
            "network_reset_variant must be one of keep_alpha, alpha, target_entropy",
        ),
    ],
)
def test_bad_reset_arguments_name_the_culprit(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        _model(**kwargs)
