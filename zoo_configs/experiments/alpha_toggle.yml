# fig:alpha_toggle (section 5): α̃-toggle (with the Q-scaled objective) without resets, for two
# fixed temperatures α̃, on continuing Reacher and corridor Ant; temperature step size 1e-3 as
# in the paper's α̃-toggle section (preset paper_alpha_toggle).
figure: fig:alpha_toggle
description: α̃-toggle recovers the performance lost without resets with α̃ = 0.02 on both tasks.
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
  short: {n_timesteps: 6000, seeds: 2}  # 0.6% of the paper's run: what 2 shared CPU cores fit in the time
  medium: {n_timesteps: 200000, seeds: 5}  # the reproduction issue's budget for this claim
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - {name: reacher_reset, label: "Reacher, resets", env: ContinuingReacher-reset}
  - {name: reacher_noreset, label: "Reacher, no resets", env: ContinuingReacher-noreset}
  - name: reacher_toggle
    label: "Reacher, α̃-toggle"
    env: ContinuingReacher-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true}
    grid: {alpha_tilde: [0.02, 0.05]}
  - {name: ant_reset, label: "corridor Ant, resets", env: CorridorAnt-reset}
  - {name: ant_noreset, label: "corridor Ant, no resets", env: CorridorAnt-noreset}
  - name: ant_toggle
    label: "corridor Ant, α̃-toggle"
    env: CorridorAnt-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true}
    grid: {alpha_tilde: [0.02, 0.05]}
