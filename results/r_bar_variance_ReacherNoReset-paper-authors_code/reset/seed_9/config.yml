algo: continuing_sac
env: ContinuingReacher-reset
n_timesteps: 1000000
seed: 9
policy: MlpPolicy
preset: authors_code
source: /work/main/zoo_configs/continuing_sac.yml
hyperparams:
  policy_kwargs:
    net_arch:
    - 256
    - 256
    activation_fn: nn.ReLU
    squash_log_std: true
    layer_norm_affine: false
    ortho_init: true
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.99
  learning_rate: 0.0003
  critic_learning_rate: 0.001
  ent_coef_learning_rate: 0.001
  tau: 0.005
  r_bar_step_size: 0.0003
  r_bar_estimator: ema
  ent_coef: auto
  target_entropy: auto
  learning_starts: 5000
  train_freq: 1
  gradient_steps: 1
  log_interval_steps: 1000
  policy_delay: 2
  temperature_loss: alpha
  adaptive_target_entropy: null
  network_reset_scope: agent
  reward_state_penalty: null
  rnd_kwargs:
    reward_normalization: std
    obs_warmup_steps: 50
env_kwargs: {}
env_wrapper: []
callback: []
normalize: null
frame_stack: null
extra:
  experiment: r_bar_variance_ReacherNoReset
  figure: fig:r_bar_variance_ReacherNoReset-v5
  setting: reset
  label: with resets
  switches: {}
  budget: paper
