"""Interventions as SB3 callbacks, for users who add them to ``learn(callback=...)``.

Each callback is a second door to the same mechanism as the keyword of
:class:`~sb3_continuing.ContinuingSAC`: at the start of training it calls the model's
``enable_*`` method, and from then on the model's own hooks do the work. The state lives on the
model (``model.alpha_toggle_state``, ``model.rnd``, ``model.network_reset_state``), so
``CheckpointCallback`` and ``model.save`` carry it, and a resumed run that passes the callback
again keeps that state. The callbacks combine with SB3's own (``CallbackList``,
``CheckpointCallback``, ``EvalCallback``).

>>> from stable_baselines3.common.callbacks import CallbackList
>>> from sb3_continuing import ContinuingSAC, make_env
>>> model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"), learning_starts=50)
>>> callbacks = CallbackList([AlphaToggleCallback(alpha_tilde=0.02), NetworkResetCallback(50)])
>>> _ = model.learn(100, callback=callbacks)
>>> model.alpha_toggle_state.periods_completed, model.network_reset_state.resets_done
(1, 2)

The metrics callback of the episodic baseline is re-exported here too
(:class:`~sb3_continuing.common.step_metrics.ContinuingMetricsCallback`).
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from sb3_continuing.common.step_metrics import ContinuingMetricsCallback
from sb3_continuing.interventions.hooks import InterventionsMixin

__all__ = [
    "AlphaToggleCallback",
    "ContinuingMetricsCallback",
    "InterventionCallback",
    "NetworkResetCallback",
    "RNDCallback",
]


class InterventionCallback(BaseCallback):
    """Base class: enable an intervention on the model when training starts.

    :param verbose: SB3's verbosity.
    """

    def __init__(self, verbose: int = 0) -> None:
        super().__init__(verbose)

    def _on_training_start(self) -> None:
        if not isinstance(self.model, InterventionsMixin):
            got = type(self.model).__name__
            raise TypeError(f"{type(self).__name__} needs a ContinuingSAC model, got {got}")
        self._enable(self.model)

    def _enable(self, model: Any) -> None:
        raise NotImplementedError

    def _on_step(self) -> bool:
        return True


class AlphaToggleCallback(InterventionCallback):
    """The α̃-toggle (section 5): ``model.enable_alpha_toggle(alpha_tilde, period)``.

    :param alpha_tilde: α̃ (paper: 0.02).
    :param period: steps per performance period (paper: 100).
    """

    def __init__(self, alpha_tilde: float = 0.02, period: int = 100, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.alpha_tilde = alpha_tilde
        self.period = period

    def _enable(self, model: Any) -> None:
        model.enable_alpha_toggle(self.alpha_tilde, self.period)


class RNDCallback(InterventionCallback):
    """Online RND (appendix A.1): ``model.enable_rnd(coef, rnd_kwargs)``.

    :param coef: ``c_int`` (paper: 0.3, 1, 3).
    :param rnd_kwargs: overrides of :data:`sb3_continuing.interventions.rnd.RND_DEFAULTS`.
    """

    def __init__(
        self, coef: float = 1.0, rnd_kwargs: dict[str, Any] | None = None, verbose: int = 0
    ) -> None:
        super().__init__(verbose)
        self.coef = coef
        self.rnd_kwargs = rnd_kwargs

    def _enable(self, model: Any) -> None:
        model.enable_rnd(self.coef, self.rnd_kwargs)


class NetworkResetCallback(InterventionCallback):
    """Periodic network resets (appendix): ``model.enable_network_resets(interval, variant)``.

    :param interval: steps between resets (paper: 5000, 10000, 20000).
    :param variant: ``"keep_alpha"``, ``"alpha"`` or ``"target_entropy"``.
    """

    def __init__(self, interval: int, variant: str = "keep_alpha", verbose: int = 0) -> None:
        super().__init__(verbose)
        self.interval = interval
        self.variant = variant

    def _enable(self, model: Any) -> None:
        model.enable_network_resets(self.interval, self.variant)
