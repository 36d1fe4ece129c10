"""The update of :class:`~sb3_continuing.sac.continuing_sac.ContinuingSAC`: ``train()``, its hooks.

``train()`` is SAC's update with the differential TD target, split into small hooks
(:meth:`~ContinuingSACUpdate._process_batch`, :meth:`~ContinuingSACUpdate._entropy_coef_step`,
:meth:`~ContinuingSACUpdate._critic_target`, :meth:`~ContinuingSACUpdate._critic_loss`,
:meth:`~ContinuingSACUpdate._actor_loss`, :meth:`~ContinuingSACUpdate._after_critic_step`,
:meth:`~ContinuingSACUpdate._update_targets`) that the interventions extend; each gradient step
runs in the order of :func:`~sb3_continuing.common.step_order.gradient_step` through
:class:`_AgentStep`. :class:`ContinuingSACUpdate` is mixed into ``ContinuingSAC`` (first of its
bases, so these are ``ContinuingSAC``'s methods).
"""

from __future__ import annotations

from collections import defaultdict
from contextlib import nullcontext
from typing import TYPE_CHECKING

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import polyak_update

from sb3_continuing.common.nan_guard import check_finite
from sb3_continuing.common.sac_losses import (
    critic_loss,
    differential_td_target,
    entropy_coef_loss,
    soft_state_value,
)
from sb3_continuing.common.step_order import (
    ACTOR_LOSS,
    CRITIC_LOSS,
    ENT_COEF_LOSS,
    actor_updates_at,
    temperature_loss_weight,
)
from sb3_continuing.common.step_order import gradient_step as run_gradient_step
from sb3_continuing.sac.fast_update import (
    action_log_prob,
    critic_only_parameters,
    frozen_parameters,
    min_q,
    polyak_update_foreach,
    q_values,
    set_fused_adam,
)
from sb3_continuing.sac.her import her_can_sample
from sb3_continuing.sac.n_step import buffer_n_steps, check_n_step_settings, discount_sum

if TYPE_CHECKING:
    from stable_baselines3 import SAC

    from sb3_continuing.interventions.hooks import InterventionsMixin
    from sb3_continuing.sac.average_reward import AverageReward

    class _Base(InterventionsMixin, SAC):
        _average_reward: AverageReward
        fast_update: bool
        policy_delay: int
        temperature_loss: str
        _train_stats: dict[str, list[float]]

        @property
        def r_bar(self) -> float: ...

else:
    _Base = object

__all__ = ["ContinuingSACUpdate"]


class ContinuingSACUpdate(_Base):
    """``train()`` of :class:`~sb3_continuing.sac.continuing_sac.ContinuingSAC` and its hooks
    (mixed into it; the attributes are ``ContinuingSAC``'s)."""

    def _log_train(self, key: str, value: float | th.Tensor) -> None:
        """Collect a per-gradient-step value; the mean is recorded at the end of ``train``.

        A loss that is NaN or infinite stops training here, before its optimizer step, with
        :class:`~sb3_continuing.common.nan_guard.NonFiniteTrainingError` naming it and the step.
        """
        number = float(value.item() if isinstance(value, th.Tensor) else value)
        if "loss" in key:
            check_finite(key, number, self.num_timesteps)
        self._train_stats[key].append(number)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SAC's update with the differential TD target: each gradient step in the order of
        :func:`~sb3_continuing.common.step_order.gradient_step` (SB3's, with TD3's delayed policy
        update), its parts through the hooks below."""
        if not her_can_sample(self.replay_buffer, self.env, self.num_timesteps):
            return  # a HER buffer before the first reset: nothing to relabel yet
        self.policy.set_training_mode(True)
        self._update_learning_rate([])
        optimizers = [self.actor.optimizer, self.critic.optimizer, self.ent_coef_optimizer]
        set_fused_adam(optimizers, self.fast_update)
        self._train_stats = defaultdict(list)

        for gradient_step in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            replay_data = self._process_batch(replay_data)
            if self.use_sde:
                self.actor.reset_noise()
            actor_updates = actor_updates_at(self._n_updates + gradient_step, self.policy_delay)
            run_gradient_step(_AgentStep(self, replay_data, gradient_step), actor_updates)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for key, values in self._train_stats.items():
            self.logger.record(key, float(np.mean(values)))

    def _critic_step(self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor) -> None:
        """The critic's loss against the target of :meth:`_critic_target` and its step."""
        with th.no_grad():
            target_q_values = self._critic_target(replay_data, ent_coef)
        current_q_values = self._q_values(
            self.critic, replay_data.observations, replay_data.actions
        )
        critic_loss = self._critic_loss(current_q_values, target_q_values)
        self._log_train(CRITIC_LOSS, critic_loss)
        if self._critic_update_enabled():  # off for the fixed / re-drawn critic diagnostics
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
        self._after_critic_step(replay_data, current_q_values, target_q_values)

    def _actor_step(
        self,
        replay_data: ReplayBufferSamples,
        actions_pi: th.Tensor,
        log_prob: th.Tensor,
        ent_coef: th.Tensor,
    ) -> None:
        """One optimizer step of the actor on the policy loss of :meth:`_actor_loss`."""
        # fast: the actor loss is back-propagated into the actor only (same actor gradient)
        with (
            frozen_parameters(critic_only_parameters(self.critic, self.actor.optimizer))
            if self.fast_update
            else nullcontext()
        ):
            actor_loss = self._actor_loss(replay_data, actions_pi, log_prob, ent_coef)
        self._log_train(ACTOR_LOSS, actor_loss)
        self.actor.optimizer.zero_grad()
        actor_loss.backward()
        self.actor.optimizer.step()

    # ------------------------------------------------------------------ hooks of `train`
    def _process_batch(self, replay_data: ReplayBufferSamples) -> ReplayBufferSamples:
        """Hook: change a sampled batch before it is used (RND's intrinsic reward, a re-drawn
        critic)."""
        return self._interventions_before_batch(replay_data)

    def _current_ent_coef(self) -> th.Tensor:
        """α now, detached (so the other losses do not move it; softlearning issue 60)."""
        if self.ent_coef_optimizer is None or self.log_ent_coef is None:
            return self.ent_coef_tensor
        return th.exp(self.log_ent_coef.detach())

    def _entropy_coef_step(self, log_prob: th.Tensor) -> th.Tensor:
        """Hook: return α for this step, after optimizing it when it is learned (SAC's rule
        ``J(α) = E[−log α·(log π + H̄)]``, or the authors' ``E[−α·(log π + H̄)]`` with
        ``temperature_loss="alpha"``)."""
        ent_coef = self._current_ent_coef()
        if self.ent_coef_optimizer is None or self.log_ent_coef is None:
            return ent_coef
        assert isinstance(self.target_entropy, float)
        weight = temperature_loss_weight(self.log_ent_coef, self.temperature_loss)
        ent_coef_loss = entropy_coef_loss(weight, log_prob, self.target_entropy)
        self._log_train(ENT_COEF_LOSS, ent_coef_loss)
        if self._ent_coef_update_enabled():
            self.ent_coef_optimizer.zero_grad()
            ent_coef_loss.backward()
            self.ent_coef_optimizer.step()
        return ent_coef

    def _ent_coef_update_enabled(self) -> bool:
        """Hook: whether the temperature is optimized on this gradient step (paused while the
        α̃-toggle is on, and for network reset-α)."""
        return self._temperature_updates_enabled()

    def _batch_rewards(self, replay_data: ReplayBufferSamples) -> th.Tensor:
        """Hook: the rewards that enter the critic target (plus ``c_int·r_int`` with RND)."""
        return self._with_intrinsic_reward(replay_data.rewards)

    def _next_state_value(self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor) -> th.Tensor:
        """``min_j Q̄_j(s′, a′) − α·log π(a′|s′)`` with ``a′ ~ π(·|s′)``."""
        next_actions, next_log_prob = self._action_log_prob(replay_data.next_observations)
        next_q_values = th.cat(
            self._q_values(self.critic_target, replay_data.next_observations, next_actions), dim=1
        )
        next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
        return soft_state_value(next_q_values, ent_coef, next_log_prob.reshape(-1, 1))

    def _action_log_prob(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """``a ~ π(·|s)`` and ``log π(a|s)`` for the update: SB3's ``actor.action_log_prob``, or
        with ``fast_update`` the same operations as plain functions
        (:func:`~sb3_continuing.sac.fast_update.action_log_prob`)."""
        if self.fast_update:
            return action_log_prob(self.actor, obs)
        return self.actor.action_log_prob(obs)

    def _q_values(
        self, critic: th.nn.Module, obs: th.Tensor, actions: th.Tensor
    ) -> tuple[th.Tensor, ...]:
        """Every ``Q_j(s, a)`` of ``critic`` (the critics or their targets): SB3's call, or with
        ``fast_update`` the same operations as plain functions
        (:func:`~sb3_continuing.sac.fast_update.q_values`)."""
        if self.fast_update:
            return q_values(critic, obs, actions)
        return critic(obs, actions)

    def _critic_target(self, replay_data: ReplayBufferSamples, ent_coef: th.Tensor) -> th.Tensor:
        """Hook: the differential TD target ``y = r − R̄ + γ·(min_j Q̄_j(s′,a′) − α·log π(a′|s′))``
        (paper, equation of J(φ_i) in section 3). ``done`` is always 0 in a continuing task.

        From an n-step buffer (``discounts`` in the batch), the differential n-step target
        ``Σ_{k<m} γ^k·(r_{t+k} − R̄) + γ^m·(min_j Q̄_j(s_{t+m},a′) − α·log π(a′|s_{t+m}))``
        (:mod:`sb3_continuing.sac.n_step`)."""
        rewards = self._batch_rewards(replay_data)
        next_value = self._next_state_value(replay_data, ent_coef)
        discounts = replay_data.discounts
        if discounts is None:
            return differential_td_target(rewards, self.r_bar, self.gamma, next_value)
        n_steps = buffer_n_steps(self.replay_buffer)
        gamma = float(getattr(self.replay_buffer, "gamma", self.gamma))
        check_n_step_settings(n_steps, gamma, self.rnd_coef)
        r_bar_weight = discount_sum(discounts, gamma) if n_steps > 1 else 1.0  # Σ_{k<m} γ^k
        return rewards - self.r_bar * r_bar_weight + discounts * next_value

    def _critic_loss(
        self, current_q_values: tuple[th.Tensor, ...], target_q_values: th.Tensor
    ) -> th.Tensor:
        """Hook: ``½·Σ_i MSE(Q_i(s, a), y)``."""
        return critic_loss(current_q_values, target_q_values)

    def _after_critic_step(
        self,
        replay_data: ReplayBufferSamples,
        current_q_values: tuple[th.Tensor, ...],
        target_q_values: th.Tensor,
    ) -> None:
        """Hook after the critic step; moves R̄ by the mean TD error for ``r_bar_estimator="td"``."""
        if self._average_reward.estimator == "td":
            # δ = y − Q(s, a), y computed with the current R̄ (value-based reward centering)
            q_mean = th.stack([q.detach() for q in current_q_values]).mean(dim=0)
            self._average_reward.observe_td_errors(float((target_q_values - q_mean).mean()))

    def _actor_loss(
        self,
        replay_data: ReplayBufferSamples,
        actions_pi: th.Tensor,
        log_prob: th.Tensor,
        ent_coef: th.Tensor,
    ) -> th.Tensor:
        """Hook: ``E[α·log π(a|s) − min_j Q_j(s, a)]``, ``a ~ π(·|s)`` (the negated J(θ)), or a
        variant of :mod:`sb3_continuing.interventions.policy_objective` chosen by the switches."""
        # fast: ∂/∂a through the minimizing critic only (sb3_continuing.sac.fast_update.min_q)
        min_qf_pi = min_q(self.critic, replay_data.observations, actions_pi, self.fast_update)
        return self._policy_loss(min_qf_pi, log_prob, actions_pi, ent_coef)

    def _update_targets(self) -> None:
        """Hook: Polyak update of the target critics."""
        update = polyak_update_foreach if self.fast_update else polyak_update
        update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
        polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)


class _AgentStep:
    """:class:`~sb3_continuing.common.step_order.GradientStep` of one agent: the hooks of
    :class:`ContinuingSAC` on one sampled batch."""

    def __init__(self, model: ContinuingSACUpdate, data: ReplayBufferSamples, index: int) -> None:
        self.model, self.data, self.index = model, data, index

    def sample_policy(self, repeat: int) -> tuple[th.Tensor, th.Tensor]:
        actions, log_prob = self.model._action_log_prob(self.data.observations)
        return actions, log_prob.reshape(-1, 1)

    def temperature_step(self, log_prob: th.Tensor) -> th.Tensor:
        return self.model._entropy_coef_step(log_prob)

    def current_temperature(self) -> th.Tensor:
        return self.model._current_ent_coef()

    def log(self, key: str, value: th.Tensor) -> None:
        self.model._log_train(key, value)

    def critic_step(self, ent_coef: th.Tensor) -> None:
        self.model._critic_step(self.data, ent_coef)

    def actor_step(self, actions: th.Tensor, log_prob: th.Tensor, ent_coef: th.Tensor) -> None:
        self.model._actor_step(self.data, actions, log_prob, ent_coef)

    def update_targets(self) -> None:
        if self.index % self.model.target_update_interval == 0:
            self.model._update_targets()
