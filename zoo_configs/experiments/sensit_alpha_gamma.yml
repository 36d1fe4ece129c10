# fig:sensit_alpha_gamma (section 3): whole-run average against the average-reward step size
# α_R̄ (continuing SAC, top) and against γ (episodic and continuing SAC with α_R̄ = 3e-4,
# bottom), on the continuing Gym MuJoCo tasks with resets. The paper does not list its values.
figure: fig:sensit_alpha_gamma
description: Continuing SAC is insensitive to α_R̄ and less sensitive to γ than episodic SAC near γ = 1.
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
plot: {kind: sensitivity, x: [r_bar_step_size, gamma], metric: continuing/return_original}
settings:
  - name: ContinuingHopper_alpha
    label: "ContinuingHopper, continuing SAC"
    env: ContinuingHopper-reset
    grid: {r_bar_step_size: [3.0e-5, 1.0e-4, 3.0e-4, 1.0e-3, 3.0e-3]}
  - name: ContinuingHopper_gamma_continuing
    label: "ContinuingHopper, continuing SAC"
    env: ContinuingHopper-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
  - name: ContinuingHopper_gamma_episodic
    label: "ContinuingHopper, episodic SAC"
    algo: sac
    env: ContinuingHopper-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
  - name: ContinuingWalker2d_alpha
    label: "ContinuingWalker2d, continuing SAC"
    env: ContinuingWalker2d-reset
    grid: {r_bar_step_size: [3.0e-5, 1.0e-4, 3.0e-4, 1.0e-3, 3.0e-3]}
  - name: ContinuingWalker2d_gamma_continuing
    label: "ContinuingWalker2d, continuing SAC"
    env: ContinuingWalker2d-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
  - name: ContinuingWalker2d_gamma_episodic
    label: "ContinuingWalker2d, episodic SAC"
    algo: sac
    env: ContinuingWalker2d-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
  - name: ContinuingAnt_alpha
    label: "ContinuingAnt, continuing SAC"
    env: ContinuingAnt-reset
    grid: {r_bar_step_size: [3.0e-5, 1.0e-4, 3.0e-4, 1.0e-3, 3.0e-3]}
  - name: ContinuingAnt_gamma_continuing
    label: "ContinuingAnt, continuing SAC"
    env: ContinuingAnt-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
  - name: ContinuingAnt_gamma_episodic
    label: "ContinuingAnt, episodic SAC"
    algo: sac
    env: ContinuingAnt-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
  - name: ContinuingHumanoid_alpha
    label: "ContinuingHumanoid, continuing SAC"
    env: ContinuingHumanoid-reset
    grid: {r_bar_step_size: [3.0e-5, 1.0e-4, 3.0e-4, 1.0e-3, 3.0e-3]}
  - name: ContinuingHumanoid_gamma_continuing
    label: "ContinuingHumanoid, continuing SAC"
    env: ContinuingHumanoid-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
  - name: ContinuingHumanoid_gamma_episodic
    label: "ContinuingHumanoid, episodic SAC"
    algo: sac
    env: ContinuingHumanoid-reset
    grid: {gamma: [0.9, 0.95, 0.99, 0.995, 0.999]}
