# Continuing SAC (sb3_continuing.ContinuingSAC) hyper-parameters, in rl-baselines3-zoo's format:
# one entry per task name plus `default:` (used for every task without its own entry).
# An entry is laid over its preset: presets[preset] <- default <- task entry <- -params.
# Every key that is not one of rl-zoo's (n_timesteps, policy, policy_kwargs, env_wrapper,
# callback, normalize, frame_stack, n_envs: 1 only) or ours (env_kwargs, preset) must be a
# keyword of ContinuingSAC.__init__. A policy that does not fit the task's observation space
# (MlpPolicy for a Dict space) is replaced by the one that does (MultiInputPolicy).
# Read with yaml.safe_load; policy_kwargs strings are parsed as literals, never evaluated.

presets:
  # The paper's table (appendix, "Continuing SAC Hyper-Parameters").
  paper: &paper
    policy: MlpPolicy
    policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU)"
    buffer_size: 1000000
    batch_size: 256
    gamma: 0.99
    learning_rate: 3.0e-4            # actor step size λ_θ
    critic_learning_rate: 1.0e-4     # critic step size λ_φ
    ent_coef_learning_rate: 1.0e-4   # temperature step size λ_α
    tau: 0.005                       # target Q step size
    r_bar_step_size: 3.0e-4          # α_R̄
    r_bar_estimator: ema
    ent_coef: auto
    target_entropy: auto             # −|A|
    learning_starts: 100             # not in the paper's table: SB3's default
    train_freq: 1
    gradient_steps: 1
    log_interval_steps: 1000
  # The α̃-toggle section of the paper uses temperature step size 1e-3 (λ_α = 0.001): the value of
  # PAPER_SETTINGS["alpha_toggle"] (sb3_continuing/interventions/hooks.py), which a test checks.
  paper_alpha_toggle:
    <<: *paper
    ent_coef_learning_rate: 1.0e-3
  # The authors' public code (homayoonfarrahi/embodiment-resets-study, robot/sim/
  # sac_continuous_action_original.py and _rnd.py), which made the paper's figures: every
  # setting where it departs from the paper's text (docs/interventions.md, "The authors' code").
  authors_code:
    <<: *paper
    policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU, squash_log_std=True, layer_norm_affine=False, ortho_init=True)"
    critic_learning_rate: 1.0e-3     # q_lr
    ent_coef_learning_rate: 1.0e-3   # q_lr again
    learning_starts: 5000            # uniformly random actions first
    policy_delay: 2                  # policy_frequency: 2 actor updates every 2nd step
    temperature_loss: alpha          # −α·(log π + H̄)
    adaptive_target_entropy: null    # --adapt_te, wherever the α̃-toggle is on
    network_reset_scope: agent       # a reset re-creates the agent: R̄ = 0, α = 1, draws at step 0
    reward_state_penalty: null       # ob_ac_norm: the state term, weighted as the action term
    rnd_kwargs: {reward_normalization: std, obs_warmup_steps: 50}

default: &default
  preset: paper
  n_timesteps: !!float 1e6
  policy: MlpPolicy

# Tasks of the paper. Each has the same hyper-parameters; the entries record each task's
# budget and show rl-zoo's anchor style for -reset / -noreset pairs.
ContinuingReacher-reset: &reacher
  <<: *default
  n_timesteps: !!float 1e6
ContinuingReacher-noreset: *reacher
CorridorAnt-reset: &corridor_ant
  <<: *default
  n_timesteps: !!float 1e6
CorridorAnt-noreset: *corridor_ant
ContinuingHopper-reset: &hopper
  <<: *default
  n_timesteps: !!float 1e6
ContinuingHopper-noreset: *hopper
ContinuingWalker2d-reset: &walker
  <<: *default
  n_timesteps: !!float 1e6
ContinuingWalker2d-noreset: *walker
