"""The ``authors_code`` preset holds every setting of the authors' code, and every shipped
experiment file builds under ``--preset paper`` and ``--preset authors_code`` (each runs at
``--budget smoke`` under both in the slow ``tests/experiments/test_shipped_settings.py``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sb3_continuing import ContinuingSAC
from sb3_continuing.runs.config import load_run_config
from sb3_continuing.runs.driver import build_model
from sb3_continuing.runs.experiment import load_experiment, shipped_experiments
from sb3_continuing.runs.literal import ConfigError

PRESETS = ("paper", "authors_code")


def test_authors_code_preset_holds_every_authors_setting() -> None:
    kwargs = load_run_config("ContinuingReacher-noreset", preset="authors_code").model_kwargs()
    assert kwargs["critic_learning_rate"] == kwargs["ent_coef_learning_rate"] == 1e-3
    assert kwargs["learning_rate"] == 3e-4
    assert kwargs["learning_starts"] == 5000
    assert kwargs["policy_delay"] == 2
    assert kwargs["temperature_loss"] == "alpha"
    assert kwargs["adaptive_target_entropy"] is None  # on with the α̃-toggle
    assert kwargs["network_reset_scope"] == "agent"
    assert kwargs["reward_state_penalty"] is None  # τ₁ = τ
    assert kwargs["rnd_kwargs"] == {"reward_normalization": "std", "obs_warmup_steps": 50}
    assert kwargs["policy_kwargs"]["squash_log_std"] is True
    assert kwargs["policy_kwargs"]["layer_norm_affine"] is False
    assert kwargs["policy_kwargs"]["ortho_init"] is True
    paper = load_run_config("ContinuingReacher-noreset", preset="paper").model_kwargs()
    defaults = ("policy_delay", "temperature_loss", "adaptive_target_entropy", "rnd_kwargs")
    assert not set(defaults) & set(paper), "the paper preset keeps ContinuingSAC's defaults"


def test_the_preset_switches_the_adaptive_target_entropy_on_with_the_toggle_only() -> None:
    exp = load_experiment("alpha_toggle", "smoke", preset="authors_code")
    assert exp.preset == "authors_code"
    toggle = build_model(exp.run_config("reacher_toggle_alpha_tilde=0.02", 0))
    plain = build_model(exp.run_config("reacher_noreset", 0))
    assert isinstance(toggle, ContinuingSAC)
    assert isinstance(plain, ContinuingSAC)
    assert toggle.target_entropy_adapter is not None
    assert toggle.target_entropy == pytest.approx(0.65 * 2)  # Reacher: |A| = 2
    assert plain.target_entropy_adapter is None
    assert plain.target_entropy == -2.0
    assert toggle.policy_delay == plain.policy_delay == 2


def test_an_unknown_preset_names_the_file_and_the_accepted_ones() -> None:
    with pytest.raises(ConfigError, match="unknown preset 'author'; accepted: paper, "):
        load_experiment("alpha_toggle", "smoke", preset="author")


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("path", shipped_experiments(), ids=lambda p: p.stem)
def test_every_experiment_builds_under_both_presets(path: Path, preset: str) -> None:
    exp = load_experiment(path, "smoke", preset=preset)
    assert exp.preset == preset
    for setting in exp.settings:
        cfg = exp.run_config(setting.name, exp.seeds[0])
        assert cfg.preset == preset
        build_model(cfg).env.close()  # type: ignore[union-attr]


def test_sweep_preset_reaches_every_worker_and_names_the_study(tmp_path: Path) -> None:
    from sb3_continuing.cli.sweep import build_parser, spec_from_args
    from sb3_continuing.experiments.sweep import load_sweep_experiment

    conf = "zoo_configs/experiments/alpha_toggle.yml"
    args = ["-conf", conf, "--budget", "smoke", "--log-dir", str(tmp_path)]
    spec = spec_from_args(build_parser().parse_args([*args, "--preset", "authors_code"]))
    assert spec.preset == "authors_code"
    assert spec.study_name == "alpha_toggle-smoke-authors_code"
    exp = load_sweep_experiment(spec)  # what a worker process rebuilds from the spec
    assert exp.preset == "authors_code"
    assert exp.run_config(exp.settings[0].name, 0).hyperparams["policy_delay"] == 2
    default = spec_from_args(build_parser().parse_args(args))
    assert (default.preset, default.study_name) == (None, "alpha_toggle-smoke")
    assert load_sweep_experiment(default).preset == "paper_alpha_toggle"  # the file's own
