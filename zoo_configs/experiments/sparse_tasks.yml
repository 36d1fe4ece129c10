# fig:sparse_tasks (appendix): interventions without resets on the sparse-reward tasks, against
# with/without resets. Preset paper_alpha_toggle (temperature step size 1e-3) for every curve.
figure: fig:sparse_tasks
description: None of the sparse-reward tasks fail to learn without resets; α̃-toggle-LN matches resets except on FetchReach and PointMaze.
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
  - {name: ContinuingFetchReach_reset, label: "ContinuingFetchReach, resets", env: ContinuingFetchReach-reset}
  - {name: ContinuingFetchReach_noreset, label: "ContinuingFetchReach, no resets", env: ContinuingFetchReach-noreset}
  - name: ContinuingFetchReach_toggle
    label: "ContinuingFetchReach, α̃-toggle"
    env: ContinuingFetchReach-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
  - name: ContinuingFetchReach_layer_norm
    label: "ContinuingFetchReach, layer norm"
    env: ContinuingFetchReach-noreset
    switches: {net_norm: layer, norm_actor: true}
  - name: ContinuingFetchReach_toggle_ln
    label: "ContinuingFetchReach, α̃-toggle-LN"
    env: ContinuingFetchReach-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - {name: ContinuingFetchReach01_reset, label: "ContinuingFetchReach01, resets", env: ContinuingFetchReach01-reset}
  - {name: ContinuingFetchReach01_noreset, label: "ContinuingFetchReach01, no resets", env: ContinuingFetchReach01-noreset}
  - name: ContinuingFetchReach01_toggle
    label: "ContinuingFetchReach01, α̃-toggle"
    env: ContinuingFetchReach01-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
  - name: ContinuingFetchReach01_layer_norm
    label: "ContinuingFetchReach01, layer norm"
    env: ContinuingFetchReach01-noreset
    switches: {net_norm: layer, norm_actor: true}
  - name: ContinuingFetchReach01_toggle_ln
    label: "ContinuingFetchReach01, α̃-toggle-LN"
    env: ContinuingFetchReach01-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - {name: ContinuingPointMaze_reset, label: "ContinuingPointMaze, resets", env: ContinuingPointMaze-reset}
  - {name: ContinuingPointMaze_noreset, label: "ContinuingPointMaze, no resets", env: ContinuingPointMaze-noreset}
  - name: ContinuingPointMaze_toggle
    label: "ContinuingPointMaze, α̃-toggle"
    env: ContinuingPointMaze-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
  - name: ContinuingPointMaze_layer_norm
    label: "ContinuingPointMaze, layer norm"
    env: ContinuingPointMaze-noreset
    switches: {net_norm: layer, norm_actor: true}
  - name: ContinuingPointMaze_toggle_ln
    label: "ContinuingPointMaze, α̃-toggle-LN"
    env: ContinuingPointMaze-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - {name: SparseHalfCheetah_reset, label: "SparseHalfCheetah, resets", env: SparseHalfCheetah-reset}
  - {name: SparseHalfCheetah_noreset, label: "SparseHalfCheetah, no resets", env: SparseHalfCheetah-noreset}
  - name: SparseHalfCheetah_toggle
    label: "SparseHalfCheetah, α̃-toggle"
    env: SparseHalfCheetah-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
  - name: SparseHalfCheetah_layer_norm
    label: "SparseHalfCheetah, layer norm"
    env: SparseHalfCheetah-noreset
    switches: {net_norm: layer, norm_actor: true}
  - name: SparseHalfCheetah_toggle_ln
    label: "SparseHalfCheetah, α̃-toggle-LN"
    env: SparseHalfCheetah-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - {name: SparseInvertedPendulum_reset, label: "SparseInvertedPendulum, resets", env: SparseInvertedPendulum-reset}
  - {name: SparseInvertedPendulum_noreset, label: "SparseInvertedPendulum, no resets", env: SparseInvertedPendulum-noreset}
  - name: SparseInvertedPendulum_toggle
    label: "SparseInvertedPendulum, α̃-toggle"
    env: SparseInvertedPendulum-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
  - name: SparseInvertedPendulum_layer_norm
    label: "SparseInvertedPendulum, layer norm"
    env: SparseInvertedPendulum-noreset
    switches: {net_norm: layer, norm_actor: true}
  - name: SparseInvertedPendulum_toggle_ln
    label: "SparseInvertedPendulum, α̃-toggle-LN"
    env: SparseInvertedPendulum-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - {name: SparseInvertedDoublePendulum_reset, label: "SparseInvertedDoublePendulum, resets", env: SparseInvertedDoublePendulum-reset}
  - {name: SparseInvertedDoublePendulum_noreset, label: "SparseInvertedDoublePendulum, no resets", env: SparseInvertedDoublePendulum-noreset}
  - name: SparseInvertedDoublePendulum_toggle
    label: "SparseInvertedDoublePendulum, α̃-toggle"
    env: SparseInvertedDoublePendulum-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02}
  - name: SparseInvertedDoublePendulum_layer_norm
    label: "SparseInvertedDoublePendulum, layer norm"
    env: SparseInvertedDoublePendulum-noreset
    switches: {net_norm: layer, norm_actor: true}
  - name: SparseInvertedDoublePendulum_toggle_ln
    label: "SparseInvertedDoublePendulum, α̃-toggle-LN"
    env: SparseInvertedDoublePendulum-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
