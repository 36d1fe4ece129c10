"""``sweep --settings``: a sweep over only some settings of an experiment file."""

from __future__ import annotations

from pathlib import Path

import pytest

from sb3_continuing.cli.sweep import build_parser, spec_from_args
from sb3_continuing.experiments.sweep import (
    load_sweep_experiment,
    search_space,
    select_settings,
)
from sb3_continuing.runs.experiment import load_experiment

ROOT = Path(__file__).resolve().parents[2]
NORMS = ROOT / "zoo_configs/experiments/norms_critic.yml"


def test_patterns_keep_only_matching_settings_in_file_order() -> None:
    exp = select_settings(load_experiment(NORMS, "smoke"), ["reacher_*n*", "ant_reset"])
    # reacher_noreset, reacher_layer_norm, reacher_pnorm contain an "n"; reacher_reset does not
    assert [s.name for s in exp.settings] == [
        "reacher_noreset",
        "reacher_layer_norm",
        "reacher_pnorm",
        "ant_reset",
    ]
    assert search_space(exp)["setting"] == [s.name for s in exp.settings]
    assert len(exp.grid()) == 4 * len(exp.seeds)


def test_no_patterns_keep_every_setting() -> None:
    assert len(select_settings(load_experiment(NORMS, "smoke"), []).settings) == 8


def test_a_pattern_that_matches_nothing_is_a_one_line_error() -> None:
    with pytest.raises(ValueError, match=r"^--settings 'reacher_rnd' matches no setting of .*"):
        select_settings(load_experiment(NORMS, "smoke"), ["reacher_noreset", "reacher_rnd"])


def test_spec_records_patterns_and_workers_rebuild_the_same_grid(tmp_path: Path) -> None:
    argv = ["-conf", str(NORMS), "--budget", "smoke", "--log-dir", str(tmp_path)]
    args = build_parser().parse_args([*argv, "--settings", "reacher_reset", "reacher_layer_norm"])
    spec = spec_from_args(args)
    assert spec.settings == ("reacher_reset", "reacher_layer_norm")
    assert spec.study_name == "norms_critic-smoke-only-reacher_reset+reacher_layer_norm"
    exp = load_sweep_experiment(spec)
    assert exp.grid() == [("reacher_reset", 0), ("reacher_layer_norm", 0)]


def test_main_reports_a_bad_pattern_with_exit_2(capsys: pytest.CaptureFixture) -> None:
    from sb3_continuing.cli.sweep import main

    rc = main(["-conf", str(NORMS), "--budget", "smoke", "--settings", "nope*"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1
    assert "--settings 'nope*' matches no setting" in err
    assert "accepted: reacher_reset, reacher_noreset" in err
