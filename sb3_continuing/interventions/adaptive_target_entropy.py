"""The authors' adaptive target entropy (their α̃-toggle command's ``--adapt_te``).

Not in the paper's text: in the authors' code (``robot/sim/sac_continuous_action_original.py``,
class ``TargetEntropyAdapter``, lines 303–325, used at lines 436–437, 495–496 and 610–639) the
α̃-toggle's period comparison also moves the temperature's target entropy. A coefficient ``c``
starts at ``c_min = −0.65``. At the end of every period of ``period`` (100) steps, with ``R̄ⱼ``
the mean reward of the period and ``R̄ⱼ₋₁`` the previous period's (0 before the first)::

    R̄ⱼ > R̄ⱼ₋₁:  c ← c + 0.01·(c_max − c_min),  toggle off (α in the policy loss, α is tuned)
    otherwise:  c ← c − 0.01·(c_max − c_min),  toggle on  (α̃ in the policy loss, α paused)
    c ← clip(c, c_min, c_max),  c_max = 1,   H̄ = −|A|·c

so while performance does not improve ``H̄ = +0.65·|A|``, far above SAC's usual ``−|A|``.
As in the authors' loop (``global_step % T == 0`` holds at step 0) the first period is the
first step alone; every later one is ``period`` steps long.

:func:`adapt_coefficient` is the rule of one period end and :class:`AdaptiveTargetEntropy`
its state (``c``, the period's reward sum and length, the previous period's mean, the toggle);
both work elementwise on arrays of shape ``[K]``, numpy arrays or torch tensors, so K agents
trained together keep one coefficient each. :class:`~sb3_continuing.ContinuingSAC` uses K = 1.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th

#: The coefficient's bounds and its step size per period (the authors' ``tec_min``,
#: ``tec_max`` and ``adapt_te_lr``).
C_MIN, C_MAX, STEP_SIZE = -0.65, 1.0, 0.01

Array = Any  # a numpy array or a torch tensor of shape [K]


def adapt_coefficient(
    coef: Array,
    period_mean: Array,
    previous_mean: Array,
    step_size: float = STEP_SIZE,
    c_min: float = C_MIN,
    c_max: float = C_MAX,
) -> tuple[Array, Array]:
    """One period end of the rule, elementwise: the new ``c`` and whether the toggle is on.

    >>> c, on = adapt_coefficient(np.array([0.0, 0.0]), np.array([2.0, 1.0]), np.array([1.0, 1.0]))
    >>> c.round(4).tolist(), on.tolist()  # improved: up by 0.0165; a tie: down
    ([0.0165, -0.0165], [False, True])

    :param coef: ``c`` before the period end.
    :param period_mean: ``R̄ⱼ``, the mean reward of the period that just ended.
    :param previous_mean: ``R̄ⱼ₋₁``, the mean of the period before it.
    :param step_size: fraction of ``c_max − c_min`` moved per period (authors: 0.01).
    :param c_min: lower bound and start of ``c`` (authors: −0.65).
    :param c_max: upper bound of ``c`` (authors: 1).
    :return: ``(c, toggle_on)``, both of ``coef``'s shape.
    """
    improved = period_mean > previous_mean  # ties count as no improvement
    delta = step_size * (c_max - c_min)
    coef = (coef + delta * (2 * improved - 1)).clip(c_min, c_max)
    return coef, ~improved


class AdaptiveTargetEntropy:
    """State of the adaptive target entropy for ``n_agents`` agents (plain state, picklable).

    >>> adapter = AdaptiveTargetEntropy(period=2)
    >>> adapter.observe(np.array([1.0]))  # the first period is the first step: 1 > 0
    True
    >>> adapter.coef.round(4).tolist(), adapter.toggle_on.tolist()
    ([-0.6335], [False])
    >>> [adapter.observe(np.array([r])) for r in (0.0, 0.0)]  # mean 0 ≤ 1: down, toggle on
    [False, True]
    >>> adapter.target_entropy(action_dim=2).round(4).tolist()  # −|A|·c, c clipped at −0.65
    [1.3]

    :param n_agents: K, the number of agents (one coefficient each).
    :param period: steps per period (authors: ``adapt_te_freq`` 100, the toggle's period).
    :param step_size: fraction of ``c_max − c_min`` moved per period (authors: 0.01).
    :param like: a torch tensor whose dtype and device the state takes; ``None``: numpy
        float64 arrays.
    """

    def __init__(
        self,
        n_agents: int = 1,
        period: int = 100,
        step_size: float = STEP_SIZE,
        like: th.Tensor | None = None,
    ) -> None:
        if not isinstance(n_agents, int) or isinstance(n_agents, bool) or n_agents <= 0:
            raise ValueError(f"n_agents must be a positive int, got {n_agents!r}")
        if not isinstance(period, (int, np.integer)) or isinstance(period, bool) or period <= 0:
            raise ValueError(f"period must be a positive int, got {period!r}")
        if isinstance(step_size, bool) or not isinstance(step_size, (int, float)) or step_size <= 0:
            raise ValueError(f"step_size must be a positive float, got {step_size!r}")
        self.period = int(period)
        self.step_size = float(step_size)

        def full(value: float) -> Array:
            if like is None:
                return np.full(n_agents, value, dtype=np.float64)
            return like.new_full((n_agents,), value)

        self.coef = full(C_MIN)  # c
        self.period_sum = full(0.0)
        self.previous_mean = full(0.0)  # R̄ⱼ₋₁ (the authors start it at 0)
        self.toggle_on = full(0.0) > 0.0  # all False, as a bool array of the backend
        self.period_steps = 0  # one clock: every agent observes a reward on every step
        self.periods_completed = 0

    def observe(self, rewards: Array) -> bool:
        """Add one step's rewards (shape ``[K]``); ``True`` when a period ended with it (then
        :attr:`coef` and :attr:`toggle_on` hold the new values)."""
        self.period_sum = self.period_sum + rewards
        self.period_steps += 1
        if self.period_steps < (self.period if self.periods_completed else 1):
            return False
        period_mean = self.period_sum / self.period_steps
        self.coef, self.toggle_on = adapt_coefficient(
            self.coef, period_mean, self.previous_mean, self.step_size
        )
        self.previous_mean = period_mean
        self.period_sum = self.period_sum * 0.0
        self.period_steps = 0
        self.periods_completed += 1
        return True

    def target_entropy(self, action_dim: int) -> Array:
        """``H̄ = −|A|·c`` of every agent (shape ``[K]``)."""
        return -float(action_dim) * self.coef

    def configure(self, period: int) -> None:
        """Change the period and keep ``c`` (a new period length starts a new period)."""
        if not isinstance(period, (int, np.integer)) or isinstance(period, bool) or period <= 0:
            raise ValueError(f"period must be a positive int, got {period!r}")
        if int(period) != self.period:
            self.period_sum = self.period_sum * 0.0
            self.period_steps = 0
        self.period = int(period)
