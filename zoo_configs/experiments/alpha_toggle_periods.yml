# fig:no_reset_adapt_te_high_alpha (appendix): the α̃-toggle with different period lengths.
# The paper does not list the periods; 50, 100 (the default) and 200 steps here.
figure: fig:no_reset_adapt_te_high_alpha
description: Performance is comparable between different periods.
conf: continuing_sac.yml
preset: paper_alpha_toggle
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
  short: {n_timesteps: 100000, seeds: 3}
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - name: reacher_toggle
    label: "Reacher, α̃-toggle"
    env: ContinuingReacher-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
    grid: {alpha_toggle_period: [50, 100, 200]}
  - name: ant_toggle
    label: "corridor Ant, α̃-toggle"
    env: CorridorAnt-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
    grid: {alpha_toggle_period: [50, 100, 200]}
