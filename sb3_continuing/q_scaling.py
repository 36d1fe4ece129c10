"""The scale η_Q of the Q-scaled policy objective (paper section 5, used by the α̃-toggle).

After sampling a mini-batch ``{(sᵢ, aᵢ ~ π(·|sᵢ))}``, with ``P_k`` the k-th percentile of the
batch's ``min_j Q_j(sᵢ, aᵢ)``::

    η_Q,t = 0.99·η_Q,t−1 + 0.01·max(P₉₅ − P₅, 1),   η_Q,−1 = 1

and the policy objective becomes ``J^α̃(θ) = E[min_j Q_j(s, a)/η_Q − α̂·log π(a|s)/|A|]``
(see :func:`sb3_continuing.policy_objective.policy_loss`). Percentiles interpolate linearly
between order statistics (numpy's and torch's default).
"""

from __future__ import annotations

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
        values = min_q.detach().reshape(-1).to(th.float64)
        bounds = th.tensor([self.low / 100.0, self.high / 100.0], dtype=th.float64)
        p_low, p_high = th.quantile(values, bounds.to(values.device)).tolist()
        # η_Q ← 0.99·η_Q + 0.01·max(P95 − P5, 1)
        self.eta_q = self.decay * self.eta_q + (1.0 - self.decay) * max(p_high - p_low, self.floor)
        return self.eta_q
