# fig:converged_q_log_pi_effect_r_bar_ReacherNoReset-v5 (a): continuing SAC without the entropy
# term in the policy objective, 50,000 steps, with a critic that is re-initialized every step
# (non-stationary: critic_mode reinitialized), frozen after initialization (fixed), or learned (baseline).
figure: fig:converged_q_log_pi_effect_r_bar_ReacherNoReset-v5
description: Exploration without resets relies on a changing Q function.
conf: continuing_sac.yml
preset: paper
seeds: 10
n_timesteps: 50000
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
  short: {n_timesteps: 50000, seeds: 2}  # 50,000 steps as in the paper; 2 seeds fit 2 CPU cores
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - name: no_entropy
    label: "no entropy term"
    env: ContinuingReacher-noreset
    switches: {policy_objective: no_entropy}
    grid: {critic_mode: [reinitialized, fixed, learned]}
