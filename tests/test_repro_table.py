"""benchmarks/repro_table.py: whole-run averages ± standard error from hand-made run folders."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pandas as pd
import pytest
import yaml
from benchmark_scripts import load_benchmark


def _load() -> ModuleType:
    return load_benchmark("repro_table")


def _run(path: Path, values: list[float], label: str, switches: dict) -> str:
    path.mkdir(parents=True)
    pd.DataFrame(
        {
            "time/total_timesteps": [1000 * (i + 1) for i in range(len(values))],
            "continuing/avg_reward": values,
            "time/time_elapsed": [10 * (i + 1) for i in range(len(values))],
        }
    ).to_csv(path / "progress.csv", index=False)
    config = {"algo": "continuing_sac", "env": "X", "extra": {"label": label, "switches": switches}}
    (path / "config.yml").write_text(yaml.safe_dump(config))
    return str(path)


def test_rows_hold_mean_and_standard_error_by_hand(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    table = _load()
    dirs = [
        _run(tmp_path / "a0", [0.0, 0.2], "A", {"fixed_mu": 0.0, "fixed_sigma": 1.0}),
        _run(tmp_path / "a1", [0.2, 0.4], "A", {"fixed_mu": 0.0, "fixed_sigma": 1.0}),
        _run(tmp_path / "b0", [1.0, 3.0], "B", {"fixed_mu": 1.0, "fixed_sigma": 1.0}),
    ]
    assert table.main([*dirs, "--digits", "3"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()
    # A: run averages 0.1 and 0.3 -> mean 0.2, SE = std(ddof=1)/sqrt(2) = 0.1414/1.414 = 0.1
    assert rows[2] == "| A | 2 | 0.200 ± 0.100 | 0.100, 0.300 | 2000 | 20 |"
    assert rows[3] == "| B | 1 | 2.000 ± 0.000 | 2.000 | 2000 | 20 |"
    # only windows ending at or before step 1000 / after step 1000
    table.main([*dirs, "--digits", "3", "--first-steps", "1000"])
    assert capsys.readouterr().out.splitlines()[2].startswith("| A | 2 | 0.100 ± 0.100 |")
    table.main([*dirs, "--digits", "3", "--after-steps", "1000"])
    assert capsys.readouterr().out.splitlines()[3].startswith("| B | 1 | 3.000 ± 0.000 |")
    table.main([*dirs, "--digits", "1", "--pivot", "fixed_mu", "fixed_sigma"])
    grid = capsys.readouterr().out.strip().splitlines()
    assert grid[0] == "| fixed_mu \\ fixed_sigma | 1 |"
    assert grid[2:] == ["| 0 | 0.2 ± 0.1 (n=2) |", "| 1 | 2.0 ± 0.0 (n=1) |"]
