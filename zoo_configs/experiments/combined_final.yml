# fig:combined_final (section 5): α̃-toggle-LN (α̃-toggle with the Q-scaled objective plus layer
# norm in actor and critic, α̃ = 0.02) against RND (c_int tuned over {0.3, 1, 3}) without resets,
# and with/without resets, on continuing Reacher, corridor Ant, continuing Hopper and Walker2d
# (state-based resets stay on in Hopper and Walker2d).
figure: fig:combined_final
description: α̃-toggle-LN performs well on all tasks and learns faster than RND on Reacher and corridor Ant.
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
  medium: {n_timesteps: 200000, seeds: 5}  # the reproduction issue's budget for this claim
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - {name: ContinuingReacher_reset, label: "ContinuingReacher, resets", env: ContinuingReacher-reset}
  - {name: ContinuingReacher_noreset, label: "ContinuingReacher, no resets", env: ContinuingReacher-noreset}
  - name: ContinuingReacher_toggle_ln
    label: "ContinuingReacher, α̃-toggle-LN"
    env: ContinuingReacher-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - name: ContinuingReacher_rnd
    label: "ContinuingReacher, RND"
    env: ContinuingReacher-noreset
    grid: {rnd_coef: [0.3, 1.0, 3.0]}
  - {name: CorridorAnt_reset, label: "CorridorAnt, resets", env: CorridorAnt-reset}
  - {name: CorridorAnt_noreset, label: "CorridorAnt, no resets", env: CorridorAnt-noreset}
  - name: CorridorAnt_toggle_ln
    label: "CorridorAnt, α̃-toggle-LN"
    env: CorridorAnt-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - name: CorridorAnt_rnd
    label: "CorridorAnt, RND"
    env: CorridorAnt-noreset
    grid: {rnd_coef: [0.3, 1.0, 3.0]}
  - {name: ContinuingHopper_reset, label: "ContinuingHopper, resets", env: ContinuingHopper-reset}
  - {name: ContinuingHopper_noreset, label: "ContinuingHopper, no resets", env: ContinuingHopper-noreset}
  - name: ContinuingHopper_toggle_ln
    label: "ContinuingHopper, α̃-toggle-LN"
    env: ContinuingHopper-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - name: ContinuingHopper_rnd
    label: "ContinuingHopper, RND"
    env: ContinuingHopper-noreset
    grid: {rnd_coef: [0.3, 1.0, 3.0]}
  - {name: ContinuingWalker2d_reset, label: "ContinuingWalker2d, resets", env: ContinuingWalker2d-reset}
  - {name: ContinuingWalker2d_noreset, label: "ContinuingWalker2d, no resets", env: ContinuingWalker2d-noreset}
  - name: ContinuingWalker2d_toggle_ln
    label: "ContinuingWalker2d, α̃-toggle-LN"
    env: ContinuingWalker2d-noreset
    switches: {alpha_toggle: true, q_scaled_objective: true, alpha_tilde: 0.02, net_norm: layer, norm_actor: true}
  - name: ContinuingWalker2d_rnd
    label: "ContinuingWalker2d, RND"
    env: ContinuingWalker2d-noreset
    grid: {rnd_coef: [0.3, 1.0, 3.0]}
