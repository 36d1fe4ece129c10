"""The scale η_Q of the Q-scaled policy objective (paper section 5, used by the α̃-toggle).

After sampling a mini-batch ``{(sᵢ, aᵢ ~ π(·|sᵢ))}``, with ``P_k`` the k-th percentile of the
batch's ``min_j Q_j(sᵢ, aᵢ)``::

    η_Q,t = 0.99·η_Q,t−1 + 0.01·max(P₉₅ − P₅, 1),   η_Q,−1 = 1

and the policy objective becomes ``J^α̃(θ) = E[min_j Q_j(s, a)/η_Q − α̂·log π(a|s)/|A|]``
(see :func:`~sb3_continuing.interventions.policy_objective.policy_loss`). Percentiles interpolate
linearly between order statistics (numpy's and torch's default).
"""

from __future__ import annotations

from functools import lru_cache

import torch as th


class QScale:
    """Running scale η_Q of the batch's min-Q values (plain Python state, picklable).

    >>> scale = QScale()
    >>> round(scale.update(th.arange(21.0)), 12)  # P95 − P5 = 19 − 1 = 18
    1.17

    :param decay: weight of the old value (paper: 0.99).
    :param floor: lower bound of a batch's spread (paper: 1).
    :param low: lower percentile (paper: 5).
    :param high: upper percentile (paper: 95).
    """

    def __init__(
        self, decay: float = 0.99, floor: float = 1.0, low: float = 5.0, high: float = 95.0
    ) -> None:
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"decay must be in [0, 1), got {decay!r}")
        if not 0.0 <= low < high <= 100.0:
            raise ValueError(f"percentiles must satisfy 0 <= low < high <= 100, got {low}, {high}")
        self.decay = float(decay)
        self.floor = float(floor)
        self.low = float(low)
        self.high = float(high)
        self.eta_q = 1.0  # η_Q,−1

    def update(self, min_q: th.Tensor) -> float:
        """Move η_Q with one batch of ``min_j Q_j(sᵢ, aᵢ)`` values and return the new η_Q."""
        self.eta_q = float(
            next_eta_q(
                self.eta_q, min_q.reshape(-1, 1), self.decay, self.floor, self.low, self.high
            )
        )
        return self.eta_q


def next_eta_q(
    eta_q: th.Tensor | float,
    min_q: th.Tensor,
    decay: float = 0.99,
    floor: float = 1.0,
    low: float = 5.0,
    high: float = 95.0,
) -> th.Tensor:
    """``η_Q ← decay·η_Q + (1 − decay)·max(P_high − P_low, floor)`` of one batch, in float64.

    Elementwise over leading dimensions: ``min_q`` of shape ``(batch, 1)`` gives a 0-d tensor,
    a population's ``(K, batch, 1)`` with ``eta_q`` of shape ``(K,)`` gives ``(K,)``.

    >>> round(next_eta_q(1.0, th.arange(21.0).reshape(-1, 1)).item(), 12)  # P95 − P5 = 18
    1.17
    """
    values = min_q.detach().flatten(-2).to(th.float64)
    bounds = _quantile_levels(low, high, values.device)
    p_low, p_high = th.quantile(values, bounds, dim=-1)
    # η_Q ← 0.99·η_Q + 0.01·max(P95 − P5, 1)
    return decay * eta_q + (1.0 - decay) * (p_high - p_low).clamp(min=floor)


@lru_cache(maxsize=8)
def _quantile_levels(low: float, high: float, device: th.device) -> th.Tensor:
    """``[low, high] / 100`` as a float64 tensor on ``device``, made once (no copy to a GPU in
    every update)."""
    return th.tensor([low / 100.0, high / 100.0], dtype=th.float64, device=device)
