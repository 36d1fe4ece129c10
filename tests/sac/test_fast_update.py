"""The fast update computes the same function as the plain one, with every intervention."""

from __future__ import annotations

import inspect

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import polyak_update

from sb3_continuing import ContinuingSAC
from sb3_continuing.sac.fast_update import (
    action_log_prob,
    critic_only_parameters,
    frozen_parameters,
    functional_actor,
    functional_critic,
    min_q,
    polyak_update_foreach,
    q_values,
    set_fused_adam,
    supports_fast_min_q,
)

# One entry per setting that changes what train() computes; each intervention keyword of
# ContinuingSAC.__init__ is either here or in NOT_IN_TRAIN (checked below).
CONFIGS: dict[str, dict] = {
    "plain": {},
    "td_r_bar": dict(r_bar_estimator="td"),
    "fixed_alpha": dict(ent_coef=0.1),
    "alpha_toggle": dict(alpha_toggle=True, alpha_toggle_period=10, alpha_tilde=0.05),
    "q_scaled": dict(q_scaled_objective=True),
    "rnd": dict(rnd_coef=1.0),
    "policy_penalty": dict(policy_action_penalty=0.05),
    "no_entropy": dict(policy_objective="no_entropy"),
    "entropy_only": dict(policy_objective="entropy_only"),
    "critic_fixed": dict(critic_mode="fixed"),
    "critic_reinitialized": dict(critic_mode="reinitialized"),
    "network_reset_alpha": dict(network_reset_interval=40, network_reset_variant="alpha"),
    "network_reset_entropy": dict(
        network_reset_interval=40, network_reset_variant="target_entropy"
    ),
    "reward_penalty": dict(reward_action_penalty=0.1),
    "fixed_behaviour": dict(mu_tilde=0.2, sigma_tilde=0.5),
    "layer_norm": dict(policy_kwargs=dict(net_arch=[32, 32], net_norm="layer", norm_actor=True)),
    "pnorm": dict(policy_kwargs=dict(net_arch=[32, 32], net_norm="pnorm")),
    "shared_extractor": dict(policy_kwargs=dict(net_arch=[32, 32], share_features_extractor=True)),
    "target_interval": dict(target_update_interval=2, critic_learning_rate=1e-3),
    # the authors' code (issue 13)
    "policy_delay": dict(policy_delay=2),
    "temperature_loss": dict(temperature_loss="alpha"),
    "adaptive_target_entropy": dict(
        alpha_toggle=True, alpha_toggle_period=10, adaptive_target_entropy=True
    ),
    "network_reset_agent": dict(network_reset_interval=40, network_reset_scope="agent"),
    "reward_state_penalty": dict(reward_state_penalty=0.01),
    "rnd_authors": dict(
        rnd_coef=1.0, rnd_kwargs=dict(reward_normalization="std", obs_warmup_steps=2)
    ),
    "authors_policy": dict(
        policy_kwargs=dict(
            net_arch=[32, 32],
            net_norm="layer",
            norm_actor=True,
            layer_norm_affine=False,
            squash_log_std=True,
            ortho_init=True,
        )
    ),
}
# keywords that do not change the update itself (logging, R̄'s step size only enters the target
# through the value of R̄, which both models share; the switch under test)
NOT_IN_TRAIN = {"log_interval_steps", "r_bar_step_size", "ent_coef_learning_rate", "fast_update"}


def _model(fast: bool, **kwargs) -> ContinuingSAC:
    kwargs = {
        "policy_kwargs": dict(net_arch=[32, 32]),
        "learning_starts": 10**9,  # collection only: both models see the same stream
        "batch_size": 32,
        "seed": 3,
        **kwargs,
    }
    model = ContinuingSAC("MlpPolicy", gym.make("Pendulum-v1"), fast_update=fast, **kwargs)
    model.learn(60)  # random actions; Pendulum's 200-step limit is not reached
    return model


def _state(model: ContinuingSAC) -> dict[str, th.Tensor]:
    state = {f"policy.{k}": v for k, v in model.policy.state_dict().items()}
    if model.log_ent_coef is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach()
    for name in ("actor", "critic"):
        opt = getattr(model, name).optimizer
        for i, p in enumerate(p for g in opt.param_groups for p in g["params"]):
            for key in ("exp_avg", "exp_avg_sq"):
                if key in opt.state.get(p, {}):
                    state[f"{name}.adam{i}.{key}"] = opt.state[p][key]
    if getattr(model, "rnd", None) is not None:
        state.update({f"rnd.{k}": v for k, v in model.rnd.state_dict().items()})
    state["r_bar"] = th.tensor(model.r_bar, dtype=th.float64)
    return state


def _train_both(config: dict, gradient_steps: int = 4):
    models = [_model(fast, **config) for fast in (False, True)]
    before = {k: v.clone() for k, v in _state(models[0]).items()}
    for m in models:
        th.manual_seed(11)
        np.random.seed(11)  # noqa: NPY002 (SB3's buffers sample from the legacy global RNG)
        m.train(gradient_steps=gradient_steps, batch_size=m.batch_size)
    return models, before


@pytest.mark.parametrize("name", list(CONFIGS))
def test_fast_and_plain_update_give_the_same_parameters(name: str) -> None:
    (plain, fast), before = _train_both(CONFIGS[name])
    a, b = _state(plain), _state(fast)
    assert a.keys() == b.keys()
    for key in a:
        th.testing.assert_close(b[key], a[key], rtol=2e-5, atol=2e-6, msg=key)
    moved = [k for k in a if k in before and not th.equal(a[k], before[k])]
    assert any(k.startswith("policy.actor") for k in moved), "the actor must have learned"
    if CONFIGS[name].get("critic_mode", "learned") == "learned":
        assert any(k.startswith("policy.critic_target") for k in moved)
    # the switch really switched
    fused = [g.get("fused") for g in fast.critic.optimizer.param_groups]
    assert fused == [True]
    assert [g.get("fused") for g in plain.critic.optimizer.param_groups] == [None]


def test_every_intervention_keyword_is_covered() -> None:
    new = set(inspect.signature(ContinuingSAC.__init__).parameters) - set(
        inspect.signature(SAC.__init__).parameters
    )
    covered = {k for config in CONFIGS.values() for k in config} | NOT_IN_TRAIN
    covered |= {"network_reset_variant", "alpha_tilde", "alpha_toggle_period", "rnd_kwargs"}
    covered |= {"critic_learning_rate", "sigma_tilde", "mu_tilde", "r_bar_estimator"}
    assert new - covered == set(), "add the new keyword to CONFIGS (or to NOT_IN_TRAIN)"


def test_fast_update_survives_save_and_load(tmp_path) -> None:
    model = _model(True)
    model.train(gradient_steps=2, batch_size=32)
    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip", env=gym.make("Pendulum-v1"))
    assert loaded.fast_update is True
    loaded.replay_buffer = model.replay_buffer
    loaded.set_logger(configure(None, []))
    loaded.train(gradient_steps=1, batch_size=32)  # fused Adam resumes from the loaded state
    assert loaded.critic.optimizer.param_groups[0]["fused"] is True
    assert not th.equal(
        loaded.policy.state_dict()["actor.mu.weight"], model.policy.state_dict()["actor.mu.weight"]
    )


def test_frozen_parameters_keep_the_input_gradient_and_skip_the_weights() -> None:
    lin = th.nn.Linear(3, 2)
    x = th.tensor([[1.0, 2.0, 3.0]], requires_grad=True)
    with frozen_parameters(lin.parameters()):
        y = (lin(x) ** 2).sum()
    y.backward()
    assert lin.weight.grad is None
    assert lin.bias.grad is None
    # d/dx Σ (Wx + b)² = 2·Wᵀ(Wx + b)
    expected = 2 * lin.weight.T @ (lin.weight @ x[0] + lin.bias)
    th.testing.assert_close(x.grad[0], expected.detach())
    assert all(p.requires_grad for p in lin.parameters())


def test_a_shared_features_extractor_is_not_frozen() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        gym.make("Pendulum-v1"),
        policy_kwargs=dict(net_arch=[8], share_features_extractor=True),
        learning_starts=10**9,
    )
    actor_params = {id(p) for p in model.actor.parameters()}
    frozen = critic_only_parameters(model.critic, model.actor.optimizer)
    assert frozen
    assert not any(id(p) in actor_params for p in frozen)
    assert len(frozen) == len(list(model.critic.q_networks[0].parameters())) * 2


def test_foreach_polyak_is_bit_identical_to_sb3() -> None:
    gen = th.Generator().manual_seed(0)
    params = [th.randn(5, 4, generator=gen), th.randn(4, generator=gen)]
    targets_a = [th.randn_like(p) for p in params]
    targets_b = [t.clone() for t in targets_a]
    polyak_update(params, targets_a, 0.005)
    polyak_update_foreach(params, targets_b, 0.005)
    for ta, tb in zip(targets_a, targets_b, strict=True):
        assert th.equal(ta, tb)
    with pytest.raises(ValueError, match="differ in length"):
        polyak_update_foreach(params, targets_b[:1], 0.5)


def test_set_fused_adam_switches_both_ways_and_keeps_the_state() -> None:
    p = th.nn.Parameter(th.ones(3))
    opt = th.optim.Adam([p], lr=0.1)
    p.grad = th.ones(3)
    opt.step()
    assert set_fused_adam([opt, None, th.optim.SGD([th.nn.Parameter(th.ones(1))])]) == [opt]
    assert opt.param_groups[0]["fused"] is True
    p.grad = th.ones(3)
    opt.step()  # the second Adam step from the kept moments: p = 1 − 2·0.1 (grad constant)
    th.testing.assert_close(p.detach(), th.full((3,), 0.8))
    assert set_fused_adam([opt], enabled=False) == []
    assert opt.param_groups[0]["fused"] is None


def test_min_q_gradient_goes_through_the_minimizing_critic_to_the_actions() -> None:
    model = ContinuingSAC(
        "MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs=dict(net_arch=[16, 8]), seed=1
    )
    critic = model.critic
    obs = th.randn(64, 3)
    actions = th.rand(64, 1, requires_grad=True)
    q1, q2 = critic(obs, actions)
    assert 0 < int((q1 < q2).sum()) < 64, "both critics should be the minimum somewhere"
    expected = th.minimum(q1, q2)
    (grad_expected,) = th.autograd.grad(expected.sum() * 3.0, actions)
    got = min_q(critic, obs, actions, fast=True)
    (grad_got,) = th.autograd.grad(got.sum() * 3.0, actions)
    th.testing.assert_close(got, expected.detach(), rtol=0, atol=0)
    th.testing.assert_close(grad_got, grad_expected, rtol=1e-6, atol=1e-7)
    assert supports_fast_min_q(critic)
    layer_norm = ContinuingSAC(
        "MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs=dict(net_arch=[8], net_norm="layer")
    )
    assert not supports_fast_min_q(layer_norm.critic)  # falls back to the autograd path
    out = min_q(layer_norm.critic, obs, actions, fast=True)
    assert out.grad_fn is not None
    assert "Min" in type(out.grad_fn).__name__


def _actor_and_obs(**policy_kwargs):
    model = ContinuingSAC(
        "MlpPolicy",
        gym.make("Pendulum-v1"),
        policy_kwargs=dict(net_arch=[16, 8], **policy_kwargs),
        seed=2,
    )
    return model, th.randn(32, 3, dtype=th.float64)  # float64 like SB3's buffer hands out


def test_functional_actor_sample_is_sb3s_bit_for_bit_values_gradients_and_draw() -> None:
    model, obs = _actor_and_obs()
    actor = model.actor
    assert functional_actor(actor) is not None
    results = []
    for sample in (actor.action_log_prob, lambda o: action_log_prob(actor, o)):
        th.manual_seed(5)
        actor.zero_grad()
        actions, log_prob = sample(obs)
        (log_prob.sum() + 3 * actions.sum()).backward()
        grads = [p.grad.clone() for p in actor.parameters()]
        results.append((actions, log_prob, grads, th.rand(1)))  # rand: the generator moved alike
    (a1, lp1, g1, r1), (a2, lp2, g2, r2) = results
    assert th.equal(a1, a2)
    assert th.equal(lp1, lp2)
    assert all(th.equal(x, y) for x, y in zip(g1, g2, strict=True))
    assert th.equal(r1, r2)
    assert lp1.shape == (32,)


def test_functional_q_values_are_the_critics_bit_for_bit() -> None:
    model, obs = _actor_and_obs()
    actions = th.rand(32, 1, requires_grad=True)
    for critic in (model.critic, model.critic_target):
        assert functional_critic(critic) is not None
        expected, got = critic(obs, actions), q_values(critic, obs, actions)
        assert len(got) == 2
        assert all(th.equal(e, g) for e, g in zip(expected, got, strict=True))
        (ge,) = th.autograd.grad(sum(q.sum() for q in expected), actions)
        (gg,) = th.autograd.grad(sum(q.sum() for q in got), actions)
        assert th.equal(ge, gg)


@pytest.mark.parametrize(
    "kwargs",
    [dict(net_norm="layer", norm_actor=True), dict(net_norm="pnorm"), dict(use_sde=True)],
)
def test_other_networks_fall_back_to_sb3s_calls(kwargs) -> None:
    model, obs = _actor_and_obs(**{k: v for k, v in kwargs.items() if k != "use_sde"})
    if kwargs.get("use_sde"):
        model = ContinuingSAC("MlpPolicy", gym.make("Pendulum-v1"), use_sde=True, seed=2)
        assert functional_actor(model.actor) is None
        return
    if kwargs.get("norm_actor"):
        assert functional_actor(model.actor) is None
    assert functional_critic(model.critic) is None
    actions = th.rand(32, 1)
    assert all(
        th.equal(e, g)
        for e, g in zip(
            model.critic(obs, actions), q_values(model.critic, obs, actions), strict=True
        )
    )


# Every net_arch SB3 accepts: no hidden layer, one narrow one, unequal actor and critic depths.
NET_ARCHS = {
    "none": [],
    "one_narrow": [4],
    "qf8_pi8_4": dict(qf=[8], pi=[8, 4]),
    "deeper_critic": dict(pi=[8], qf=[8, 8, 8]),
    "critic_without_hidden": dict(pi=[8, 8], qf=[]),
}


@pytest.mark.parametrize("name", list(NET_ARCHS))
def test_min_q_matches_autograd_for_every_net_arch(name: str) -> None:
    model = ContinuingSAC(
        "MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs=dict(net_arch=NET_ARCHS[name]), seed=1
    )
    critic = model.critic
    assert supports_fast_min_q(critic)
    obs = th.randn(64, 3)
    actions = th.rand(64, 1, requires_grad=True)
    expected = th.minimum(*critic(obs, actions))
    (grad_expected,) = th.autograd.grad(expected.sum() * 3.0, actions)
    got = min_q(critic, obs, actions, fast=True)
    (grad_got,) = th.autograd.grad(got.sum() * 3.0, actions)
    th.testing.assert_close(got, expected.detach(), rtol=0, atol=0)
    th.testing.assert_close(grad_got, grad_expected, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("name", list(NET_ARCHS))
def test_fast_and_plain_update_agree_for_every_net_arch(name: str) -> None:
    (plain, fast), _ = _train_both(dict(policy_kwargs=dict(net_arch=NET_ARCHS[name])))
    a, b = _state(plain), _state(fast)
    for key in a:
        th.testing.assert_close(b[key], a[key], rtol=2e-5, atol=2e-6, msg=key)
    fast.learning_starts = 0
    fast.learn(240, reset_num_timesteps=False)  # and it trains in the loop: 300 steps in all
    assert fast._n_updates == 4 + 240
