# fig:return_cntg_0 (section 3): episodic SAC (plain SB3 SAC, a state-based reset ends the
# episode) against continuing SAC on the continuing Gym MuJoCo tasks, all with resets; returns
# on the stock reward (metric continuing/return_original).
figure: fig:return_cntg_0
description: Continuing SAC performs similarly to episodic SAC in all tested environments.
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
  - {name: ContinuingHopper_episodic, label: "ContinuingHopper, episodic SAC", algo: sac, env: ContinuingHopper-reset}
  - {name: ContinuingHopper_continuing, label: "ContinuingHopper, continuing SAC", algo: continuing_sac, env: ContinuingHopper-reset}
  - {name: ContinuingWalker2d_episodic, label: "ContinuingWalker2d, episodic SAC", algo: sac, env: ContinuingWalker2d-reset}
  - {name: ContinuingWalker2d_continuing, label: "ContinuingWalker2d, continuing SAC", algo: continuing_sac, env: ContinuingWalker2d-reset}
  - {name: ContinuingAnt_episodic, label: "ContinuingAnt, episodic SAC", algo: sac, env: ContinuingAnt-reset}
  - {name: ContinuingAnt_continuing, label: "ContinuingAnt, continuing SAC", algo: continuing_sac, env: ContinuingAnt-reset}
  - {name: ContinuingHumanoid_episodic, label: "ContinuingHumanoid, episodic SAC", algo: sac, env: ContinuingHumanoid-reset}
  - {name: ContinuingHumanoid_continuing, label: "ContinuingHumanoid, continuing SAC", algo: continuing_sac, env: ContinuingHumanoid-reset}
