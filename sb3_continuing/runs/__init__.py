"""Runs: configs and presets, the run driver, checkpoints and resume, evaluation, video, the
command-line helpers. Built on the algorithm (:mod:`sb3_continuing.sac`,
:mod:`sb3_continuing.population.population`); the algorithm imports nothing from here."""
