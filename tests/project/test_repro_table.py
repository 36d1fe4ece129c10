"""benchmarks/repro_table.py: whole-run averages ± standard error from hand-made run folders."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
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


def _claim_run(path: Path, label: str, seed: int, rewards: list[float], reaches: list[int]) -> str:
    """A run folder of 4 windows of 50,000 steps (a 200,000-step run); ``reaches`` per window
    (written as the run's count so far, as ContinuingSAC logs ``continuing/goal_reaches``)."""
    path.mkdir(parents=True)
    pd.DataFrame(
        {
            "time/total_timesteps": [50_000 * (i + 1) for i in range(4)],
            "continuing/avg_reward": rewards,
            "continuing/goal_reaches": list(np.cumsum(reaches)),
            "continuing/state_variance": [4.0, 2.0, 1.0, 1.0],
        }
    ).to_csv(path / "progress.csv", index=False)
    config = {"algo": "continuing_sac", "env": "X", "seed": seed, "extra": {"label": label}}
    (path / "config.yml").write_text(yaml.safe_dump(config))
    return str(path)


def test_claim_tables_and_difference_by_hand(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    table = _load()
    dirs = [
        _claim_run(tmp_path / "r0", "reset", 0, [0.0, 1.0, 2.0, 5.0], [0, 1, 2, 5]),
        _claim_run(tmp_path / "r1", "reset", 1, [1.0, 2.0, 3.0, 6.0], [1, 2, 3, 6]),
        _claim_run(tmp_path / "r2", "reset", 2, [2.0, 3.0, 4.0, 7.0], [2, 3, 4, 7]),
        _claim_run(tmp_path / "n0", "noreset", 0, [0.0, 0.0, 0.0, 0.0], [0, 0, 0, 0]),
        _claim_run(tmp_path / "n1", "noreset", 1, [0.0, 0.0, 0.0, 0.0], [0, 0, 0, 0]),
        _claim_run(tmp_path / "n2", "noreset", 2, [0.0, 0.0, 4.0, 0.0], [0, 0, 4, 0]),
    ]
    args = ["--claim", "--digits", "3", "--variance-steps", "100000"]
    assert table.main([*dirs, *args, "--compare", "reset", "noreset"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    # seed 0 of reset: whole run (0+1+2+5)/4 = 2; last quarter: the window at 200,000 only = 5;
    # reaches 0+1+2+5 = 8; state variance over the first 100,000 steps (4+2)/2 = 3
    assert out[2] == "| reset | 0 | 200000 | 2.000 | 5.000 | 8.000 | 3.000 |"
    assert out[7] == "| noreset | 2 | 200000 | 1.000 | 0.000 | 4.000 | 3.000 |"
    # per setting: reset's whole-run averages 2, 3, 4 -> 3 ± 1/sqrt(3); reaches 8, 12, 16 ->
    # 12 ± 4/sqrt(3)
    row = "| reset | 3 | 3.000 ± 0.577 | 6.000 ± 0.577 | 12.000 ± 2.309 | 3.000 ± 0.000 |"
    assert out[11] == row
    # Welch by hand, whole run: a = (2, 3, 4), b = (0, 0, 1); va = 1, vb = 1/3 (ddof 1)
    # t = (3 − 1/3) / sqrt(1/3 + 1/9) = (8/3) / (2/3) = 4
    # df = (4/9)² / ((1/3)²/2 + (1/9)²/2) = 3.2
    from scipy import stats

    p = 2 * stats.t.sf(4.0, 3.2)
    whole = out[13]
    assert whole.startswith("whole_run: reset − noreset = 2.667, bootstrap 95% interval [")
    assert whole.endswith(f"Welch t = 4.000, p = {p:.4f}")
    low, high = (float(v) for v in whole.split("[")[1].split("]")[0].split(", "))
    # every resampled difference lies between min(a) − max(b) = 1 and max(a) − min(b) = 4
    assert 1.0 <= low < 2.667 < high <= 4.0
    # --first-steps cuts every run first: at 100,000 steps reset's seed 0 has windows 0 and 1
    table.main([*dirs, *args, "--first-steps", "100000"])
    assert capsys.readouterr().out.splitlines()[2] == (
        "| reset | 0 | 100000 | 0.500 | 1.000 | 1.000 | 3.000 |"
    )
    # the bootstrap is seeded: the same interval twice
    table.main([*dirs, *args, "--compare", "reset", "noreset"])
    assert capsys.readouterr().out.strip().splitlines()[13] == whole


def test_claim_tables_by_the_reach_rate_of_penalized_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    table = _load()
    # the learning reward of a penalized run is negative, its reaches are the task's success
    dirs = [
        _claim_run(tmp_path / "p0", "penalty", 0, [-1.0] * 4, [0, 50, 100, 150]),
        _claim_run(tmp_path / "p1", "penalty", 1, [-1.0] * 4, [0, 0, 50, 50]),
        _claim_run(tmp_path / "n0", "plain", 0, [0.0] * 4, [0, 0, 0, 0]),
        _claim_run(tmp_path / "n1", "plain", 1, [0.0] * 4, [0, 0, 0, 50]),
    ]
    args = ["--claim", "--digits", "3", "--metric", "continuing/reach_rate"]
    assert table.main([*dirs, *args, "--compare", "penalty", "plain"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith("| setting | seed | steps | whole-run continuing/reach_rate |")
    # seed 0: per 1,000 steps 0, 1, 2, 3 in the four windows of 50,000 -> whole run 1.5, last
    # quarter 3; 300 reaches; state variance over 200,000 steps (4 + 2 + 1 + 1)/4 = 2
    assert out[2] == "| penalty | 0 | 200000 | 1.500 | 3.000 | 300.000 | 2.000 |"
    assert out[3] == "| penalty | 1 | 200000 | 0.500 | 1.000 | 100.000 | 2.000 |"
    # penalty (1.5, 0.5) − plain (0, 0.25) = 1 − 0.125 = 0.875
    assert out[11].startswith("whole_run: penalty − plain = 0.875, bootstrap 95% interval [")
    # without --metric the same runs are read by their (negative) learning reward
    table.main([*dirs, "--claim", "--digits", "3"])
    assert capsys.readouterr().out.splitlines()[2] == (
        "| penalty | 0 | 200000 | -1.000 | -1.000 | 300.000 | 2.000 |"
    )


def test_claim_compare_refuses_a_missing_setting_or_one_run(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    table = _load()
    dirs = [
        _claim_run(tmp_path / "r0", "reset", 0, [1.0] * 4, [0] * 4),
        _claim_run(tmp_path / "n0", "noreset", 0, [0.0] * 4, [0] * 4),
    ]
    assert table.main([*dirs, "--claim", "--compare", "reset", "plain"]) == 2
    assert "no setting 'plain'; settings: noreset, reset" in capsys.readouterr().err
    assert table.main([*dirs, "--claim", "--compare", "reset", "noreset"]) == 2
    assert "needs at least two runs per setting, got 1 and 1" in capsys.readouterr().err
    for mode in (["--claim"], []):  # a metric no run logged: one line, no table of NaNs
        assert table.main([*dirs, *mode, "--metric", "continuing/nope"]) == 2
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.count("\n") == 1
        assert "no run logged 'continuing/nope'; logged: continuing/avg_reward" in captured.err


def test_benchmarks_md_tables_rebuild_from_the_committed_results(
    capsys: pytest.CaptureFixture,
) -> None:
    """Every table of benchmarks.md and of the docs pages (docs/reproduction_tables.md,
    docs/history/) marked ``<!-- repro_table: ARGS -->`` is what
    ``python benchmarks/repro_table.py ARGS`` prints from the committed ``results/`` now."""
    import re
    import shlex

    root = Path(__file__).resolve().parents[2]
    pages = [root / "benchmarks.md", *sorted((root / "docs").rglob("*.md"))]
    pattern = r"<!-- repro_table: (.*?) -->\n```text\n(.*?)```"
    blocks = [b for page in pages for b in re.findall(pattern, page.read_text(), re.S)]
    assert blocks, "no table marked <!-- repro_table: ARGS --> in benchmarks.md or docs/"
    table = _load()
    for args, expected in blocks:
        argv = shlex.split(args)
        dirs = [str(p) for pattern in argv if "*" in pattern for p in sorted(root.glob(pattern))]
        assert dirs, f"{args}: no run folder under {root}"
        flags = [a for a in argv if "*" not in a]
        assert table.main([*dirs, *flags]) == 0
        assert capsys.readouterr().out == expected, args


def test_first_difference_finds_the_first_step_that_differs(tmp_path: Path, capsys) -> None:
    script = load_benchmark("first_difference")
    for side, last in (("a", 0.2), ("b", 0.3)):
        folder = tmp_path / side / "reset" / "seed_0"
        folder.mkdir(parents=True)
        pd.DataFrame(
            {
                "time/total_timesteps": [1000, 2000, 3000, 4000],
                "continuing/avg_reward": [0.0, 0.1, last, 0.0],
                "continuing/goal_reaches": [0, 1, 3, 3],
            }
        ).to_csv(folder / "progress.csv", index=False)
    same = tmp_path / "b" / "reset" / "seed_1"
    same.mkdir()
    (tmp_path / "a" / "reset" / "seed_1").mkdir()
    for folder in (same, tmp_path / "a" / "reset" / "seed_1"):
        pd.DataFrame({"time/total_timesteps": [1000], "continuing/avg_reward": [0.5]}).to_csv(
            folder / "progress.csv", index=False
        )
    assert script.main([str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[2:] == ["| reset | 0 | 4 | 3000 |", "| reset | 1 | 1 | – |"]
    assert script.main([str(tmp_path / "a"), str(tmp_path / "b"), "--seeds", "1"]) == 0
    assert capsys.readouterr().out.splitlines()[2:] == ["| reset | 1 | 1 | – |"]
    with pytest.raises(SystemExit) as stop:
        script.main([str(tmp_path / "a"), str(tmp_path / "nothing")])
    assert stop.value.code == 2
    assert "share no {setting}/seed_N run folder" in capsys.readouterr().err


def test_benchmarks_md_first_differences_rebuild_from_the_committed_results(
    capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every table of benchmarks.md and the docs marked ``<!-- first_difference: ARGS -->`` is what
    ``python benchmarks/first_difference.py ARGS`` prints (from the repository root) now."""
    import re
    import shlex

    root = Path(__file__).resolve().parents[2]
    pages = [root / "benchmarks.md", *sorted((root / "docs").rglob("*.md"))]
    pattern = r"<!-- first_difference: (.*?) -->\n```text\n(.*?)```"
    blocks = [b for page in pages for b in re.findall(pattern, page.read_text(), re.S)]
    assert blocks, "no table marked <!-- first_difference: ARGS --> in benchmarks.md or docs/"
    script = load_benchmark("first_difference")
    monkeypatch.chdir(root)
    for args, expected in blocks:
        assert script.main(shlex.split(args)) == 0
        assert capsys.readouterr().out == expected, args
