# fig:no_reset_fixed_mu_sigma_r_bar_ReacherNoReset-v5: continuing SAC on continuing Reacher
# without resets, 100,000 steps, acting with fixed μ̃ and σ̃ instead of the policy's outputs.
# (a) whole-run average reward against μ̃ per σ̃; (b) against σ̃ per μ̃; shaded standard error.
# The paper does not list its grid; these values span the range its text discusses.
figure: fig:no_reset_fixed_mu_sigma_r_bar_ReacherNoReset-v5
description: μ̃ near zero gives the highest average reward; far from zero it needs a larger σ̃.
conf: continuing_sac.yml
preset: paper
seeds: 10
n_timesteps: 100000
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
  # short: the fixed μ̃/σ̃ alone choose every action, so learning is switched off
  # (learning_starts beyond the run): the same reward stream in distribution, ~20x faster.
  short: {n_timesteps: 12000, seeds: 3, hyperparams: {learning_starts: 1000000000}}
  paper: {}
# Settings and config.yml record a switch under its tag (sb3_continuing.runs.experiment.Switch):
# mu_tilde as fixed_mu, sigma_tilde as fixed_sigma, the names the plot reads.
plot: {kind: sensitivity, x: fixed_mu, group_by: fixed_sigma, metric: continuing/avg_reward}
settings:
  - name: fixed
    label: "fixed μ̃, σ̃"
    env: ContinuingReacher-noreset
    grid:
      mu_tilde: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma_tilde: [0.1, 0.3, 1.0, 3.0]
