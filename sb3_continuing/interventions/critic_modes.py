"""Diagnostic experiments of paper section 4, as switches of :class:`~sb3_continuing.ContinuingSAC`.

=================================== ============================= ==================================
experiment                          keyword                       what changes
=================================== ============================= ==================================
policy objective without entropy    ``policy_objective=            ``J(θ) = E[min_j Q_j(s, a)]``
                                    "no_entropy"``
entropy-only objective              ``policy_objective=            ``J^H(θ) = E[−α^s·log π]``,
                                    "entropy_only"``               ``α^s = α·sign(E[log π + H̄])``
non-stationary critic               ``critic_mode=                 the critic is re-initialized
                                    "reinitialized"``              (randomly) at every gradient
                                                                   step and never trained
fixed critic                        ``critic_mode="fixed"``       initialized once, never trained
fixed behaviour                     ``mu_tilde=μ̃, sigma_tilde=σ̃`` actions ``a = tanh(x)``,
                                                                   ``x ~ N(μ̃, σ̃)`` per dimension,
                                                                   for collecting only; learning
                                                                   goes on as usual
=================================== ============================= ==================================

Whatever the switches, training logs ``train/q_std`` (standard deviation across the batch of
``min_j Q_j(s, a)``, ``a ~ π(·|s)``) and ``train/neg_log_pi`` (``−E[log π(a|s)]``): the paper's
explanation of failure is a critic whose values vary a lot across states.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_continuing.common.networks import orthogonal_init_
from sb3_continuing.interventions.network_reset import reinitialize_

CRITIC_MODES: tuple[str, ...] = ("learned", "fixed", "reinitialized")


def check_critic_mode(mode: Any) -> None:
    """Raise ``ValueError`` unless ``mode`` is one of :data:`CRITIC_MODES`."""
    if mode not in CRITIC_MODES:
        raise ValueError(f"critic_mode must be one of {', '.join(CRITIC_MODES)}, got {mode!r}")


def check_fixed_behavior(mu_tilde: Any, sigma_tilde: Any) -> None:
    """Both ``None`` (off), or a finite ``mu_tilde`` and a positive ``sigma_tilde``."""
    if mu_tilde is None and sigma_tilde is None:
        return
    if mu_tilde is None or sigma_tilde is None:
        raise ValueError(
            "mu_tilde and sigma_tilde must be set together (fixed behaviour), got "
            f"mu_tilde={mu_tilde!r}, sigma_tilde={sigma_tilde!r}"
        )
    if (
        isinstance(mu_tilde, bool)
        or not isinstance(mu_tilde, (int, float))
        or not np.isfinite(mu_tilde)
    ):
        raise ValueError(f"mu_tilde must be a finite float, got {mu_tilde!r}")
    if (
        isinstance(sigma_tilde, bool)
        or not isinstance(sigma_tilde, (int, float))
        or not np.isfinite(sigma_tilde)
        or sigma_tilde <= 0
    ):
        raise ValueError(f"sigma_tilde must be a positive float, got {sigma_tilde!r}")


def fixed_behavior_actions(
    mu_tilde: float, sigma_tilde: float, n_envs: int, action_dim: int
) -> np.ndarray:
    """Squashed actions ``tanh(x)``, ``x ~ N(μ̃, σ̃)``, shape ``(n_envs, action_dim)``, in
    ``[−1, 1]`` (drawn with numpy's global generator, which SB3 seeds).

    >>> np.random.seed(0)
    >>> actions = fixed_behavior_actions(0.0, 1e-9, 2, 3)
    >>> actions.shape, bool(abs(actions).max() < 1e-6)
    ((2, 3), True)
    """
    # numpy's global generator: SB3's set_random_seed seeds it, checkpoints record it
    x = np.random.normal(mu_tilde, sigma_tilde, size=(n_envs, action_dim))  # noqa: NPY002
    return np.tanh(x)


def reinitialize_critic_(model: Any) -> None:
    """Draw new critics (and copy them into the targets) for the non-stationary critic."""
    reinitialize_(model.critic)
    if getattr(model.policy, "ortho_init", False):
        orthogonal_init_(model.critic)  # the initializer the critic was built with
    model.critic_target.load_state_dict(model.critic.state_dict())
