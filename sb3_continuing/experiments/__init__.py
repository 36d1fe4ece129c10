"""Experiments over many runs: trials, sweeps and tuning on one Optuna storage, populations in
sweeps, plots of run folders. Built on :mod:`sb3_continuing.runs`."""
