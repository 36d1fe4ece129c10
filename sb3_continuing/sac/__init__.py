"""Continuing SAC for one agent: :class:`~sb3_continuing.sac.continuing_sac.ContinuingSAC`, its
policies, the R̄ estimators, n-step returns, HER, the interventions' callbacks and the fast
update path."""
