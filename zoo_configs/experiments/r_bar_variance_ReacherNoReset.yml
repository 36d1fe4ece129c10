# fig:r_bar_variance_ReacherNoReset-v5 (section 4): continuing SAC on continuing Reacher with and
# without time-based resets. (a) average reward against time step; (b) state variance over the
# first 200,000 steps (metric continuing/state_variance of the same runs).
figure: fig:r_bar_variance_ReacherNoReset-v5
description: Not using time-based resets makes learning fail or slow down and lowers the variance of visited states.
conf: continuing_sac.yml
preset: paper
seeds: 10
n_timesteps: 1000000
budget:
  smoke:
    n_timesteps: 400
    seeds: 1
    hyperparams: &smoke
      learning_starts: 50
      batch_size: 32
      buffer_size: 1000
      log_interval_steps: 100
      policy_kwargs: {net_arch: [32, 32]}
  short: {n_timesteps: 100000, seeds: 5}
  medium: {n_timesteps: 200000, seeds: 5}  # the reproduction issue's budget for this claim
  paper: {}
plot:
  kind: curves
  metrics: [continuing/avg_reward, continuing/state_variance]
settings:
  - {name: reset, label: "with resets", env: ContinuingReacher-reset}
  - {name: noreset, label: "without resets", env: ContinuingReacher-noreset}
