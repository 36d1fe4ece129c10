"""Estimators of the average reward R̄ that continuing SAC subtracts in its differential TD error.

Two rules, one switch (``r_bar_estimator`` of :class:`~sb3_continuing.ContinuingSAC`):

- ``"ema"`` (the paper, section 3): after every environment step
  ``R̄ ← (1 − α_R̄)·R̄ + α_R̄·r`` with ``R̄₀ = 0`` (Naik et al. 2024).
- ``"td"`` (value-based reward centering, Naik et al. 2024; Wan et al. 2025): after every
  gradient step ``R̄ ← R̄ + α_R̄·mean(δ)`` with ``δ = r − R̄ + γ·v(s′) − Q(s, a)`` the batch's
  differential TD errors.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

RBarEstimator = Literal["ema", "td"]
R_BAR_ESTIMATORS: tuple[str, ...] = ("ema", "td")


class AverageReward:
    """The running average-reward estimate R̄ and its update rule.

    >>> r_bar = AverageReward(step_size=0.5)
    >>> r_bar.observe_rewards(np.array([1.0]))
    >>> r_bar.value
    0.5

    :param step_size: α_R̄ (positive).
    :param estimator: ``"ema"`` (move towards each reward) or ``"td"`` (move by the mean
        differential TD error of each batch).
    :param initial_value: R̄₀.
    """

    def __init__(
        self, step_size: float = 3e-4, estimator: str = "ema", initial_value: float = 0.0
    ) -> None:
        if not (isinstance(step_size, (int, float)) and 0.0 < float(step_size) <= 1.0):
            raise ValueError(f"r_bar_step_size must be in (0, 1], got {step_size!r}")
        if estimator not in R_BAR_ESTIMATORS:
            raise ValueError(
                f"r_bar_estimator must be one of {', '.join(R_BAR_ESTIMATORS)}, got {estimator!r}"
            )
        self.step_size = float(step_size)
        self.estimator = estimator
        self.value = float(initial_value)

    def observe_rewards(self, rewards: np.ndarray) -> None:
        """EMA rule: one update per reward, in order (no-op for the ``"td"`` estimator)."""
        if self.estimator != "ema":
            return
        value = self.value
        for r in np.asarray(rewards, dtype=np.float64).ravel():
            value = (1.0 - self.step_size) * value + self.step_size * float(r)  # R̄ ← (1−α)R̄ + αr
        self.value = value

    def observe_td_errors(self, mean_td_error: float) -> None:
        """TD rule: ``R̄ ← R̄ + α_R̄·mean(δ)`` (no-op for the ``"ema"`` estimator)."""
        if self.estimator != "td":
            return
        self.value += self.step_size * float(mean_td_error)
