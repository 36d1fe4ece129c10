"""Plots from progress.csv files: paper-style curves, sensitivity and IQM."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml

from sb3_continuing.experiments import plot
from sb3_continuing.experiments.plot import iqm_scores, load_run, main, sorted_by_average
from sb3_continuing.runs.config import load_run_config
from sb3_continuing.runs.driver import run_experiment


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


def _kept_figures(monkeypatch: pytest.MonkeyPatch) -> list:
    """The figures the plot functions would close after saving, kept open for inspection."""
    figures: list = []
    monkeypatch.setattr(plot.plt, "close", lambda fig=None: figures.append(fig))
    return figures


def _assert_texts_inside(fig: Any) -> None:
    """Everything drawn (titles, labels, tick labels) lies inside the figure: nothing is cut."""
    fig.canvas.draw()
    drawn = fig.get_tightbbox(fig.canvas.get_renderer())  # inches
    width, height = fig.get_size_inches()
    assert drawn.x0 >= -0.01, f"cut off on the left ({drawn})"
    assert drawn.y0 >= -0.01, f"cut off at the bottom ({drawn})"
    assert drawn.x1 <= width + 0.01, f"cut off on the right ({drawn}, width {width})"
    assert drawn.y1 <= height + 0.01, f"cut off at the top ({drawn}, height {height})"


LONG = "alpha_toggle_ln, critic layer norm, ContinuingReacher-noreset"


@pytest.mark.parametrize("seeds", [1, 3])
def test_iqm_figure_shows_every_setting_and_cuts_off_no_text(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, seeds: int
) -> None:
    runs = [
        load_run(_fake_run(tmp_path / f"{name[:5]}{k}", [base + k, base + 2 * k], name))
        for name, base in ((LONG, 1.0), ("plain", 0.5))
        for k in range(seeds)
    ]
    figures = _kept_figures(monkeypatch)
    plot.plot_iqm(runs, "continuing/avg_reward", tmp_path / "iqm.png", reps=200)
    (fig,) = figures
    _assert_texts_inside(fig)
    ax = fig.axes[0]
    low_x, high_x = ax.get_xlim()
    margin = 0.05 * (high_x - low_x)
    estimates = plot.iqm_scores(runs, "continuing/avg_reward", reps=200)
    for iqm, low, high in estimates.values():  # every interval well inside the axes
        assert low_x + margin < low <= iqm <= high < high_x - margin
        dots = [
            line
            for line in ax.get_lines()
            if line.get_marker() == "o" and list(line.get_xdata()) == [iqm]
        ]
        assert len(dots) == 1  # a mark at the IQM, visible even when the interval is empty
    labels = [t.get_text() for t in ax.get_yticklabels()]
    if seeds == 1:
        assert labels == [f"{LONG} (n=1, no interval)", "plain (n=1, no interval)"]
        assert not ax.patches
    else:
        assert labels == [f"{LONG} (n=3)", "plain (n=3)"]
        assert [p.get_width() > 0 for p in ax.patches] == [True, True]


def test_curves_title_says_what_the_lines_are(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    one = [load_run(_fake_run(tmp_path / "a0", [1.0, 2.0], LONG))]
    two = [*one, load_run(_fake_run(tmp_path / "b0", [0.0, 1.0], "plain"))]
    three = [load_run(_fake_run(tmp_path / f"c{k}", [float(k)], "s")) for k in range(3)]
    figures = _kept_figures(monkeypatch)
    for runs in (one, two, three):
        plot.plot_curves(runs, "continuing/avg_reward", tmp_path / "curves.png")
    titles = [fig.axes[0].get_title() for fig in figures]
    assert titles == [
        "one run",
        "one run per setting",
        "median run thick; first and last runs (by whole-run average) thin",
    ]
    _assert_texts_inside(figures[0])
    assert [line.get_label() for line in figures[0].axes[0].get_lines()] == [LONG]


def test_reach_rate_is_reaches_per_thousand_steps_of_each_window(tmp_path: Path) -> None:
    path = tmp_path / "run"
    path.mkdir()
    pd.DataFrame(
        {
            # a window of 2,000 steps, one of 1,000, one logged again at the same step (a resume)
            "time/total_timesteps": [2000, 3000, 3000, 5000],
            "continuing/goal_reaches": [4, 4, 4, 10],
        }
    ).to_csv(path / "progress.csv", index=False)
    run = load_run(path)
    steps, rates = run.series("continuing/reach_rate")
    assert steps.tolist() == [2000, 3000, 5000]
    assert rates.tolist() == [2.0, 0.0, 3.0]  # 4 in 2,000; 0 in 1,000; 6 in 2,000
    out = tmp_path / "fig"
    assert main([str(path), "--out", str(out), "--metric", "continuing/reach_rate"]) == 0
    assert (out / "curves_continuing_reach_rate.png").exists()


def test_sensitivity_draws_the_settings_without_the_value_as_reference_lines(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    swept = [
        load_run(
            _fake_run(tmp_path / f"t{tau}_{k}", [tau * 10 + k], f"pen, tau={tau}", {"tau": tau})
        )
        for tau in (0.01, 1.0)
        for k in (0, 1)
    ]
    baseline = [load_run(_fake_run(tmp_path / f"b{k}", [3.0 + 2 * k], "no resets")) for k in (0, 1)]
    figures = _kept_figures(monkeypatch)
    plot.plot_sensitivity([*swept, *baseline], "continuing/avg_reward", "tau", tmp_path / "s.png")
    (fig,) = figures
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"  # 0.01 .. 1
    curve, reference = ax.get_lines()
    assert list(curve.get_xdata()) == [0.01, 1.0]
    assert list(curve.get_ydata()) == pytest.approx([0.6, 10.5])  # means of 0.1, 1.1; 10, 11
    assert list(reference.get_ydata()) == [4.0, 4.0]  # the baselines' mean of 3 and 5
    assert reference.get_linestyle() == "--"
    (band,) = ax.patches  # mean ± SE: std 1.414 (ddof 1) / sqrt(2) = 1
    assert (band.get_y(), band.get_y() + band.get_height()) == pytest.approx((3.0, 5.0))
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["pen", "no resets (no tau)"]


@pytest.mark.parametrize(
    ("values", "scale"),
    [((0.3, 1.0, 3.0), "log"), ((0.2, 1.0), "linear"), ((-0.5, 0.0, 0.5), "linear")],
    ids=["a-decade", "less", "through-zero"],
)
def test_sensitivity_draws_a_log_axis_for_values_a_decade_apart(
    values: tuple[float, ...], scale: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    runs = [
        load_run(_fake_run(tmp_path / f"c{j}", [1.0 + j], f"rnd, c_int={v}", {"c_int": v}))
        for j, v in enumerate(values)
    ]
    figures = _kept_figures(monkeypatch)
    plot.plot_sensitivity(runs, "continuing/avg_reward", "c_int", tmp_path / "s.png")
    assert figures[0].axes[0].get_xscale() == scale


def test_first_steps_draws_and_averages_every_run_over_the_same_steps(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    # the swept runs stopped at 1,000 steps; the baselines ran on to 3,000, where they learned
    swept = [
        str(_fake_run(tmp_path / f"t{tau}", [tau], f"pen, tau={tau}", {"tau": tau}))
        for tau in (0.01, 1.0)
    ]
    baseline = [str(_fake_run(tmp_path / f"b{k}", [3.0 + 2 * k, 50.0, 70.0], "no")) for k in (0, 1)]
    figures = _kept_figures(monkeypatch)
    args = [*swept, *baseline, "--out", str(tmp_path / "fig"), "--first-steps", "1000"]
    assert main([*args, "--kind", "sensitivity", "--x", "tau"]) == 0
    assert main(args) == 0  # curves
    sensitivity, curves = figures
    _, reference = sensitivity.axes[0].get_lines()
    assert list(reference.get_ydata()) == [4.0, 4.0]  # 3 and 5 (all three windows: 40.7)
    for line in curves.axes[0].get_lines():
        assert max(line.get_xdata()) <= 1000
    assert main([*args[:-1], "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--first-steps must be a positive number of steps, got 0" in err
