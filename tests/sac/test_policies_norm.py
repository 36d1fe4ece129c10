"""The policies: layer norm and pnorm through policy_kwargs (what they compute, where they sit),
SB3 parity, and the training-mode switch."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import SACPolicy
from torch import nn
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC
from sb3_continuing.sac.policies import (
    ContinuingMultiInputPolicy,
    ContinuingSACPolicy,
    PNorm,
    normalize_mlp,
)


def _model(**policy_kwargs) -> ContinuingSAC:
    return ContinuingSAC(
        "MlpPolicy",
        CountingEnv(),
        policy_kwargs=dict(net_arch=[16, 8], **policy_kwargs),
        seed=3,
        batch_size=8,
    )


def _types(seq: nn.Module) -> list[str]:
    return [type(m).__name__ for m in seq]


def test_without_net_norm_the_networks_are_sb3s() -> None:
    ours = _model()
    sb3 = SAC("MlpPolicy", CountingEnv(), policy_kwargs=dict(net_arch=[16, 8]), seed=3)
    assert isinstance(ours.policy, ContinuingSACPolicy)
    a, b = ours.policy.state_dict(), sb3.policy.state_dict()
    assert list(a) == list(b)
    for key in a:
        assert th.equal(a[key], b[key]), key  # same shapes and same initial values


@pytest.mark.parametrize("net_norm", ["layer", "pnorm"])
def test_normalized_networks_keep_the_plain_linear_initialization(net_norm: str) -> None:
    plain, normed = _model(), _model(net_norm=net_norm, norm_actor=True)
    plain_linear = [m.weight for m in plain.policy.modules() if isinstance(m, nn.Linear)]
    normed_linear = [m.weight for m in normed.policy.modules() if isinstance(m, nn.Linear)]
    assert len(plain_linear) == len(normed_linear)
    for w0, w1 in zip(plain_linear, normed_linear, strict=True):
        assert th.equal(w0, w1)


def test_layer_norm_sits_on_every_hidden_pre_activation_of_critic_and_target() -> None:
    model = _model(net_norm="layer")
    expected = ["Linear", "LayerNorm", "ReLU", "Linear", "LayerNorm", "ReLU", "Linear"]
    for critic in (model.critic, model.critic_target):
        for q_net in critic.q_networks:
            assert _types(q_net) == expected
    assert critic.q_networks[0] is critic.qf0  # registered module and list agree
    assert "LayerNorm" not in _types(model.actor.latent_pi)  # critic only by default
    both = _model(net_norm="layer", norm_actor=True)
    assert _types(both.actor.latent_pi) == expected[:-1]


def test_pnorm_sits_after_the_last_hidden_activation() -> None:
    model = _model(net_norm="pnorm", norm_actor=True)
    assert _types(model.critic.qf1) == ["Linear", "ReLU", "Linear", "ReLU", "PNorm", "Linear"]
    assert _types(model.actor.latent_pi) == ["Linear", "ReLU", "Linear", "ReLU", "PNorm"]


def test_layer_norm_output_has_zero_mean_and_unit_variance_before_the_affine_part() -> None:
    model = _model(net_norm="layer", norm_actor=True)
    norms = [m for m in model.policy.modules() if isinstance(m, nn.LayerNorm)]
    assert len(norms) == 2 + 2 * 2 + 2 * 2  # 2 layers: actor, 2 critics, 2 target critics
    outputs: list[tuple[nn.LayerNorm, th.Tensor]] = []
    hooks = [m.register_forward_hook(lambda m, i, o: outputs.append((m, o))) for m in norms]
    with th.no_grad():
        for m in norms:  # a trained-looking affine part, so the test sees through it
            m.weight.uniform_(0.5, 2.0)
            m.bias.uniform_(-1.0, 1.0)
        obs = th.randn(32, 2) * 10
        model.critic(obs, th.rand(32, 1))
        model.actor(obs)
    for hook in hooks:
        hook.remove()
    assert len(outputs) == 6  # 2 critics + actor, 2 layers each
    for module, out in outputs:
        z = ((out - module.bias) / module.weight).detach()
        np.testing.assert_allclose(z.mean(dim=1).numpy(), 0.0, atol=1e-5)
        np.testing.assert_allclose(z.var(dim=1, unbiased=False).numpy(), 1.0, atol=1e-3)


def test_pnorm_output_has_unit_norm() -> None:
    model = _model(net_norm="pnorm", norm_actor=True)
    outputs: list[th.Tensor] = []
    for m in model.policy.modules():
        if isinstance(m, PNorm):
            m.register_forward_hook(lambda m, i, o: outputs.append(o))
    obs = th.randn(16, 2) * 5
    with th.no_grad():
        model.critic(obs, th.rand(16, 1))
        model.actor(obs)
    assert len(outputs) == 3
    for out in outputs:
        np.testing.assert_allclose(out.norm(dim=1).numpy(), 1.0, rtol=1e-5)
    assert th.equal(PNorm()(th.zeros(1, 3)), th.zeros(1, 3))  # no division by zero


def test_multi_input_policy_normalizes_too() -> None:
    obs_space = spaces.Dict(
        a=spaces.Box(-1, 1, (3,), np.float32), b=spaces.Box(-1, 1, (2,), np.float32)
    )
    policy = ContinuingMultiInputPolicy(
        obs_space,
        spaces.Box(-1, 1, (2,), np.float32),
        lambda _: 1e-3,
        net_arch=[8],
        net_norm="layer",
    )
    assert _types(policy.critic.qf0) == ["Linear", "LayerNorm", "ReLU", "Linear"]
    assert ContinuingSAC.policy_aliases["MultiInputPolicy"] is ContinuingMultiInputPolicy


def test_net_norm_survives_save_and_load(tmp_path) -> None:
    model = _model(net_norm="layer", norm_actor=True)
    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip", env=CountingEnv())
    assert loaded.policy.net_norm == "layer"
    assert loaded.policy.norm_actor is True
    obs = np.array([[1.0, 2.0]], dtype=np.float32)
    np.testing.assert_allclose(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )


@pytest.mark.parametrize(
    ("policy_kwargs", "error", "message"),
    [
        (dict(net_norm="batch"), ValueError, "net_norm must be None or one of layer, pnorm"),
        (dict(net_norm="layer", norm_actor="yes"), TypeError, "norm_actor must be a bool"),
        (dict(net_norm="pnorm", net_arch=[]), ValueError, "needs at least one hidden layer"),
    ],
)
def test_bad_norm_arguments_name_the_culprit(policy_kwargs, error, message) -> None:
    with pytest.raises(error, match=re.escape(message)):
        ContinuingSAC("MlpPolicy", CountingEnv(), policy_kwargs=policy_kwargs)


def test_normalize_mlp_without_norm_returns_the_same_network() -> None:
    mlp = nn.Sequential(nn.Linear(2, 3), nn.ReLU())
    assert normalize_mlp(mlp, None, has_output_layer=False) is mlp


# ----------------------------------------------------------------------------- training mode
class FrozenNormExtractor(BaseFeaturesExtractor):
    """A features extractor whose ``train`` keeps its batch norm in evaluation mode."""

    def __init__(self, observation_space: spaces.Box) -> None:
        super().__init__(observation_space, features_dim=4)
        self.linear = nn.Linear(int(np.prod(observation_space.shape)), 4)
        self.norm = nn.BatchNorm1d(4)

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return self.norm(self.linear(obs.flatten(1)))

    def train(self, mode: bool = True) -> FrozenNormExtractor:
        super().train(mode)
        self.norm.eval()  # e.g. statistics from pre-training
        return self


def _modes(model: ContinuingSAC) -> list[tuple[str, bool]]:
    return [(name, m.training) for name, m in model.policy.named_modules()]


@pytest.mark.parametrize(
    "policy_kwargs",
    [
        dict(),
        dict(net_norm="layer", norm_actor=True),
        dict(features_extractor_class=FrozenNormExtractor),
    ],
    ids=["plain", "layer", "train-override"],
)
def test_set_training_mode_leaves_every_module_as_sb3s_does(policy_kwargs) -> None:
    ours, sb3 = _model(**policy_kwargs), _model(**policy_kwargs)
    assert _modes(ours) == _modes(sb3)
    for mode in (False, False, True, True, False, True):
        ours.policy.set_training_mode(mode)
        SACPolicy.set_training_mode(sb3.policy, mode)  # SB3's walk through nn.Module.train
        assert _modes(ours) == _modes(sb3)
        assert ours.policy.training is mode
        assert ours.actor.training is mode
        assert ours.critic_target.training is False  # target networks stay in evaluation mode
    # a module switched by hand is put back
    ours.actor.mu.eval()
    ours.policy.set_training_mode(True)
    assert ours.actor.mu.training is True
    if "features_extractor_class" in policy_kwargs:
        assert ours.actor.features_extractor.norm.training is False  # its own train() ran
        assert ours.actor.features_extractor.linear.training is True


def test_set_training_mode_refuses_a_non_bool() -> None:
    model = _model()
    with pytest.raises(ValueError, match=r"^training mode is expected to be boolean, got 1$"):
        model.policy.set_training_mode(1)  # type: ignore[arg-type]
    assert model.policy.training is True  # nothing changed
