# fig:no_reset_agent_bias_resets_agent (appendix): re-initialize actor and critics (not α) every
# 5000, 10,000 or 20,000 steps without resets; variants: alpha (α ~ U[0.01, 1], not tuned) and
# target_entropy (H̄ ~ U[−|A|, 0.675|A|], tuned).
figure: fig:no_reset_agent_bias_resets_agent
description: Periodic network resets do not fully recover the performance lost without resets.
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
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - {name: reacher_reset, label: "Reacher, resets", env: ContinuingReacher-reset}
  - {name: reacher_noreset, label: "Reacher, no resets", env: ContinuingReacher-noreset}
  - name: reacher_network_reset
    label: "Reacher, network reset"
    env: ContinuingReacher-noreset
    grid: {network_reset_interval: [5000, 10000, 20000], network_reset_variant: [keep_alpha, alpha, target_entropy]}
  - {name: ant_reset, label: "corridor Ant, resets", env: CorridorAnt-reset}
  - {name: ant_noreset, label: "corridor Ant, no resets", env: CorridorAnt-noreset}
  - name: ant_network_reset
    label: "corridor Ant, network reset"
    env: CorridorAnt-noreset
    grid: {network_reset_interval: [5000, 10000, 20000], network_reset_variant: [keep_alpha, alpha, target_entropy]}
