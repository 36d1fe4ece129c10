"""The per-agent rules of continuing SAC's update, written once for one agent and for many.

Every function here is elementwise over any leading dimensions and reduces over the batch
only: called with one agent's tensors (``(batch, 1)``) it returns a 0-d tensor, called with
a population's stacked tensors (``(K, batch, 1)``, per-agent values as ``(K, 1, 1)``) it
returns one value per agent, shape ``(K,)``. :class:`~sb3_continuing.ContinuingSAC`'s hooks
and :mod:`sb3_continuing.population.stacked_update` call the same functions, so the algorithm has
one copy; a population sums its ``(K,)`` losses before ``backward`` and each agent's parameters
get exactly their own gradient (agents share no parameter).

>>> q, y = th.tensor([[1.0], [3.0]]), th.tensor([[0.0], [1.0]])
>>> float(critic_loss((q, q), y))  # ½·(MSE + MSE) = ½·2·(1 + 4)/2
2.5
>>> critic_loss((q.expand(3, 2, 1),), y.expand(3, 2, 1)).shape  # three agents
torch.Size([3])
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch as th

#: The dimensions a per-agent mean runs over: the batch and the value's own (last) one.
BATCH_DIMS = (-2, -1)


def batch_mean(values: th.Tensor) -> th.Tensor:
    """The mean over the batch of ``(..., batch, n)`` values: one number per agent."""
    return values.mean(dim=BATCH_DIMS)


def squashed_gaussian(
    mean_actions: th.Tensor, log_std: th.Tensor, noise: th.Tensor, epsilon: float = 1e-6
) -> tuple[th.Tensor, th.Tensor]:
    """``a = tanh(μ + σ·ε)`` and ``log π(a|s)`` of SB3's squashed diagonal Gaussian, for a
    standard normal draw ``ε`` given by the caller (SAC's reparameterisation).

    The same operations, in the same order, as SB3's ``SquashedDiagGaussianDistribution``
    (``Normal.rsample`` and ``Normal.log_prob``, then tanh's log-determinant), so one agent's
    values and gradients are SB3's bit for bit.

    :param mean_actions: μ, shape ``(..., batch, |A|)``.
    :param log_std: log σ (already clamped), same shape.
    :param noise: ε ~ N(0, 1), same shape.
    :param epsilon: SB3's ``action_dist.epsilon`` inside ``log(1 − a² + ε)``.
    :return: the squashed actions and ``log π`` summed over the action dimensions
        (shape ``(..., batch)``).
    """
    action_std = th.ones_like(mean_actions) * log_std.exp()
    gaussian_actions = mean_actions + noise * action_std
    log_prob = (
        -((gaussian_actions - mean_actions) ** 2) / (2 * action_std**2)
        - action_std.log()
        - math.log(math.sqrt(2 * math.pi))
    ).sum(dim=-1)
    actions = th.tanh(gaussian_actions)
    log_prob -= th.sum(th.log(1 - actions**2 + epsilon), dim=-1)
    return actions, log_prob


def entropy_coef_loss(
    weight: th.Tensor, log_prob: th.Tensor, target_entropy: th.Tensor | float
) -> th.Tensor:
    """SAC's temperature loss ``J(α) = E[−log α·(log π + H̄)]`` (log π and H̄ held fixed).

    :param weight: log α (SAC's rule), or α for the authors' ``temperature_loss="alpha"``
        (per agent: shape ``(K, 1, 1)``).
    :param log_prob: ``log π(a|s)`` of the batch, shape ``(..., batch, 1)``.
    :param target_entropy: H̄ (per agent: ``(K, 1, 1)``).
    """
    return batch_mean(-(weight * (log_prob + target_entropy).detach()))


def soft_state_value(
    next_q: th.Tensor, ent_coef: th.Tensor | float, next_log_prob: th.Tensor
) -> th.Tensor:
    """The soft value of the next state ``min_j Q̄_j(s′, a′) − α·log π(a′|s′)``, ``a′ ~ π(·|s′)``.

    :param next_q: ``min_j Q̄_j(s′, a′)``, ``(..., batch, 1)``.
    :param ent_coef: α (per agent: ``(K, 1, 1)``).
    :param next_log_prob: ``log π(a′|s′)``, ``(..., batch, 1)``.
    """
    return next_q - ent_coef * next_log_prob


def differential_td_target(
    rewards: th.Tensor, r_bar: th.Tensor | float, gamma: float, next_value: th.Tensor
) -> th.Tensor:
    """The critic target ``y = r − R̄ + γ·v(s′)`` with ``v`` the :func:`soft_state_value`
    (paper, section 3; ``done`` is always 0 in a continuing task).

    :param rewards: the rewards the critic learns from, ``(..., batch, 1)``.
    :param r_bar: R̄ (per agent: ``(K, 1, 1)``).
    :param gamma: γ.
    :param next_value: ``v(s′)``, ``(..., batch, 1)``.
    """
    return rewards - r_bar + gamma * next_value


def critic_loss(current_q_values: Sequence[th.Tensor], target_q_values: th.Tensor) -> th.Tensor:
    """``½·Σ_j MSE(Q_j(s, a), y)``, the MSE a mean over the batch (per agent)."""
    loss = 0.5 * sum(batch_mean((q - target_q_values) ** 2) for q in current_q_values)
    assert isinstance(loss, th.Tensor)
    return loss
