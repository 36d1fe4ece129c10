# fig:norms_critic_pnorm, fig:norms_critic_layernorm, fig:alpha_toggle_scale_q_ha.02 and
# fig:alpha_toggle_scale_q_ha.05 (appendix): the interventions when learning *with* resets.
figure: fig:norms_critic_pnorm, fig:norms_critic_layernorm, fig:alpha_toggle_scale_q_ha.02, fig:alpha_toggle_scale_q_ha.05
description: With resets the interventions may slightly speed up early learning.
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
  - {name: ContinuingReacher_reset, label: "ContinuingReacher, resets", env: ContinuingReacher-reset}
  - {name: ContinuingReacher_reset_pnorm, label: "ContinuingReacher, resets, pnorm (critic)", env: ContinuingReacher-reset, switches: {net_norm: pnorm, norm_actor: false}}
  - {name: ContinuingReacher_reset_layer_norm, label: "ContinuingReacher, resets, layer norm (critic)", env: ContinuingReacher-reset, switches: {net_norm: layer, norm_actor: false}}
  - name: ContinuingReacher_reset_toggle
    label: "ContinuingReacher, resets, α̃-toggle"
    env: ContinuingReacher-reset
    switches: {alpha_toggle: true, q_scaled_objective: true}
    grid: {alpha_tilde: [0.02, 0.05]}
  - {name: CorridorAnt_reset, label: "CorridorAnt, resets", env: CorridorAnt-reset}
  - {name: CorridorAnt_reset_pnorm, label: "CorridorAnt, resets, pnorm (critic)", env: CorridorAnt-reset, switches: {net_norm: pnorm, norm_actor: false}}
  - {name: CorridorAnt_reset_layer_norm, label: "CorridorAnt, resets, layer norm (critic)", env: CorridorAnt-reset, switches: {net_norm: layer, norm_actor: false}}
  - name: CorridorAnt_reset_toggle
    label: "CorridorAnt, resets, α̃-toggle"
    env: CorridorAnt-reset
    switches: {alpha_toggle: true, q_scaled_objective: true}
    grid: {alpha_tilde: [0.02, 0.05]}
