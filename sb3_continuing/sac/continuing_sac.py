"""Continuing Soft Actor-Critic: SAC without episode terminations.

Paper: *Learning Without Time-Based Embodiment Resets in Soft Actor-Critic*, Farrahi & Mahmood,
CoLLAs 2025 (section 3). :class:`ContinuingSAC` is SB3's :class:`~stable_baselines3.SAC` with
three changes:

1. **Reset transitions.** A state-based reset (the task reports ``terminated``) is stored as the
   ordinary transition ``(s, a, r, s_after_reset, done=0)``; a time-based reset (``truncated``)
   stores ``(s, a, r, s_T, done=0)`` with ``s_T`` the state before the reset. ``done`` is always 0.
2. **Average reward.** ``R̄ ← (1 − α_R̄)·R̄ + α_R̄·r`` after every environment step (``r_bar``).
3. **Differential TD error.** Critic target
   ``y = r − R̄ + γ·(min_j Q̄_j(s′, a′) − α·log π(a′|s′))``, ``a′ ~ π(·|s′)``.

Logging happens on a step schedule (``log_interval_steps``), not at episode ends, so a run
without resets shows curves in stdout, ``progress.csv`` and TensorBoard.

``train()`` is SAC's update split into small hooks (:meth:`ContinuingSAC._process_batch`,
:meth:`~ContinuingSAC._entropy_coef_step`, :meth:`~ContinuingSAC._critic_target`,
:meth:`~ContinuingSAC._critic_loss`, :meth:`~ContinuingSAC._actor_loss`,
:meth:`~ContinuingSAC._after_critic_step`, :meth:`~ContinuingSAC._update_targets`) that the
interventions extend (:mod:`sb3_continuing.sac.update`); ``hyperparameters.json`` is written by
:mod:`sb3_continuing.sac.hyperparameters`.
"""

from __future__ import annotations

import os
import warnings
from collections import defaultdict
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.logger import make_output_format
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import (
    GymEnv,
    MaybeCallback,
    Schedule,
)
from stable_baselines3.common.utils import FloatSchedule, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.sac.policies import SACPolicy

from sb3_continuing.common.buffers import CompactReplayBuffer
from sb3_continuing.common.callbacks import release_callbacks
from sb3_continuing.common.logs import open_logger
from sb3_continuing.common.monitor import ContinuingMonitor
from sb3_continuing.common.step_metrics import StepMetrics, reset_kinds
from sb3_continuing.common.suggest import check_keywords
from sb3_continuing.interventions.hooks import InterventionsMixin
from sb3_continuing.sac.average_reward import AverageReward
from sb3_continuing.sac.her import buffer_dones
from sb3_continuing.sac.hyperparameters import hyperparameters, record_hyperparameters
from sb3_continuing.sac.n_step import buffer_n_steps, check_n_step_settings
from sb3_continuing.sac.policies import (
    ContinuingCnnPolicy,
    ContinuingMultiInputPolicy,
    ContinuingSACPolicy,
)
from sb3_continuing.sac.update import ContinuingSACUpdate

SelfContinuingSAC = TypeVar("SelfContinuingSAC", bound="ContinuingSAC")

#: The temperature's loss: SB3's ``−log α·(log π + H̄)`` or the authors' ``−α·(log π + H̄)``.
TEMPERATURE_LOSSES: tuple[str, ...] = ("log_alpha", "alpha")


class ContinuingSAC(ContinuingSACUpdate, InterventionsMixin, SAC):
    """Soft Actor-Critic for continuing tasks (no terminations, optionally no time-based resets).

    Paper: Farrahi & Mahmood, *Learning Without Time-Based Embodiment Resets in Soft
    Actor-Critic*, CoLLAs 2025, section 3 and algorithm 1. Every argument of SB3's
    :class:`~stable_baselines3.SAC` keeps its meaning; the new ones are below.

    >>> from sb3_continuing import ContinuingSAC, make_env
    >>> env = make_env("ContinuingReacher-noreset")
    >>> model = ContinuingSAC("MlpPolicy", env, learning_starts=50)
    >>> _ = model.learn(100)
    >>> isinstance(model.r_bar, float)
    True

    :param r_bar_step_size: α_R̄, the step size of the average-reward estimate R̄ (paper: 3e-4).
    :param r_bar_estimator: ``"ema"`` (the paper: R̄ follows the rewards) or ``"td"``
        (value-based centering: R̄ moves by the mean differential TD error of each batch).
    :param log_interval_steps: steps between two dumps of the logs (``continuing/*``,
        ``train/*``, ``time/*``); also the window of the averaged metrics.
    :param critic_learning_rate: learning rate of the critics (``None``: ``learning_rate``;
        paper: 1e-4).
    :param ent_coef_learning_rate: learning rate of the temperature α (``None``:
        ``learning_rate``; paper: 1e-4, α̃-toggle section: 1e-3).
    :param fast_update: the same update with less waste (:mod:`sb3_continuing.sac.fast_update`):
        fused Adam, the actor loss's gradient through the minimizing critic to the actions
        only (none into the critics' weights), one-call Polyak update, the actor's sample and
        the critics' forward passes as plain function calls. ``False``: SB3's way, for
        comparison.

    The default replay buffer for Box observations is
    :class:`~sb3_continuing.common.buffers.CompactReplayBuffer` (each observation stored once, as
    float32); pass ``replay_buffer_class=ReplayBuffer`` for SB3's. ``n_steps`` (SB3's keyword)
    gives the differential n-step target (:mod:`sb3_continuing.sac.n_step`); with
    ``replay_buffer_class=HerReplayBuffer`` the task's resets are the buffer's episode ends
    (:mod:`sb3_continuing.sac.her`).

    Interventions and diagnostics (sections 4–5, appendix; all off by default, see
    ``docs/interventions.md``; layer norm and pnorm are ``policy_kwargs``: ``net_norm``,
    ``norm_actor``):

    :param alpha_toggle: the α̃-toggle (algorithm 1): α̃ in the policy objective and paused
        temperature updates while the newest period's mean reward is ≤ the previous one's.
    :param alpha_tilde: α̃ (paper: 0.02).
    :param alpha_toggle_period: steps per performance period of the toggle (paper: 100).
    :param adaptive_target_entropy: the authors' ``--adapt_te``: every period ``c`` moves up
        (the period's mean reward beat the previous one's) or down by 0.0165 in [−0.65, 1],
        the same comparison decides the toggle, and ``target_entropy = −|A|·c``
        (:mod:`sb3_continuing.interventions.adaptive_target_entropy`); ``None``: on exactly when
        ``alpha_toggle`` is (the ``authors_code`` preset). Default off (the paper's text).
    :param q_scaled_objective: policy objective ``E[Q/η_Q − α̂·log π/|A|]``; ``None``: on
        exactly when ``alpha_toggle`` is.
    :param rnd_coef: ``c_int`` of online RND (appendix A.1; paper: 0.3, 1, 3); ``None``: off.
    :param rnd_kwargs: overrides of RND's networks and optimizer
    (``sb3_continuing.interventions.rnd``).
    :param network_reset_interval: re-initialize actor and critics every this many steps
        (paper: 5000, 10000, 20000); ``None``: off.
    :param network_reset_variant: ``"keep_alpha"``, ``"alpha"`` (α ~ U[0.01, 1], not tuned)
        or ``"target_entropy"`` (H̄ ~ U[−|A|, 0.675·|A|]).
    :param network_reset_scope: ``"networks"`` (the paper's text) or ``"agent"`` (the authors'
        code: a reset also sets R̄ to 0 and, unless α is drawn, α to 1 with a fresh temperature
        optimizer; the variants draw α or H̄ at step 0 too).
    :param reward_action_penalty: τ of the reward penalty ``−τ·‖a‖²`` (paper: 1e-5 … 1).
    :param reward_state_penalty: τ₁ of the authors' state term ``−τ₁·‖s − c‖²`` of the reward
        penalty, ``c`` the midpoint of the observations' running range (their ``ob_ac_norm``);
        ``None``: τ₁ = τ, the same weight as the action term (Box observations only; other
        spaces get no state term). Default 0 (the paper's text). Needs a Box observation space.
    :param policy_delay: TD3's delayed policy update: the actor (and the temperature) are
        updated on every ``policy_delay``-th gradient step only, and then ``policy_delay``
        times in a row on its batch, so actor and critic make as many steps (the authors'
        ``policy_frequency`` 2). Default 1 (SAC).
    :param temperature_loss: ``"log_alpha"`` (SB3: ``J(α) = −log α·(log π + H̄)``) or
        ``"alpha"`` (the authors' code: ``−α·(log π + H̄)``, a gradient α times as large).
    :param policy_action_penalty: λ of the policy-loss penalty ``λ·‖a‖₂`` (paper: 1e-6 … 0.1).
    :param policy_objective: ``"sac"``, ``"no_entropy"`` or ``"entropy_only"`` (section 4).
    :param critic_mode: ``"learned"``, ``"fixed"`` (never trained) or ``"reinitialized"``
        (re-drawn every gradient step), section 4.
    :param mu_tilde: with ``sigma_tilde``: collect with ``a = tanh(x)``, ``x ~ N(μ̃, σ̃)``.
    :param sigma_tilde: σ̃ of the fixed behaviour.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        **SAC.policy_aliases,
        "MlpPolicy": ContinuingSACPolicy,
        "CnnPolicy": ContinuingCnnPolicy,
        "MultiInputPolicy": ContinuingMultiInputPolicy,
    }

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        check_keywords(cls.__init__, kwargs, cls.__name__)  # a misspelled keyword: "did you mean"
        return super().__new__(cls)

    def __init__(
        self,
        policy: str | type[SACPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: str | float = "auto",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        r_bar_step_size: float = 3e-4,
        r_bar_estimator: str = "ema",
        log_interval_steps: int = 1000,
        critic_learning_rate: float | Schedule | None = None,
        ent_coef_learning_rate: float | Schedule | None = None,
        fast_update: bool = True,
        alpha_toggle: bool = False,
        alpha_tilde: float = 0.02,
        alpha_toggle_period: int = 100,
        adaptive_target_entropy: bool | None = False,
        q_scaled_objective: bool | None = None,
        rnd_coef: float | None = None,
        rnd_kwargs: dict[str, Any] | None = None,
        network_reset_interval: int | None = None,
        network_reset_variant: str = "keep_alpha",
        network_reset_scope: str = "networks",
        reward_action_penalty: float = 0.0,
        reward_state_penalty: float | None = 0.0,
        policy_action_penalty: float = 0.0,
        policy_objective: str = "sac",
        critic_mode: str = "learned",
        mu_tilde: float | None = None,
        sigma_tilde: float | None = None,
        policy_delay: int = 1,
        temperature_loss: str = "log_alpha",
        _init_setup_model: bool = True,
    ) -> None:
        if not isinstance(log_interval_steps, int) or log_interval_steps <= 0:
            raise ValueError(
                f"log_interval_steps must be a positive int, got {log_interval_steps!r}"
            )
        for name, lr in (
            ("learning_rate", learning_rate),
            ("critic_learning_rate", critic_learning_rate),
            ("ent_coef_learning_rate", ent_coef_learning_rate),
        ):
            if isinstance(lr, (int, float)) and lr <= 0:
                raise ValueError(f"{name} must be positive, got {lr}")
        self._average_reward = AverageReward(r_bar_step_size, r_bar_estimator)
        self.r_bar_step_size = float(r_bar_step_size)
        self.r_bar_estimator = r_bar_estimator
        self.log_interval_steps = log_interval_steps
        self.critic_learning_rate = critic_learning_rate
        self.ent_coef_learning_rate = ent_coef_learning_rate
        if not isinstance(fast_update, bool):
            raise TypeError(f"fast_update must be a bool, got {fast_update!r}")
        if not isinstance(policy_delay, int) or isinstance(policy_delay, bool) or policy_delay < 1:
            raise ValueError(f"policy_delay must be an int >= 1, got {policy_delay!r}")
        if temperature_loss not in TEMPERATURE_LOSSES:
            raise ValueError(
                f"temperature_loss must be one of {', '.join(TEMPERATURE_LOSSES)}, "
                f"got {temperature_loss!r}"
            )
        self.policy_delay = policy_delay
        self.temperature_loss = temperature_loss
        self.fast_update = fast_update
        self.step_metrics = StepMetrics()
        self._last_log_step = 0
        self._step_dump = False
        self._hyperparameters_folder: str | None = None  # the run folder while `learn` runs
        self._train_stats: dict[str, list[float]] = defaultdict(list)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            use_sde_at_warmup=use_sde_at_warmup,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        # (no env yet when SB3's `load` builds the model: the saved spaces come later)
        if env is not None and not isinstance(self.action_space, spaces.Box):
            raise TypeError(
                f"ContinuingSAC needs a Box action space, got {type(self.action_space).__name__}"
            )
        self._configure_interventions(
            alpha_toggle=alpha_toggle,
            alpha_tilde=alpha_tilde,
            alpha_toggle_period=alpha_toggle_period,
            adaptive_target_entropy=adaptive_target_entropy,
            q_scaled_objective=q_scaled_objective,
            rnd_coef=rnd_coef,
            rnd_kwargs=rnd_kwargs,
            network_reset_interval=network_reset_interval,
            network_reset_variant=network_reset_variant,
            network_reset_scope=network_reset_scope,
            reward_action_penalty=reward_action_penalty,
            reward_state_penalty=reward_state_penalty,
            policy_action_penalty=policy_action_penalty,
            policy_objective=policy_objective,
            critic_mode=critic_mode,
            mu_tilde=mu_tilde,
            sigma_tilde=sigma_tilde,
        )
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ set-up and state
    @property
    def r_bar(self) -> float:
        """The current average-reward estimate R̄."""
        return self._average_reward.value

    @r_bar.setter
    def r_bar(self, value: float) -> None:
        self._average_reward.value = float(value)

    @property
    def online_average_reward(self) -> float:
        """Mean learning reward over every step of this run so far (its online performance)."""
        return self.step_metrics.online_average_reward

    @property
    def online_average_task_reward(self) -> float:
        """Mean task reward over every step of this run so far, before the agent's own reward
        penalties (the same as :attr:`online_average_reward` without them)."""
        return self.step_metrics.online_average_task_reward

    @property
    def last_window(self) -> dict[str, float]:
        """The values of the last logged window (``continuing/*`` keys and ``"step"``)."""
        return self.step_metrics.last_window

    @staticmethod
    def _wrap_env(env: GymEnv, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        """SB3's wrapping, with a :class:`~sb3_continuing.common.monitor.ContinuingMonitor`
        (constant memory between resets) where SB3 would add its ``Monitor``."""
        if not isinstance(env, VecEnv) and monitor_wrapper and not is_wrapped(env, Monitor):
            env = ContinuingMonitor(env)
        return SAC._wrap_env(env, verbose, monitor_wrapper)

    def _setup_model(self) -> None:
        if (
            self.replay_buffer_class is None
            and isinstance(self.observation_space, spaces.Box)
            and not self.optimize_memory_usage
        ):
            self.replay_buffer_class = CompactReplayBuffer  # Dict spaces: SB3's DictReplayBuffer
            if self.n_steps > 1:  # what SB3 gives its NStepReplayBuffer
                self.replay_buffer_kwargs.update({"n_steps": self.n_steps, "gamma": self.gamma})
        with warnings.catch_warnings():
            if self.replay_buffer_kwargs.get("n_steps") == self.n_steps:
                # SB3 warns that a custom buffer class ignores n_steps: this one takes it
                warnings.filterwarnings("ignore", r"`n_steps=\d+` is ignored", UserWarning)
            super()._setup_model()
        buffer_gamma = getattr(self.replay_buffer, "gamma", self.gamma)
        check_n_step_settings(buffer_n_steps(self.replay_buffer), buffer_gamma, self.rnd_coef)
        self.critic_lr_schedule = FloatSchedule(
            self.learning_rate if self.critic_learning_rate is None else self.critic_learning_rate
        )
        self.ent_coef_lr_schedule = FloatSchedule(
            self.learning_rate
            if self.ent_coef_learning_rate is None
            else self.ent_coef_learning_rate
        )
        update_learning_rate(self.critic.optimizer, self.critic_lr_schedule(1))
        if self.ent_coef_optimizer is not None:
            update_learning_rate(self.ent_coef_optimizer, self.ent_coef_lr_schedule(1))
        if self.step_metrics.n_envs != self.n_envs:
            self.step_metrics = StepMetrics(self.n_envs)

    def _update_learning_rate(
        self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer
    ) -> None:
        """Actor, critics and temperature each follow their own schedule."""
        progress = self._current_progress_remaining
        self.logger.record("train/learning_rate", self.lr_schedule(progress))
        update_learning_rate(self.actor.optimizer, self.lr_schedule(progress))
        update_learning_rate(self.critic.optimizer, self.critic_lr_schedule(progress))
        if self.ent_coef_optimizer is not None:
            update_learning_rate(self.ent_coef_optimizer, self.ent_coef_lr_schedule(progress))

    # ------------------------------------------------------------------ collecting experience
    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store ``(s, a, r, s′, done=0)``; update R̄ and the step metrics. A HER buffer gets
        the resets as its episode ends instead (:mod:`sb3_continuing.sac.her`).

        ``new_obs`` is already the first observation after a reset (the VecEnv resets by
        itself). After a state-based reset it is the next state; after a time-based reset the
        next state is the pre-reset ``terminal_observation``.
        """
        vec_normalize = self._vec_normalize_env
        if vec_normalize is not None:
            new_obs_ = vec_normalize.get_original_obs()
            reward_ = vec_normalize.get_original_reward()
        else:
            self._last_original_obs, new_obs_, reward_ = self._last_obs, new_obs, reward
        task_reward = reward_
        # − τ·‖a‖² (and − τ₁·‖s − c‖²): the reward penalties
        reward_ = self._learning_reward(reward_, buffer_action, self._last_original_obs)

        _, truncated = reset_kinds(dones, infos)
        next_obs = _copy_obs(new_obs_)
        for i in np.flatnonzero(truncated):
            terminal = infos[i].get("terminal_observation")
            if terminal is None:
                continue
            if vec_normalize is not None:
                terminal = vec_normalize.unnormalize_obs(terminal)
            if isinstance(next_obs, dict):
                for key in next_obs:
                    next_obs[key][i] = terminal[key]
            else:
                next_obs[i] = terminal

        replay_buffer.add(
            self._last_original_obs,  # type: ignore[arg-type]
            next_obs,  # type: ignore[arg-type]
            buffer_action,
            reward_,
            buffer_dones(replay_buffer, dones),  # 0: no terminal states (HER: the resets)
            infos,
        )
        # R̄ ← (1 − α_R̄)·R̄ + α_R̄·r, with r on the critic's scale: the replay buffer hands the
        # critic VecNormalize's normalized rewards (norm_reward=True), so R̄ follows those
        critic_reward = reward_
        if vec_normalize is not None:
            critic_reward = vec_normalize.normalize_reward(reward_)
        self._average_reward.observe_rewards(critic_reward)
        self._observe_learning_reward(reward_)  # the α̃-toggle's performance periods
        self.step_metrics.observe(reward_, new_obs_, dones, infos, task_rewards=task_reward)

        self._last_obs = new_obs
        if vec_normalize is not None:
            self._last_original_obs = new_obs_

    def _on_step(self) -> None:
        super()._on_step()
        if self.num_timesteps - self._last_log_step >= self.log_interval_steps:
            self._log_window()

    def _log_window(self) -> None:
        self.step_metrics.record(
            self.logger,
            self.num_timesteps,
            extra={"continuing/r_bar": self.r_bar, **self._intervention_window_metrics()},
        )
        self._last_log_step = self.num_timesteps
        self._step_dump = True
        try:
            self.dump_logs()
        finally:
            self._step_dump = False

    def dump_logs(self) -> None:
        """Write the logs; SB3's episode-end schedule is replaced by the step schedule."""
        if self._step_dump:
            super().dump_logs()

    # ------------------------------------------------------------------ learning
    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        custom_logger = self._custom_logger
        previous = None if custom_logger else getattr(self, "_logger", None)
        total_timesteps, callback = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        if previous is not None and previous is not self._logger:
            # SB3 makes a logger per learn and leaves the last one open: in a run driven in
            # chunks of learn, a TensorBoard writer thread and its files per chunk
            previous.close()
        if reset_num_timesteps:
            self._last_log_step = 0
        folder = self.logger.get_dir()
        if not custom_logger and self.tensorboard_log is not None and folder is not None:
            # SB3 writes TensorBoard only: add the CSV results file beside it. A continued
            # `learn` (reset_num_timesteps=False) goes on in the same folder: append to it.
            csv_path = os.path.join(folder, "progress.csv")
            if not reset_num_timesteps and os.path.isfile(csv_path):
                self.logger.output_formats += open_logger(
                    folder, ["csv"], resume_step=self.num_timesteps
                ).output_formats
            else:
                self.logger.output_formats.append(make_output_format("csv", folder))
            self._record_hyperparameters(folder)
        return total_timesteps, callback

    def learn(
        self: SelfContinuingSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "ContinuingSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfContinuingSAC:
        """Train for ``total_timesteps`` steps; ``log_interval`` is ignored (logging follows
        ``log_interval_steps``). Whatever ends it, a raise included, every callback in ``callback``
        with a ``release()`` method is released
        (:func:`~sb3_continuing.common.callbacks.release_callbacks`: a
        :class:`~sb3_continuing.runs.checkpoint.CheckpointCallback` gives back its signal handlers
        and folder lock). Unlike SB3, the logger of the previous ``learn`` is
        closed when this one opens its own (one TensorBoard writer open, however many chunks)."""
        try:
            return super().learn(
                total_timesteps=total_timesteps,
                callback=callback,
                log_interval=log_interval,
                tb_log_name=tb_log_name,
                reset_num_timesteps=reset_num_timesteps,
                progress_bar=progress_bar,
            )
        finally:
            self._hyperparameters_folder = None
            release_callbacks(callback)

    def hyperparameters(self) -> dict[str, Any]:
        """Every constructor setting of this run as JSON-friendly values."""
        return hyperparameters(self)

    def _record_hyperparameters(self, folder: str) -> None:
        """Write ``hyperparameters.json`` into the run folder and queue TensorBoard's HPARAMS;
        again whenever an intervention is switched on during ``learn`` (e.g. by a callback at
        training start), so that the record shows it."""
        self._hyperparameters_folder = folder
        record_hyperparameters(self, folder)

    def _excluded_save_params(self) -> list[str]:
        # a loaded model is not inside its `learn` any more
        return [*super()._excluded_save_params(), "_hyperparameters_folder"]

    def _on_intervention_enabled(self) -> None:
        if self._hyperparameters_folder is not None:
            self._record_hyperparameters(self._hyperparameters_folder)


def _copy_obs(obs: np.ndarray | dict[str, np.ndarray]) -> np.ndarray | dict[str, np.ndarray]:
    if isinstance(obs, dict):
        return {k: np.array(v, copy=True) for k, v in obs.items()}
    return np.array(obs, copy=True)
