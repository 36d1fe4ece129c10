"""The policy loss of :class:`~sb3_continuing.ContinuingSAC` and its variants (sections 4–5).

The loss is the negated objective, averaged over the batch ``{(sᵢ, aᵢ ~ π(·|sᵢ))}``; ``Q`` is
``min_j Q_j(sᵢ, aᵢ)``, ``α̂`` the temperature of the policy objective (α, or α̃ while the
α̃-toggle is on):

================== ============================================= ===========================
objective          J(θ) (maximized)                              paper
================== ============================================= ===========================
``"sac"``          ``E[Q − α̂·log π]``                           section 4, J(θ)
``"no_entropy"``   ``E[Q]``                                     section 4, diagnostic
``"entropy_only"`` ``E[−α^s·log π]``, ``α^s = α̂·sign(E[log π + H̄])`` section 4, J^H(θ)
================== ============================================= ===========================

With ``q_scaled=True`` the terms are scaled as in J^α̃(θ) of section 5: ``Q/η_Q`` and
``α̂·log π/|A|``. A policy action penalty (Bjorck et al. 2022, section 5) adds
``λ·E[‖aᵢ‖₂]`` to the loss, ``aᵢ`` the squashed action in ``[−1, 1]^|A|``.
"""

from __future__ import annotations

import torch as th

from sb3_continuing.common.sac_losses import BATCH_DIMS, batch_mean

POLICY_OBJECTIVES: tuple[str, ...] = ("sac", "no_entropy", "entropy_only")


def check_policy_objective(objective: str) -> None:
    """Raise ``ValueError`` unless ``objective`` is one of :data:`POLICY_OBJECTIVES`."""
    if objective not in POLICY_OBJECTIVES:
        raise ValueError(
            f"policy_objective must be one of {', '.join(POLICY_OBJECTIVES)}, got {objective!r}"
        )


def policy_loss(
    min_q: th.Tensor,
    log_prob: th.Tensor,
    actions: th.Tensor,
    alpha_hat: th.Tensor | float,
    *,
    objective: str = "sac",
    eta_q: th.Tensor | float = 1.0,
    action_dim: int = 1,
    q_scaled: bool = False,
    target_entropy: th.Tensor | float = 0.0,
    action_penalty: th.Tensor | float = 0.0,
) -> th.Tensor:
    """The policy loss ``−J(θ)`` (plus ``λ·E‖a‖₂``) of one batch.

    Elementwise over leading dimensions (:mod:`sb3_continuing.common.sac_losses`): a population's
    ``(K, batch, 1)`` values with per-agent ``alpha_hat``, ``eta_q``, ``target_entropy`` and
    ``action_penalty`` of shape ``(K, 1, 1)`` give one loss per agent, shape ``(K,)``.

    >>> q, log_pi, a = th.tensor([[2.0], [4.0]]), th.tensor([[-1.0], [1.0]]), th.zeros(2, 1)
    >>> float(policy_loss(q, log_pi, a, 0.5))  # E[α·log π − Q] = (−2.5 − 3.5)/2
    -3.0
    >>> float(policy_loss(q, log_pi, a, 0.5, q_scaled=True, eta_q=2.0, action_dim=2))
    -1.5

    :param min_q: ``min_j Q_j(s, a)``, shape ``(batch, 1)``.
    :param log_prob: ``log π(a|s)``, shape ``(batch, 1)``.
    :param actions: the squashed actions ``a ~ π(·|s)``, shape ``(batch, |A|)``.
    :param alpha_hat: the temperature of the objective (α, or α̃ while the toggle is on).
    :param objective: one of :data:`POLICY_OBJECTIVES`.
    :param eta_q: η_Q (used when ``q_scaled``).
    :param action_dim: ``|A|`` (used when ``q_scaled``).
    :param q_scaled: divide ``Q`` by η_Q and ``log π`` by ``|A|``.
    :param target_entropy: H̄ (used by ``"entropy_only"``).
    :param action_penalty: λ of the ``λ·‖a‖₂`` policy action penalty.
    """
    q_term = min_q / eta_q if q_scaled else min_q
    log_pi_term = log_prob / action_dim if q_scaled else log_prob
    if objective == "sac":
        loss = batch_mean(alpha_hat * log_pi_term - q_term)
    elif objective == "no_entropy":
        loss = batch_mean(-q_term)
    elif objective == "entropy_only":
        # α^s = α·sign(E[log π + H̄]): raise the entropy while it is below H̄, lower it above
        mean_gap = (log_prob.detach() + target_entropy).mean(dim=BATCH_DIMS, keepdim=True)
        loss = batch_mean(alpha_hat * th.sign(mean_gap) * log_pi_term)
    else:
        check_policy_objective(objective)
    if isinstance(action_penalty, th.Tensor) or action_penalty:
        # −J + λ·E‖a‖₂
        loss = loss + batch_mean(action_penalty * actions.norm(dim=-1, keepdim=True))
    return loss
