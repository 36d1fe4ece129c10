# fig:penalties (section 5): action penalties without resets on continuing Reacher and corridor
# Ant. τ of the reward penalty −τ‖a‖² over six log-spaced values 1e-5..1, λ of the policy
# penalty λ‖a‖₂ over six values 1e-6..0.1 (the paper shows each task's best; tune them with
# python -m sb3_continuing.tune --param reward_penalty / policy_penalty), against with/without
# resets. Thick: median run; thin: first and last of the runs sorted by whole-run average.
figure: fig:penalties
description: Neither penalty matches learning with resets.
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
  short: {n_timesteps: 100000, seeds: 3}
  medium: {n_timesteps: 100000, seeds: 3}  # the reproduction issue's budget for this claim
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - {name: reacher_reset, label: "Reacher, resets", env: ContinuingReacher-reset}
  - {name: reacher_noreset, label: "Reacher, no resets", env: ContinuingReacher-noreset}
  - name: reacher_reward_penalty
    label: "Reacher, ‖a‖² penalty (R)"
    env: ContinuingReacher-noreset
    grid: {reward_action_penalty: [1.0e-5, 1.0e-4, 1.0e-3, 1.0e-2, 1.0e-1, 1.0]}
  - name: reacher_policy_penalty
    label: "Reacher, ‖a‖ penalty (π)"
    env: ContinuingReacher-noreset
    grid: {policy_action_penalty: [1.0e-6, 1.0e-5, 1.0e-4, 1.0e-3, 1.0e-2, 1.0e-1]}
  - {name: ant_reset, label: "corridor Ant, resets", env: CorridorAnt-reset}
  - {name: ant_noreset, label: "corridor Ant, no resets", env: CorridorAnt-noreset}
  - name: ant_reward_penalty
    label: "corridor Ant, ‖a‖² penalty (R)"
    env: CorridorAnt-noreset
    grid: {reward_action_penalty: [1.0e-5, 1.0e-4, 1.0e-3, 1.0e-2, 1.0e-1, 1.0]}
  - name: ant_policy_penalty
    label: "corridor Ant, ‖a‖ penalty (π)"
    env: CorridorAnt-noreset
    grid: {policy_action_penalty: [1.0e-6, 1.0e-5, 1.0e-4, 1.0e-3, 1.0e-2, 1.0e-1]}
