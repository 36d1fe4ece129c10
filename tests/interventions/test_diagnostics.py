"""Section-4 diagnostics, the always-on Q-spread logs, and value-based centering (r_bar "td")."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC
from sb3_continuing.interventions.policy_objective import policy_loss

TINY = dict(policy_kwargs=dict(net_arch=[16]), batch_size=8, seed=0)


def _trained(steps: int, **kwargs) -> ContinuingSAC:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), learning_starts=20, **{**TINY, **kwargs})
    model.learn(steps)
    return model


def _snapshot(module: th.nn.Module) -> list[th.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def test_fixed_critic_never_changes_while_the_actor_learns() -> None:
    model = ContinuingSAC(
        "MlpPolicy", CountingEnv(), learning_starts=20, critic_mode="fixed", **TINY
    )
    critic, actor = _snapshot(model.critic), _snapshot(model.actor)
    model.learn(60)  # 40 gradient steps
    for a, b in zip(critic, model.critic.parameters(), strict=True):
        assert th.equal(a, b)
    assert any(not th.equal(a, b) for a, b in zip(actor, model.actor.parameters(), strict=True))


def test_nonstationary_critic_changes_at_every_gradient_step() -> None:
    model = _trained(25, critic_mode="reinitialized")
    for _ in range(4):
        before = _snapshot(model.critic)
        model.train(gradient_steps=1, batch_size=8)
        assert all(
            not th.equal(a, b) for a, b in zip(before, model.critic.parameters(), strict=True)
        )


def test_no_entropy_objective_is_minus_the_mean_min_q() -> None:
    q, log_pi, a = th.tensor([[1.0], [3.0]]), th.tensor([[-5.0], [7.0]]), th.zeros(2, 1)
    assert float(policy_loss(q, log_pi, a, 0.7, objective="no_entropy")) == pytest.approx(-2.0)


@pytest.mark.parametrize(("target_entropy", "sign"), [(-2.0, -1.0), (-0.5, 1.0)])
def test_entropy_only_objective_signs_alpha_by_the_entropy_gap(target_entropy, sign) -> None:
    q = th.tensor([[100.0], [-100.0]])  # no Q term in J^H
    log_pi = th.tensor([[1.0], [2.0]])  # E[log π] = 1.5, so E[log π + H̄] = −0.5 or +1
    loss = policy_loss(
        q, log_pi, th.zeros(2, 1), 0.4, objective="entropy_only", target_entropy=target_entropy
    )
    # loss = E[α^s·log π] with α^s = α·sign(E[log π + H̄])
    assert float(loss) == pytest.approx(0.4 * sign * 1.5)


def test_entropy_only_objective_in_a_model_uses_its_target_entropy() -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), policy_objective="entropy_only", **TINY)
    log_pi = th.tensor([[0.5], [1.5]])  # E[log π + H̄] = 1 − 1 = 0 → sign 0 with H̄ = −1
    assert model.target_entropy == -1.0
    loss = model._policy_loss(th.ones(2, 1), log_pi, th.zeros(2, 1), th.tensor(0.3))
    assert float(loss) == 0.0
    log_pi = th.tensor([[2.0], [2.0]])  # E[log π + H̄] = 1 → α^s = α
    loss = model._policy_loss(th.ones(2, 1), log_pi, th.zeros(2, 1), th.tensor(0.3))
    assert float(loss) == pytest.approx(0.6)


def test_q_spread_and_neg_log_pi_are_logged_from_the_batch() -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    model._train_stats.clear()
    model._policy_loss(
        th.tensor([[1.0], [3.0], [5.0]]), th.tensor([[-1.0], [-2.0], [-3.0]]), th.zeros(3, 1), 0.1
    )
    assert model._train_stats["train/q_std"] == [pytest.approx(2.0)]  # sample std of 1, 3, 5
    assert model._train_stats["train/neg_log_pi"] == [pytest.approx(2.0)]
    trained = _trained(40)
    assert {"train/q_std", "train/neg_log_pi"} <= set(trained.logger.name_to_value)


def test_fixed_behavior_collects_tanh_of_fixed_gaussian_and_learning_goes_on() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(),
        mu_tilde=0.3,
        sigma_tilde=0.2,
        learning_starts=380,
        **TINY,
    )
    actor = _snapshot(model.actor)
    model.learn(400)
    x = np.arctanh(model.replay_buffer.actions[:400, 0, 0].astype(np.float64))
    assert x.mean() == pytest.approx(0.3, abs=0.03)  # 400 draws: se 0.01
    assert x.std() == pytest.approx(0.2, rel=0.1)
    assert any(not th.equal(a, b) for a, b in zip(actor, model.actor.parameters(), strict=True))


def test_value_based_centering_moves_r_bar_by_the_mean_td_error() -> None:
    model = ContinuingSAC(
        "MlpPolicy", CountingEnv(reward=5.0), r_bar_estimator="td", r_bar_step_size=0.1, **TINY
    )
    batch = ReplayBufferSamples(*(th.zeros(2, k) for k in (2, 1, 2, 1, 1)))
    current = (th.tensor([[1.0], [2.0]]), th.tensor([[3.0], [4.0]]))  # mean Q: 2, 3
    model._after_critic_step(batch, current, th.tensor([[5.0], [5.0]]))  # δ = 3, 2
    assert model.r_bar == pytest.approx(0.1 * 2.5)
    ema = _trained(40, r_bar_estimator="ema", r_bar_step_size=0.1)
    td = _trained(40, r_bar_estimator="td", r_bar_step_size=0.1)
    assert ema.r_bar == pytest.approx(1.0 * (1 - 0.9**40))  # follows the rewards
    assert td.r_bar != pytest.approx(ema.r_bar)  # moved by TD errors instead, from step 20 on


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(critic_mode="frozen"), "critic_mode must be one of learned, fixed, reinitialized"),
        (dict(policy_objective="q"), "policy_objective must be one of sac, no_entropy"),
        (dict(mu_tilde=0.0), "mu_tilde and sigma_tilde must be set together"),
        (dict(mu_tilde=0.0, sigma_tilde=0.0), "sigma_tilde must be a positive float"),
    ],
)
def test_bad_diagnostic_arguments_name_the_culprit(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        ContinuingSAC("MlpPolicy", CountingEnv(), **{**TINY, **kwargs})
