"""The interventions and diagnostics of paper sections 4–5 and the appendix, as switches.

:class:`InterventionsMixin` gives :class:`~sb3_continuing.ContinuingSAC` every switch: it holds
their state as explicit attributes of the model (saved and loaded with it), and the hooks of
``ContinuingSAC.train()`` call into it. Each switch is off by default; the keyword arguments of
``ContinuingSAC`` and the callbacks of :mod:`sb3_continuing.sac.callbacks` are two doors to the same
``enable_*`` methods.

========================== =============================================== ==================
state attribute            what                                            saved as
========================== =============================================== ==================
``alpha_toggle_state``     ``AlphaToggle``: period sums, last means, on     model data
``target_entropy_adapter`` ``AdaptiveTargetEntropy``: c, period, last mean  model data
``q_scale``                ``QScale``: η_Q                                  model data
``rnd``                    ``RND``: nets, normalizers, optimizer            torch state dicts
``network_reset_state``    ``NetworkReset``: next reset step, generator     model data
``observation_range``      ``ObservationRange``: the reward state term's    model data
                           running min and max
========================== =============================================== ==================

:data:`PAPER_SETTINGS` lists the settings of the paper's experiments by name.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_continuing.common.step_order import ETA_Q, NEG_LOG_PI, Q_STD, policy_temperature
from sb3_continuing.interventions.adaptive_target_entropy import AdaptiveTargetEntropy
from sb3_continuing.interventions.alpha_toggle import AlphaToggle, check_alpha_toggle_args
from sb3_continuing.interventions.critic_modes import (
    check_critic_mode,
    check_fixed_behavior,
    fixed_behavior_actions,
    reinitialize_critic_,
)
from sb3_continuing.interventions.network_reset import (
    NETWORK_RESET_SCOPES,
    NetworkReset,
    check_network_reset_args,
    draw_variant_,
    reset_networks,
    resettable_layers,
)
from sb3_continuing.interventions.policy_objective import check_policy_objective, policy_loss
from sb3_continuing.interventions.q_scaling import QScale
from sb3_continuing.interventions.rnd import RND, rnd_settings
from wrappers.action_penalty import ObservationRange, action_penalty, check_tau

if TYPE_CHECKING:
    from stable_baselines3.common.noise import ActionNoise

#: Settings of the paper's experiments (keyword arguments of ``ContinuingSAC``); ``policy_kwargs``
#: entries are merged into the user's ``policy_kwargs``. The one table of the paper's intervention
#: values: the experiment switches are named by these keywords, and the YAML presets
#: (``paper_alpha_toggle``) and shipped experiment files are checked against it
#: (``tests/runs/test_paper_settings_agree.py``).
PAPER_SETTINGS: dict[str, dict[str, Any]] = {
    "layer_norm": dict(policy_kwargs=dict(net_norm="layer")),
    "pnorm": dict(policy_kwargs=dict(net_norm="pnorm")),
    "layer_norm_both": dict(policy_kwargs=dict(net_norm="layer", norm_actor=True)),
    "pnorm_both": dict(policy_kwargs=dict(net_norm="pnorm", norm_actor=True)),
    "alpha_toggle": dict(alpha_toggle=True, alpha_tilde=0.02, ent_coef_learning_rate=1e-3),
    "alpha_toggle_ln": dict(
        alpha_toggle=True,
        alpha_tilde=0.02,
        ent_coef_learning_rate=1e-3,
        policy_kwargs=dict(net_norm="layer", norm_actor=True),
    ),
    "rnd": dict(rnd_coef=1.0),
    "network_reset": dict(network_reset_interval=10_000),
    "network_reset_alpha": dict(network_reset_interval=10_000, network_reset_variant="alpha"),
    "network_reset_target_entropy": dict(
        network_reset_interval=10_000, network_reset_variant="target_entropy"
    ),
    "reward_action_penalty": dict(reward_action_penalty=1e-3),
    "policy_action_penalty": dict(policy_action_penalty=1e-3),
    "no_entropy": dict(policy_objective="no_entropy"),
    "no_entropy_fixed_critic": dict(policy_objective="no_entropy", critic_mode="fixed"),
    "no_entropy_nonstationary_critic": dict(
        policy_objective="no_entropy", critic_mode="reinitialized"
    ),
    "entropy_only": dict(policy_objective="entropy_only"),
    "fixed_behavior": dict(mu_tilde=0.0, sigma_tilde=1.0),
    "value_based_centering": dict(r_bar_estimator="td"),
}


def paper_setting(name: str, **overrides: Any) -> dict[str, Any]:
    """Keyword arguments of the paper's experiment ``name`` (see :data:`PAPER_SETTINGS`).

    >>> paper_setting("alpha_toggle_ln", alpha_tilde=0.05)["policy_kwargs"]
    {'net_norm': 'layer', 'norm_actor': True}

    :param name: a key of :data:`PAPER_SETTINGS`.
    :param overrides: keyword arguments that replace the setting's (``policy_kwargs`` merged).
    """
    if name not in PAPER_SETTINGS:
        raise ValueError(f"unknown paper setting {name!r}; known: {', '.join(PAPER_SETTINGS)}")
    setting = {k: dict(v) if isinstance(v, dict) else v for k, v in PAPER_SETTINGS[name].items()}
    policy_kwargs = {**setting.pop("policy_kwargs", {}), **overrides.pop("policy_kwargs", {})}
    setting.update(overrides)
    if policy_kwargs:
        setting["policy_kwargs"] = policy_kwargs
    return setting


class InterventionsMixin:
    """Switches of sections 4–5 for a SAC subclass (see the module docstring).

    The class it is mixed into provides SB3's ``SAC`` attributes (``actor``, ``critic``,
    ``log_ent_coef``, ...) and ``_log_train(key, value)``.
    """

    if TYPE_CHECKING:
        num_timesteps: int
        seed: int | None
        device: th.device
        observation_space: spaces.Space
        action_space: spaces.Space
        policy: Any
        actor: Any
        critic: Any
        critic_target: Any
        target_entropy: Any
        log_ent_coef: th.Tensor | None
        ent_coef_tensor: th.Tensor

        def _log_train(self, key: str, value: float | th.Tensor) -> None: ...

    def _on_intervention_enabled(self) -> None:
        """Called by each ``enable_*`` method after the switch is on (the model re-records its
        hyper-parameters there)."""

    # ------------------------------------------------------------------ configuration
    def _configure_interventions(
        self,
        *,
        alpha_toggle: bool,
        alpha_tilde: float,
        alpha_toggle_period: int,
        adaptive_target_entropy: bool | None,
        q_scaled_objective: bool | None,
        rnd_coef: float | None,
        rnd_kwargs: dict[str, Any] | None,
        network_reset_interval: int | None,
        network_reset_variant: str,
        network_reset_scope: str,
        reward_action_penalty: float,
        reward_state_penalty: float | None,
        policy_action_penalty: float,
        policy_objective: str,
        critic_mode: str,
        mu_tilde: float | None,
        sigma_tilde: float | None,
    ) -> None:
        """Validate the switches and set their attributes (called by ``__init__``)."""
        if not isinstance(alpha_toggle, bool):
            raise TypeError(f"alpha_toggle must be a bool, got {alpha_toggle!r}")
        check_alpha_toggle_args(alpha_tilde, alpha_toggle_period)
        if adaptive_target_entropy is not None and not isinstance(adaptive_target_entropy, bool):
            raise TypeError(
                "adaptive_target_entropy must be None (with the α̃-toggle) or a bool, "
                f"got {adaptive_target_entropy!r}"
            )
        if network_reset_scope not in NETWORK_RESET_SCOPES:
            raise ValueError(
                f"network_reset_scope must be one of {', '.join(NETWORK_RESET_SCOPES)}, "
                f"got {network_reset_scope!r}"
            )
        if reward_state_penalty is not None:
            check_tau(reward_state_penalty, "reward_state_penalty")
        if q_scaled_objective is not None and not isinstance(q_scaled_objective, bool):
            raise TypeError(
                f"q_scaled_objective must be None or a bool, got {q_scaled_objective!r}"
            )
        if rnd_coef is not None:
            _check_rnd_coef(rnd_coef)
        rnd_settings(rnd_kwargs)
        if network_reset_interval is not None:
            check_network_reset_args(network_reset_interval, network_reset_variant)
        else:
            check_network_reset_args(1, network_reset_variant)
        check_policy_objective(policy_objective)
        check_critic_mode(critic_mode)
        check_fixed_behavior(mu_tilde, sigma_tilde)

        self.alpha_toggle = False
        self.alpha_tilde = float(alpha_tilde)
        self.alpha_toggle_period = int(alpha_toggle_period)
        self.q_scaled_objective = q_scaled_objective
        self.adaptive_target_entropy = adaptive_target_entropy
        self.alpha_toggle_state: AlphaToggle | None = None
        self.target_entropy_adapter: AdaptiveTargetEntropy | None = None
        self.q_scale: QScale | None = None
        self.rnd_coef: float | None = None
        self.rnd_kwargs = dict(rnd_kwargs) if rnd_kwargs else None
        self.rnd: RND | None = None
        self.network_reset_interval: int | None = None
        self.network_reset_variant = network_reset_variant
        self.network_reset_state: NetworkReset | None = None
        self.network_reset_scope = network_reset_scope
        self.reward_action_penalty = check_tau(reward_action_penalty, "reward_action_penalty")
        self.reward_state_penalty = (
            None if reward_state_penalty is None else float(reward_state_penalty)
        )
        self.observation_range: ObservationRange | None = None
        self.policy_action_penalty = check_tau(policy_action_penalty, "policy_action_penalty")
        self.policy_objective = policy_objective
        self.critic_mode = critic_mode
        self.mu_tilde = None if mu_tilde is None else float(mu_tilde)
        self.sigma_tilde = None if sigma_tilde is None else float(sigma_tilde)
        self._batch_intrinsic_reward: th.Tensor | None = None

        if alpha_toggle:
            self.enable_alpha_toggle(alpha_tilde, alpha_toggle_period)
        self._sync_q_scale()
        self._sync_target_entropy_adapter()
        if rnd_coef is not None:
            self.rnd_coef = float(rnd_coef)  # the networks are built by _setup_model
        if network_reset_interval is not None:
            self.enable_network_resets(network_reset_interval, network_reset_variant)

    def _setup_model(self) -> None:
        super()._setup_model()  # type: ignore[misc]
        if self.reward_state_penalty and not isinstance(self.observation_space, spaces.Box):
            raise TypeError(
                "reward_state_penalty needs a Box observation space, got "
                f"{type(self.observation_space).__name__} (None: only where it is a Box)"
            )
        if self.network_reset_state is not None:
            self._check_resettable()
            self._draw_at_start()
        if self.target_entropy_adapter is not None:
            self._apply_adaptive_target_entropy()
        if self.rnd_coef is not None:
            self.rnd = self._new_rnd(self.rnd_kwargs)

    def _check_resettable(self) -> None:
        """Refuse network resets when they are switched on, not at the first reset."""
        resettable_layers(self.actor, "actor")
        resettable_layers(self.critic, "critic")

    # ------------------------------------------------------------------ the enable_* doors
    def enable_alpha_toggle(self, alpha_tilde: float = 0.02, period: int = 100) -> AlphaToggle:
        """Turn on the α̃-toggle (section 5, algorithm 1); an enabled toggle keeps its state.

        Unless ``q_scaled_objective=False`` was given, the policy objective is Q-scaled too
        (``J^α̃(θ)``, as in the paper).

        :param alpha_tilde: α̃, the fixed temperature while the toggle is on (paper: 0.02).
        :param period: steps per performance period (paper: 100).
        """
        if self.alpha_toggle_state is None:
            self.alpha_toggle_state = AlphaToggle(alpha_tilde, period)
        else:
            self.alpha_toggle_state.configure(alpha_tilde, period)
        self.alpha_toggle = True
        self.alpha_tilde, self.alpha_toggle_period = float(alpha_tilde), int(period)
        self._sync_q_scale()
        self._sync_target_entropy_adapter()
        self._on_intervention_enabled()
        return self.alpha_toggle_state

    def _sync_q_scale(self) -> None:
        q_scaled = self.alpha_toggle if self.q_scaled_objective is None else self.q_scaled_objective
        if q_scaled and self.q_scale is None:
            self.q_scale = QScale()
        elif not q_scaled:
            self.q_scale = None

    def _sync_target_entropy_adapter(self) -> None:
        """Create the adaptive target entropy's state when it is on (``True``, or ``None`` with
        the α̃-toggle); an existing state keeps its coefficient, a new period its length."""
        on = self.adaptive_target_entropy
        if on is None:
            on = self.alpha_toggle
        if not on:
            self.target_entropy_adapter = None
            return
        if self.network_reset_state is not None:
            _check_one_target_entropy_owner(self.network_reset_variant)
        if self.target_entropy_adapter is None:
            self.target_entropy_adapter = AdaptiveTargetEntropy(1, self.alpha_toggle_period)
        else:
            self.target_entropy_adapter.configure(self.alpha_toggle_period)
        if getattr(self, "actor", None) is not None:
            self._apply_adaptive_target_entropy()

    def _apply_adaptive_target_entropy(self) -> None:
        """``model.target_entropy = H̄ = −|A|·c`` (needs a learned temperature)."""
        assert self.target_entropy_adapter is not None
        if self.log_ent_coef is None:
            raise ValueError(
                "adaptive_target_entropy needs a learned temperature (ent_coef='auto'), "
                f"got ent_coef={getattr(self, 'ent_coef', None)!r}"
            )
        action_dim = get_action_dim(self.action_space)
        self.target_entropy = float(self.target_entropy_adapter.target_entropy(action_dim)[0])

    def enable_rnd(self, coef: float = 1.0, rnd_kwargs: dict[str, Any] | None = None) -> RND:
        """Turn on online RND (appendix A.1) with intrinsic reward coefficient ``c_int = coef``.

        An enabled RND keeps its networks and statistics (only ``coef`` changes).

        :param coef: ``c_int`` (paper: 0.3, 1 or 3).
        :param rnd_kwargs: overrides of :data:`~sb3_continuing.interventions.rnd.RND_DEFAULTS`.
        """
        _check_rnd_coef(coef)
        rnd_settings(rnd_kwargs)
        if self.rnd is None:  # built before any setting changes: a refusal leaves the model as is
            kwargs = dict(rnd_kwargs) if rnd_kwargs is not None else self.rnd_kwargs
            self.rnd = self._new_rnd(kwargs)
            self.rnd_kwargs = kwargs
        self.rnd_coef = float(coef)
        self._on_intervention_enabled()
        return self.rnd

    def _new_rnd(self, rnd_kwargs: dict[str, Any] | None) -> RND:
        if not isinstance(self.observation_space, spaces.Box):
            raise TypeError(
                f"RND needs a Box observation space, got {type(self.observation_space).__name__}"
            )
        obs_dim = int(np.prod(self.observation_space.shape))
        return RND(obs_dim, **rnd_settings(rnd_kwargs)).to(self.device)

    def enable_network_resets(self, interval: int, variant: str = "keep_alpha") -> NetworkReset:
        """Re-initialize actor and critics every ``interval`` steps (appendix, network reset).

        The first reset comes ``interval`` steps after the current step; an enabled schedule
        keeps its next reset step unless ``interval`` changes.

        :param interval: steps between resets (paper: 5000, 10000, 20000).
        :param variant: ``"keep_alpha"``, ``"alpha"`` (α ~ U[0.01, 1], not auto-tuned) or
            ``"target_entropy"`` (H̄ ~ U[−|A|, 0.675·|A|], auto-tuned).
        """
        check_network_reset_args(interval, variant)
        if self.target_entropy_adapter is not None:
            _check_one_target_entropy_owner(variant)
        set_up = getattr(self, "actor", None) is not None
        if set_up:
            self._check_resettable()
        if self.network_reset_state is None:
            self.network_reset_state = NetworkReset(
                interval, variant, seed=self.seed, start_step=self.num_timesteps
            )
        else:
            self.network_reset_state.configure(interval, variant, self.num_timesteps)
        self.network_reset_interval, self.network_reset_variant = int(interval), variant
        if set_up:
            self._draw_at_start()
        self._on_intervention_enabled()
        return self.network_reset_state

    # ------------------------------------------------------------------ collecting experience
    def _learning_reward(
        self, rewards: np.ndarray, buffer_actions: np.ndarray, observations: Any = None
    ) -> np.ndarray:
        """The reward the agent learns from: ``r − τ·‖a‖²`` with the reward action penalty,
        and ``− τ₁·‖s − c‖²`` with the authors' state term (``reward_state_penalty``; ``s``
        the observation the action was taken in, ``c`` the midpoint of the observations'
        running range)."""
        tau_s = self._reward_state_tau()
        if not (self.reward_action_penalty or tau_s):
            return rewards
        penalty = action_penalty(buffer_actions, self.reward_action_penalty)
        if tau_s and isinstance(observations, np.ndarray):  # Box spaces (see _setup_model)
            if self.observation_range is None:
                self.observation_range = ObservationRange(int(np.prod(observations.shape[1:])))
            penalty = penalty + self.observation_range.penalty(observations, tau_s)
        return (np.asarray(rewards, dtype=np.float64) + penalty).astype(np.float32)

    def _reward_state_tau(self) -> float:
        """τ₁ of the state term: ``reward_state_penalty``, or τ when it is ``None``."""
        if self.reward_state_penalty is None:
            return self.reward_action_penalty
        return self.reward_state_penalty

    def _observe_learning_reward(self, rewards: np.ndarray) -> None:
        """Feed the α̃-toggle's performance periods, or the adaptive target entropy's (which
        then decides the toggle and moves ``target_entropy``)."""
        adapter = self.target_entropy_adapter
        if adapter is None:
            if self.alpha_toggle_state is not None:
                self.alpha_toggle_state.observe_rewards(rewards)
            return
        for r in np.asarray(rewards, dtype=np.float64).ravel():
            if adapter.observe(np.array([r])):
                self._apply_adaptive_target_entropy()
            if self.alpha_toggle_state is not None:
                self.alpha_toggle_state.follow(bool(adapter.toggle_on[0]))

    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3's exploration, or ``tanh(x)``, ``x ~ N(μ̃, σ̃)``, for the fixed-behaviour
        diagnostic (every step, warm-up included)."""
        if self.mu_tilde is None or self.sigma_tilde is None:
            return super()._sample_action(learning_starts, action_noise, n_envs)  # type: ignore[misc]
        action_dim = get_action_dim(self.action_space)
        buffer_action = fixed_behavior_actions(self.mu_tilde, self.sigma_tilde, n_envs, action_dim)
        buffer_action = buffer_action.reshape((n_envs, *(self.action_space.shape or ())))
        return self.policy.unscale_action(buffer_action), buffer_action

    def _on_step(self) -> None:
        super()._on_step()  # type: ignore[misc]
        self._maybe_reset_networks()

    def _maybe_reset_networks(self) -> None:
        schedule = self.network_reset_state
        if schedule is None or not schedule.due(self.num_timesteps):
            return
        reset_networks(self, schedule, scope=self.network_reset_scope)
        schedule.advance(self.num_timesteps)

    def _draw_at_start(self) -> None:
        """With ``network_reset_scope="agent"`` the variants' α or H̄ are drawn at step 0 as
        well (the authors build the agent, draw included, before the first step); once."""
        schedule = self.network_reset_state
        if schedule is None or self.network_reset_scope != "agent" or schedule.drawn_at_start:
            return
        draw_variant_(self, schedule)
        schedule.drawn_at_start = True

    def _intervention_window_metrics(self) -> dict[str, float]:
        """``continuing/*`` values of the logging window that ends now."""
        metrics: dict[str, float] = {}
        if self.alpha_toggle_state is not None:
            metrics["continuing/toggle_on"] = self.alpha_toggle_state.pop_window_fraction()
        if self.network_reset_state is not None:
            metrics["continuing/network_resets"] = float(self.network_reset_state.resets_done)
        if self.target_entropy_adapter is not None:
            metrics["train/target_entropy"] = float(self.target_entropy)
        return metrics

    # ------------------------------------------------------------------ training
    def _interventions_before_batch(self, replay_data: ReplayBufferSamples) -> ReplayBufferSamples:
        """Per gradient step, before any loss: a fresh critic (non-stationary diagnostic), RND's
        intrinsic reward of the batch and one predictor step."""
        if self.critic_mode == "reinitialized":
            reinitialize_critic_(self)
        self._batch_intrinsic_reward = None
        if self.rnd is not None and not self.rnd.warm_up(replay_data.observations):
            r_int = self.rnd.intrinsic_reward(replay_data.observations)  # normalized r_int(sᵢ)
            self._batch_intrinsic_reward = r_int
            self._log_train("train/intrinsic_reward", r_int.mean())
            self._log_train("train/rnd_loss", self.rnd.train_step(replay_data.next_observations))
        return replay_data

    def _with_intrinsic_reward(self, rewards: th.Tensor) -> th.Tensor:
        """``r + c_int·r_int`` (critic target only, appendix A.1 ``J^rnd(φᵢ)``)."""
        if self._batch_intrinsic_reward is None or self.rnd_coef is None:
            return rewards
        return rewards + self.rnd_coef * self._batch_intrinsic_reward.to(rewards.dtype)

    def _critic_update_enabled(self) -> bool:
        """The critic is trained unless a diagnostic freezes or re-draws it."""
        return self.critic_mode == "learned"

    def _temperature_updates_enabled(self) -> bool:
        """α is tuned unless the α̃-toggle is on (``λ̂_α = 0``) or network reset-α fixes it."""
        if self.alpha_toggle_state is not None and self.alpha_toggle_state.on:
            return False
        return not (self.network_reset_state is not None and self.network_reset_variant == "alpha")

    def _policy_temperature(self, ent_coef: th.Tensor) -> th.Tensor | float:
        """α̂: α̃ while the α̃-toggle is on, else α
        (:func:`~sb3_continuing.common.step_order.policy_temperature`)."""
        state = self.alpha_toggle_state
        if state is None:
            return ent_coef
        return policy_temperature(ent_coef, bool(state.on), state.alpha_tilde)

    def _policy_loss(
        self, min_q: th.Tensor, log_prob: th.Tensor, actions: th.Tensor, ent_coef: th.Tensor
    ) -> th.Tensor:
        """The policy loss with every switch that acts on it (see
        :mod:`sb3_continuing.interventions.policy_objective`)."""
        self._log_train(Q_STD, min_q.detach().std())
        self._log_train(NEG_LOG_PI, -log_prob.detach().mean())
        eta_q = 1.0
        if self.q_scale is not None:
            eta_q = self.q_scale.update(min_q)  # η_Q ← 0.99·η_Q + 0.01·max(P95 − P5, 1)
            self._log_train(ETA_Q, eta_q)
        return policy_loss(
            min_q,
            log_prob,
            actions,
            self._policy_temperature(ent_coef),
            objective=self.policy_objective,
            eta_q=eta_q,
            action_dim=get_action_dim(self.action_space),
            q_scaled=self.q_scale is not None,
            target_entropy=float(self.target_entropy),
            action_penalty=self.policy_action_penalty,
        )

    # ------------------------------------------------------------------ save / load
    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "rnd", "_batch_intrinsic_reward"]  # type: ignore[misc]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()  # type: ignore[misc]
        if self.rnd is not None:
            state_dicts = [*state_dicts, "rnd", "rnd.optimizer"]
        return state_dicts, variables


def _check_rnd_coef(coef: Any) -> None:
    if isinstance(coef, bool) or not isinstance(coef, (int, float)) or not coef > 0:
        raise ValueError(f"rnd_coef (c_int) must be a positive float or None, got {coef!r}")


def _check_one_target_entropy_owner(network_reset_variant: str) -> None:
    if network_reset_variant == "target_entropy":
        raise ValueError(
            "adaptive_target_entropy and network_reset_variant='target_entropy' both set the "
            "target entropy; use one of them"
        )
