# fig:return_vs_rbar_term_reset_bootstrap_hopper_1x3 (c) (section 3): episodic against
# continuing SAC on continuing Hopper with resets (returns on the stock reward). Panels (a)
# and (b) use the stock Hopper reward, which is not a task of this package.
figure: fig:return_vs_rbar_term_reset_bootstrap_hopper_1x3
description: With the constant reward removed and a fall penalty of 500, continuing SAC does as well as episodic SAC.
conf: {continuing_sac: continuing_sac.yml, sac: sac.yml}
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
plot: {kind: curves, metric: continuing/return_original}
settings:
  - {name: episodic, label: "episodic SAC", algo: sac, env: ContinuingHopper-reset}
  - {name: continuing, label: "continuing SAC", algo: continuing_sac, env: ContinuingHopper-reset}
