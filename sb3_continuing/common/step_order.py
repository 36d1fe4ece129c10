"""The order of one gradient step of continuing SAC, written once for one agent and for K.

:meth:`ContinuingSAC.train <sb3_continuing.sac.continuing_sac.ContinuingSAC.train>` (plain
modules, one agent) and :meth:`StackedSAC.update
<sb3_continuing.population.stacked_update.StackedSAC.update>` (stacked weights, K agents) each
implement the :class:`GradientStep` operations over their own networks and call
:func:`gradient_step`, which fixes their order (SB3's ``SAC.train``, with TD3's delayed policy
update of the authors' code):

1. if the actor learns on this step: ``a ~ π(·|s)`` and a temperature step on ``log π(a|s)``;
   else α as it is;
2. the critic step with that α (its target ``y = r − R̄ + γ·(min_j Q̄_j(s′, a′) − α·log π(a′|s′))``
   draws ``a′ ~ π(·|s′)`` after ``a``);
3. the actor step; with ``policy_delay = d``, ``d`` of them on every d-th step (each after the
   first on a new ``a ~ π(·|s)`` and its own temperature step) and none on the others
   (:func:`actor_updates_at`);
4. the Polyak update of the target critics.

The rules that both paths share are here too: the delay (:func:`actor_updates_at`), the
temperature loss's weight (:func:`temperature_loss_weight`), the policy's temperature α̂ of the
α̃-toggle (:func:`policy_temperature`) and SB3's log keys (:data:`TRAIN_KEYS`). The losses are
:mod:`sb3_continuing.common.sac_losses`.
"""

from __future__ import annotations

from typing import Protocol

import torch as th

ENT_COEF = "train/ent_coef"
ENT_COEF_LOSS = "train/ent_coef_loss"
CRITIC_LOSS = "train/critic_loss"
ACTOR_LOSS = "train/actor_loss"
Q_STD = "train/q_std"
NEG_LOG_PI = "train/neg_log_pi"
ETA_Q = "train/eta_q"
#: The per-update values logged under SB3's names (and this project's ``q_std``,
#: ``neg_log_pi``, ``eta_q``): the mean of a ``train`` call's gradient steps.
TRAIN_KEYS: tuple[str, ...] = (
    ENT_COEF,
    ENT_COEF_LOSS,
    CRITIC_LOSS,
    ACTOR_LOSS,
    Q_STD,
    NEG_LOG_PI,
    ETA_Q,
)
TEMPERATURE_LOSSES: tuple[str, ...] = ("log_alpha", "alpha")


class GradientStep(Protocol):
    """What one implementation of the update does at each point of :func:`gradient_step`."""

    def sample_policy(self, repeat: int) -> tuple[th.Tensor, th.Tensor]:
        """``a ~ π(·|s)`` and ``log π(a|s)`` (one column) for the ``repeat``-th actor step."""
        ...

    def temperature_step(self, log_prob: th.Tensor) -> th.Tensor:
        """α for this step (detached), after a step of the temperature where it learns."""
        ...

    def current_temperature(self) -> th.Tensor:
        """α as it is (detached): a step without actor update."""
        ...

    def log(self, key: str, value: th.Tensor) -> None:
        """Keep a value of this step under ``key`` (one of :data:`TRAIN_KEYS`)."""
        ...

    def critic_step(self, ent_coef: th.Tensor) -> None:
        """The critics' loss against the differential TD target and their optimizer step."""
        ...

    def actor_step(self, actions: th.Tensor, log_prob: th.Tensor, ent_coef: th.Tensor) -> None:
        """The policy loss (with α̂ of :func:`policy_temperature`) and the actor's step."""
        ...

    def update_targets(self) -> None:
        """The Polyak update of the target critics."""
        ...


def gradient_step(step: GradientStep, actor_updates: int) -> None:
    """One gradient step in continuing SAC's order (the module's docstring), ``actor_updates``
    actor steps after the critic's (:func:`actor_updates_at`).

    >>> class Trace:
    ...     def __init__(self): self.calls = []
    ...     def sample_policy(self, repeat): self.calls.append(f"pi{repeat}"); return 0, 0
    ...     def temperature_step(self, log_prob): self.calls.append("alpha"); return 1
    ...     def current_temperature(self): self.calls.append("alpha now"); return 1
    ...     def log(self, key, value): pass
    ...     def critic_step(self, ent_coef): self.calls.append("critic")
    ...     def actor_step(self, actions, log_prob, ent_coef): self.calls.append("actor")
    ...     def update_targets(self): self.calls.append("targets")
    >>> trace = Trace(); gradient_step(trace, 2); trace.calls
    ['pi0', 'alpha', 'critic', 'actor', 'pi1', 'alpha', 'actor', 'targets']
    >>> trace = Trace(); gradient_step(trace, 0); trace.calls
    ['alpha now', 'critic', 'targets']
    """
    actions_pi = log_prob = None
    if actor_updates:
        actions_pi, log_prob = step.sample_policy(0)  # a by the current actor for s
        ent_coef = step.temperature_step(log_prob)
    else:
        ent_coef = step.current_temperature()
    step.log(ENT_COEF, ent_coef)
    step.critic_step(ent_coef)
    for repeat in range(actor_updates):
        if repeat:  # the delay made up for: another temperature and actor step
            actions_pi, log_prob = step.sample_policy(repeat)
            ent_coef = step.temperature_step(log_prob)
        assert actions_pi is not None
        assert log_prob is not None
        step.actor_step(actions_pi, log_prob, ent_coef)
    step.update_targets()


def actor_updates_at(n_updates: int, policy_delay: int) -> int:
    """The actor steps of gradient step ``n_updates + 1`` under TD3's delayed policy update:
    ``policy_delay`` on every ``policy_delay``-th step, else 0 (the authors' code).

    >>> [actor_updates_at(n, 2) for n in range(4)], actor_updates_at(7, 1)
    ([0, 2, 0, 2], 1)
    """
    return policy_delay if (n_updates + 1) % policy_delay == 0 else 0


def temperature_loss_weight(log_ent_coef: th.Tensor, temperature_loss: str) -> th.Tensor:
    """The factor of ``J(α) = E[−weight·(log π + H̄)]``: ``log α`` (SAC's rule,
    ``"log_alpha"``) or ``α`` (the authors' code, ``"alpha"``).

    >>> temperature_loss_weight(th.tensor(0.0), "alpha")
    tensor(1.)
    """
    if temperature_loss == "alpha":
        return log_ent_coef.exp()
    return log_ent_coef


def policy_temperature(
    ent_coef: th.Tensor, toggle_on: bool | th.Tensor | None, alpha_tilde: float | th.Tensor
) -> th.Tensor | float:
    """α̂ of the policy loss: α̃ where the α̃-toggle is on, else α.

    :param ent_coef: α (one agent's, or ``(K, 1, 1)``).
    :param toggle_on: ``None`` or a bool for one agent; ``(K,)`` bools for a population.
    :param alpha_tilde: α̃ (a float, or ``(K, 1, 1)``).

    >>> alpha = th.tensor(0.5)
    >>> policy_temperature(alpha, True, 0.02), policy_temperature(alpha, None, 0.02)
    (0.02, tensor(0.5000))
    >>> policy_temperature(th.full((2, 1, 1), 0.5), th.tensor([True, False]), 0.02).flatten()
    tensor([0.0200, 0.5000])
    """
    if isinstance(toggle_on, th.Tensor):
        return th.where(toggle_on.view(-1, 1, 1), alpha_tilde, ent_coef)
    return alpha_tilde if toggle_on else ent_coef
