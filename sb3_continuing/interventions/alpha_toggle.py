"""The α̃-toggle intervention (paper section 5, algorithm 1, blue lines).

Performance is estimated in non-overlapping periods of ``period`` (100) steps: the performance
``R̄ᵢ^α̃`` of period ``i`` is the mean reward received in it. With ``j`` the newest complete
period,

- if ``R̄ⱼ^α̃ ≤ R̄ⱼ₋₁^α̃`` the policy objective uses the fixed temperature ``α̂ = α̃`` and the
  temperature's updates are paused (step size ``λ̂_α = 0``);
- otherwise ``α̂ = α`` (the auto-tuned temperature) and its updates resume.

Before two periods are complete the toggle is off. :class:`AlphaToggle` is plain Python state
(picklable): :class:`~sb3_continuing.ContinuingSAC` keeps it as ``model.alpha_toggle_state``,
feeds it every learning reward, and saves it with the model.
"""

from __future__ import annotations

import numpy as np


class AlphaToggle:
    """State of the α̃-toggle: the current period's sum, the last two period means, on/off.

    >>> toggle = AlphaToggle(alpha_tilde=0.02, period=2)
    >>> toggle.observe_rewards(np.array([1.0, 1.0, 0.0, 0.0]))  # periods: mean 1, then mean 0
    >>> toggle.on  # the newest period is worse: use α̃ and pause the temperature
    True
    >>> toggle.observe_rewards(np.array([5.0, 5.0]))
    >>> toggle.on
    False

    :param alpha_tilde: α̃, the fixed temperature used while the toggle is on (paper: 0.02).
    :param period: steps per performance period (paper: 100).
    """

    def __init__(self, alpha_tilde: float = 0.02, period: int = 100) -> None:
        check_alpha_toggle_args(alpha_tilde, period)
        self.alpha_tilde = float(alpha_tilde)
        self.period = int(period)
        self.on = False
        self.period_sum = 0.0
        self.period_steps = 0
        self.previous_mean: float | None = None  # R̄ⱼ₋₁^α̃
        self.newest_mean: float | None = None  # R̄ⱼ^α̃
        self.periods_completed = 0
        self.switches = 0
        # steps observed (and among them, with the toggle on) in the current logging window
        self.window_steps = 0
        self.window_on_steps = 0

    def observe_rewards(self, rewards: np.ndarray) -> None:
        """Add the learning rewards of one environment step (one per parallel env, in order)."""
        for r in np.asarray(rewards, dtype=np.float64).ravel():
            self.period_sum += float(r)
            self.period_steps += 1
            if self.period_steps == self.period:
                self._end_period(self.period_sum / self.period)
            # the decision taken at the end of a period holds for the steps that follow it
            self.window_steps += 1
            self.window_on_steps += int(self.on)

    def follow(self, on: bool) -> None:
        """One step whose decision was taken elsewhere: with the authors' adaptive target
        entropy (:mod:`sb3_continuing.interventions.adaptive_target_entropy`) its period comparison
        decides the toggle, and this state only keeps the switch and window counts."""
        self.switches += int(on != self.on)
        self.on = bool(on)
        self.window_steps += 1
        self.window_on_steps += int(self.on)

    def _end_period(self, mean: float) -> None:
        self.previous_mean, self.newest_mean = self.newest_mean, mean
        self.period_sum, self.period_steps = 0.0, 0
        self.periods_completed += 1
        if self.previous_mean is not None:
            on = self.newest_mean <= self.previous_mean  # R̄ⱼ ≤ R̄ⱼ₋₁ → α̂ = α̃, λ̂_α = 0
            self.switches += int(on != self.on)
            self.on = on

    def pop_window_fraction(self) -> float:
        """Fraction of the logging window's steps with α̃ in use; starts a new window."""
        fraction = self.window_on_steps / self.window_steps if self.window_steps else float(self.on)
        self.window_steps = self.window_on_steps = 0
        return fraction

    def configure(self, alpha_tilde: float, period: int) -> None:
        """Change the settings and keep the state (a resumed run keeps its periods)."""
        check_alpha_toggle_args(alpha_tilde, period)
        if int(period) != self.period:
            self.period_sum, self.period_steps = 0.0, 0
        self.alpha_tilde, self.period = float(alpha_tilde), int(period)


def check_alpha_toggle_args(alpha_tilde: float, period: int) -> None:
    """Raise ``ValueError`` unless ``alpha_tilde > 0`` and ``period`` is a positive int."""
    if (
        not isinstance(alpha_tilde, (int, float))
        or isinstance(alpha_tilde, bool)
        or alpha_tilde <= 0
    ):
        raise ValueError(f"alpha_tilde must be a positive float, got {alpha_tilde!r}")
    if not isinstance(period, (int, np.integer)) or isinstance(period, bool) or period <= 0:
        raise ValueError(f"alpha_toggle_period must be a positive int, got {period!r}")
