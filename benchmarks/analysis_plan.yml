# The tests of docs/analysis_plan.md, as data for benchmarks/verdicts.py (read with
# yaml.safe_load, never evaluated). Each test compares arm `a` with arm `b` in the paper's
# direction (the paper says a > b); `runs` are globs relative to the repository; `steps` is the
# verdict budget T (every run is cut there and must have reached it); `reference` is the arm
# that must have learned in at least half its runs for a claim about learning to be testable
# (`none` for state variance). `family` lists the primary tests that Holm's correction covers.
learned: {span: 20000, reaches: 200}  # learned: >= 200 reaches in some 20,000-step span
primary_window: 100000                # primary metric: reaches per 1,000 steps over the last 100,000
variance_steps: 200000                # state variance over the first 200,000 steps
family: [P1, P2, P3, P4]
tests:
  P1:
    claim: "claim 1: without time-based resets learning fails or is much slower"
    metric: reach_rate
    steps: 200000
    interim: true  # the 200,000 x 5 runs until the --budget paper runs reach 500,000
    reference: a
    a:
      name: with resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/reset/seed_*]
    b:
      name: without resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/noreset/seed_*]
  P2:
    claim: "claim 1: without time-based resets the visited states vary less"
    metric: state_variance
    steps: 200000
    reference: none
    a:
      name: with resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/reset/seed_*]
    b:
      name: without resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/noreset/seed_*]
  P3:
    claim: "claim 2: layer norm in the critic recovers learning without resets"
    metric: reach_rate
    steps: 200000
    reference: with resets
    a:
      name: layer norm
      runs: [results/norms_critic-medium-authors_code/reacher_layer_norm/seed_*]
    b:
      name: without resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/noreset/seed_*]
  P4:
    claim: "claim 2: the α̃-toggle with layer norm recovers learning without resets"
    metric: reach_rate
    steps: 200000
    reference: with resets
    a:
      name: α̃-toggle-LN
      runs: [results/combined_final-medium-authors_code/ContinuingReacher_toggle_ln/seed_*]
    b:
      name: without resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/noreset/seed_*]
  S1:
    claim: "claim 2: α̃-toggle-LN learns best of the interventions (against layer norm)"
    metric: reach_rate
    steps: 200000
    reference: a
    a:
      name: α̃-toggle-LN
      runs: [results/combined_final-medium-authors_code/ContinuingReacher_toggle_ln/seed_*]
    b:
      name: layer norm
      runs: [results/norms_critic-medium-authors_code/reacher_layer_norm/seed_*]
  S2:
    claim: "claim 3: the reward action penalty does not recover learning (best τ, 1e-4)"
    metric: reach_rate
    steps: 100000
    reference: a
    a:
      name: with resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/reset/seed_*]
    b:
      name: "τ = 1e-4"
      runs: ["results/penalties-medium-authors_code/reacher_reward_penalty_reward_penalty=0.0001/seed_*"]
  S3:
    claim: "claim 3: the policy action penalty does not recover learning (best λ, 1e-3)"
    metric: reach_rate
    steps: 100000
    reference: a
    a:
      name: with resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/reset/seed_*]
    b:
      name: "λ = 1e-3"
      runs: ["results/penalties-medium-authors_code/reacher_policy_penalty_policy_penalty=0.001/seed_*"]
  S4:
    claim: "claim 3: RND recovers learning without resets (best c_int, 0.3)"
    metric: reach_rate
    steps: 100000
    reference: with resets
    a:
      name: "RND, c_int = 0.3"
      runs: ["results/combined_final-short-authors_code/ContinuingReacher_rnd_c_int=0.3/seed_*"]
    b:
      name: without resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/noreset/seed_*]
  S5:
    claim: "claim 3: α̃-toggle-LN learns faster than RND"
    metric: reach_rate
    steps: 100000
    reference: a
    a:
      name: α̃-toggle-LN
      runs: [results/combined_final-medium-authors_code/ContinuingReacher_toggle_ln/seed_*]
    b:
      name: "RND, c_int = 0.3"
      runs: ["results/combined_final-short-authors_code/ContinuingReacher_rnd_c_int=0.3/seed_*"]
# Descriptive comparisons (python benchmarks/verdicts.py --seeds NAME): no test, no verdict.
comparisons:
  R1:
    claim: "the authors' own code with resets against this project's, over the same steps"
    metric: reach_rate
    steps: 200000
    reference: none
    a:
      name: authors' code, with resets
      runs: [results/authors_reference/ReacherNoReset-v5-reset/seed_*]
    b:
      name: with resets
      runs: [results/r_bar_variance_ReacherNoReset-medium-authors_code/reset/seed_*]
# Reference arms named in `reference` other than a / b / none: the runs that learning is
# "recovered" to, cut at the test's T.
references:
  with resets: [results/r_bar_variance_ReacherNoReset-medium-authors_code/reset/seed_*]
