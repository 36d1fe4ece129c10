# Episodic SAC (plain stable_baselines3.SAC), the paper's baseline, in rl-baselines3-zoo's format.
# Same layout as continuing_sac.yml. SB3's SAC has one learning rate for actor, critic and
# temperature, so the paper's separate critic / temperature step sizes cannot be set here;
# `log_interval_steps` goes to sb3_continuing.common.step_metrics.ContinuingMetricsCallback so the
# baseline logs the same continuing/* curves on the same step schedule.

presets:
  paper: &paper
    policy: MlpPolicy
    policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU)"
    buffer_size: 1000000
    batch_size: 256
    gamma: 0.99
    learning_rate: 3.0e-4
    tau: 0.005
    ent_coef: auto
    target_entropy: auto
    learning_starts: 100
    train_freq: 1
    gradient_steps: 1
    log_interval_steps: 1000
  paper_alpha_toggle:
    <<: *paper
  # The authors' code, as far as SB3's SAC takes it (one learning rate; their delayed actor,
  # log-std squashing and temperature loss are switches of ContinuingSAC only).
  authors_code:
    <<: *paper
    learning_rate: 1.0e-3
    learning_starts: 5000

default: &default
  preset: paper
  n_timesteps: !!float 1e6
  policy: MlpPolicy

ContinuingHopper-reset: &hopper
  <<: *default
ContinuingHopper-noreset: *hopper
ContinuingWalker2d-reset: &walker
  <<: *default
ContinuingWalker2d-noreset: *walker
