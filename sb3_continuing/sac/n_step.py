"""n-step returns in a continuing task: the differential n-step target.

``ContinuingSAC(..., n_steps=n)`` takes SB3's keyword. Each sampled transition then sums up to
``n`` rewards before it bootstraps, and R̄ is subtracted from every one of them:

``y = Σ_{k<m} γ^k·(r_{t+k} − R̄) + γ^m·(min_j Q̄_j(s_{t+m}, a′) − α·log π(a′|s_{t+m}))``,
``a′ ~ π(·|s_{t+m})``, ``done = 0`` as everywhere in a continuing task.

``m ≤ n`` is the number of rewards that the buffer summed for the sample. The sum runs on
through a state-based reset (its stored next state is the first state after the reset, so the
stream goes on) and stops at a time-based reset (its stored next state is ``s_T``, the state
before the reset, not where the agent went on from) and at the newest stored transition.

The replay buffer computes the sums: :class:`~sb3_continuing.common.buffers.CompactReplayBuffer`
(the default for Box observations, set up with ``n_steps`` and ``gamma`` when ``n_steps > 1``)
or SB3's :class:`~stable_baselines3.common.buffers.NStepReplayBuffer` (which stops at the
``TimeLimit.truncated`` steps, the time-based resets). Either hands out
``rewards = Σ_{k<m} γ^k·r_{t+k}`` and ``discounts = γ^m``; R̄'s weight
``Σ_{k<m} γ^k = (1 − γ^m)/(1 − γ)`` follows from the discount (:func:`discount_sum`), which is why
n-step returns need ``γ < 1`` here.

>>> import torch as th
>>> discount_sum(th.tensor([[0.5], [0.125]]), gamma=0.5)  # m = 1 and m = 3
tensor([[1.0000],
        [1.7500]])
"""

from __future__ import annotations

import math
from typing import Any

import torch as th


def buffer_n_steps(buffer: Any) -> int:
    """Rewards summed per sample by ``buffer`` (1 for a one-step buffer)."""
    return int(getattr(buffer, "n_steps", 1))


def check_n_step_settings(n_steps: int, gamma: float, rnd_coef: float | None) -> None:
    """Refuse what the differential n-step target cannot do, in one line naming the setting.

    :param n_steps: rewards summed per sample.
    :param gamma: the buffer's discount γ.
    :param rnd_coef: RND's ``c_int`` (``None``: RND off).
    :raises ValueError: for ``γ ≥ 1`` or RND with ``n_steps > 1``.
    """
    if n_steps <= 1:
        return
    if not 0 < gamma < 1:
        raise ValueError(
            f"n_steps={n_steps} needs gamma in (0, 1), got gamma={gamma}: R̄ is subtracted once "
            "per summed reward, and the buffer reports only γ^m, not m"
        )
    if rnd_coef is not None:
        raise ValueError(
            f"rnd_coef needs n_steps=1, got n_steps={n_steps}: RND's intrinsic reward is "
            "computed for the first state of a sample only"
        )


def discount_sum(discounts: th.Tensor, gamma: float) -> th.Tensor:
    """``Σ_{k<m} γ^k = (1 − γ^m)/(1 − γ)`` for each sample, from its discount ``γ^m``.

    ``m`` is an integer, so it is recovered exactly (rounded) before the sum is formed: the
    float32 discount's rounding does not reach R̄'s weight.

    :param discounts: ``γ^m`` per sample (the batch's ``discounts``).
    :param gamma: γ of the buffer that summed the rewards, in (0, 1).
    """
    m = th.round(th.log(discounts) / math.log(gamma))
    return (1 - th.pow(gamma, m)) / (1 - gamma)
