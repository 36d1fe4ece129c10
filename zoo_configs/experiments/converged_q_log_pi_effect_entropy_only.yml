# fig:converged_q_log_pi_effect_r_bar_ReacherNoReset-v5 (b): the entropy-only policy objective
# J^H(θ) = −α^s log π for target entropies from SAC's default −2 to the observed maximum 1.34,
# whole-run average reward against H̄ (sensitivity plot), against the original objective.
figure: fig:converged_q_log_pi_effect_r_bar_ReacherNoReset-v5
description: The entropy term alone is not responsible for poor exploration without resets.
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
  short: {n_timesteps: 30000, seeds: 3}
  paper: {}
plot: {kind: sensitivity, x: target_entropy, metric: continuing/avg_reward}
settings:
  - name: entropy_only
    label: "J^H (entropy only)"
    env: ContinuingReacher-noreset
    switches: {policy_objective: entropy_only}
    grid: {target_entropy: [-2.0, -1.0, 0.0, 0.5, 1.0, 1.34]}
  - name: original
    label: "J (original objective)"
    env: ContinuingReacher-noreset
    grid: {target_entropy: [-2.0]}
