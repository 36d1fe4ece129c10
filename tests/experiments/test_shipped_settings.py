"""Every setting of every shipped experiment file trains at ``--budget smoke`` (slow).

This is what ``python -m sb3_continuing.sweep -conf FILE --budget smoke`` runs for each
setting (one seed): :meth:`~sb3_continuing.runs.experiment.Experiment.run_config` then
:func:`~sb3_continuing.runs.driver.run_experiment`. A setting whose task has a ``Dict`` observation
space (Fetch, PointMaze) gets ``MultiInputPolicy`` from the space although the files name none.
Each runs under the file's own preset and under ``--preset authors_code`` (the authors' code,
every switch of ``docs/interventions.md``'s table on).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sb3_continuing.runs.driver import run_experiment
from sb3_continuing.runs.experiment import load_experiment, shipped_experiments

SETTINGS = [
    (path, setting.name)
    for path in shipped_experiments()
    for setting in load_experiment(path, "smoke").settings
]


@pytest.mark.slow
@pytest.mark.parametrize("preset", [None, "authors_code"], ids=["own_preset", "authors_code"])
@pytest.mark.parametrize(("path", "setting"), SETTINGS, ids=[f"{p.stem}:{s}" for p, s in SETTINGS])
def test_shipped_setting_runs_at_smoke_budget(
    path: Path, setting: str, preset: str | None, tmp_path: Path
) -> None:
    exp = load_experiment(path, "smoke", preset=preset)
    config = exp.run_config(setting, exp.seeds[0])
    result = run_experiment(config, run_dir=tmp_path / "run", save_model=False)
    assert result.num_timesteps == exp.n_timesteps
    assert math.isfinite(result.online_average_reward)
