"""Plots from progress.csv files: paper-style curves, sensitivity and IQM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from sb3_continuing.config import load_run_config
from sb3_continuing.plot import iqm_scores, load_run, main, sorted_by_average
from sb3_continuing.train import run_experiment


def _fake_run(path: Path, values: list[float], setting: str, switches: dict | None = None) -> Path:
    path.mkdir(parents=True)
    pd.DataFrame(
        {
            "time/total_timesteps": [1000 * (i + 1) for i in range(len(values))],
            "continuing/avg_reward": values,
        }
    ).to_csv(path / "progress.csv", index=False)
    (path / "config.yml").write_text(
        yaml.safe_dump(
            {
                "algo": "continuing_sac",
                "env": "X",
                "extra": {"label": setting, "switches": switches or {}},
            }
        )
    )
    return path


def test_plot_command_writes_pngs_from_two_small_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    dirs = []
    for env in ("ContinuingReacher-reset", "ContinuingReacher-noreset"):
        cfg = load_run_config(
            env,
            n_timesteps=200,
            seed=0,
            hyperparams={
                "learning_starts": 50,
                "batch_size": 32,
                "buffer_size": 1000,
                "log_interval_steps": 100,
                "policy_kwargs": {"net_arch": [32]},
            },
        )
        dirs.append(str(run_experiment(cfg, run_dir=tmp_path / env).run_dir))
    out = tmp_path / "fig"
    assert (
        main(
            [
                *dirs,
                "--out",
                str(out),
                "--metric",
                "continuing/avg_reward",
                "--metric",
                "continuing/state_variance",
            ]
        )
        == 0
    )
    assert main([*dirs, "--out", str(out), "--kind", "iqm", "--reps", "200"]) == 0
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == [
        "curves_continuing_avg_reward.png",
        "curves_continuing_state_variance.png",
        "iqm_continuing_avg_reward.png",
    ]
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert load_run(dirs[0]).setting == "continuing_sac ContinuingReacher-reset"


def test_runs_sorted_by_whole_run_average(tmp_path: Path) -> None:
    runs = [
        load_run(_fake_run(tmp_path / f"r{i}", v, "s"))
        for i, v in enumerate([[3.0, 3.0], [0.0, 4.0], [1.0, 0.0], [10.0, -10.0]])
    ]
    ordered = sorted_by_average(runs, "continuing/avg_reward")
    assert [r.path.name for r in ordered] == ["r3", "r2", "r1", "r0"]  # averages 0, .5, 2, 3


def test_iqm_by_hand(tmp_path: Path) -> None:
    runs = [load_run(_fake_run(tmp_path / f"r{v}", [float(v)], "s")) for v in (1, 2, 3, 4)]
    np.random.seed(123)  # noqa: NPY002
    expected_next = np.random.random()  # noqa: NPY002
    np.random.seed(123)  # noqa: NPY002
    iqm, low, high = iqm_scores(runs, "continuing/avg_reward", reps=200)["s"]
    assert iqm == pytest.approx(2.5)  # mean of the middle two of 1, 2, 3, 4
    assert low <= iqm <= high
    # seeded, and the caller's global generator given back as it was
    assert iqm_scores(runs, "continuing/avg_reward", reps=200)["s"] == (iqm, low, high)
    assert np.random.random() == expected_next  # noqa: NPY002


def test_sensitivity_and_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    dirs = [
        str(
            _fake_run(tmp_path / f"mu{mu}_{k}", [mu + k], f"fixed, fixed_mu={mu}", {"fixed_mu": mu})
        )
        for mu in (-1.0, 0.0, 1.0)
        for k in (0, 1)
    ]
    out = tmp_path / "fig"
    assert main([*dirs, "--out", str(out), "--kind", "sensitivity", "--x", "fixed_mu"]) == 0
    assert (out / "sensitivity_continuing_avg_reward_fixed_mu.png").exists()
    assert main([*dirs, "--out", str(out), "--metric", "continuing/nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "no run logged 'continuing/nope'" in err
    assert main([str(tmp_path / "missing"), "--out", str(out)]) == 2
    assert "has no progress.csv" in capsys.readouterr().err
