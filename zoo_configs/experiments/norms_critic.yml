# fig:norms_critic: normalization in the critic network(s) without resets on continuing Reacher and
# corridor Ant, against with/without resets.
figure: fig:norms_critic
description: Layer norm or pnorm in the critic; layer norm recovers the performance lost without resets.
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
  short: {n_timesteps: 6000, seeds: 2}  # 0.6% of the paper's run: what 2 shared CPU cores fit in the time
  medium: {n_timesteps: 200000, seeds: 5}  # the reproduction issue's budget for this claim
  paper: {}
plot: {kind: curves, metric: continuing/avg_reward}
settings:
  - {name: reacher_reset, label: "Reacher, resets", env: ContinuingReacher-reset}
  - {name: reacher_noreset, label: "Reacher, no resets", env: ContinuingReacher-noreset}
  - name: reacher_layer_norm
    label: "Reacher, layer norm"
    env: ContinuingReacher-noreset
    switches: {net_norm: layer, norm_actor: false}
  - name: reacher_pnorm
    label: "Reacher, pnorm"
    env: ContinuingReacher-noreset
    switches: {net_norm: pnorm, norm_actor: false}
  - {name: ant_reset, label: "corridor Ant, resets", env: CorridorAnt-reset}
  - {name: ant_noreset, label: "corridor Ant, no resets", env: CorridorAnt-noreset}
  - name: ant_layer_norm
    label: "corridor Ant, layer norm"
    env: CorridorAnt-noreset
    switches: {net_norm: layer, norm_actor: false}
  - name: ant_pnorm
    label: "corridor Ant, pnorm"
    env: CorridorAnt-noreset
    switches: {net_norm: pnorm, norm_actor: false}
