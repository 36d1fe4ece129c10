algo: authors_sac
env: ReacherNoReset-v5
seed: 1
n_timesteps: 300000
extra:
  label: "authors' code, with resets"
  setting: authors_reset
