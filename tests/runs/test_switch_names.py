"""Experiment switches are named by the model keywords they set; the old names still load.

A run folder records its switches (``extra.switches`` of ``config.yml``) under each switch's
tag, the name it had before (``c_int`` for ``rnd_coef``), so that folders written before the
rename keep their names and a sweep resumes them.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
import yaml

from sb3_continuing.experiments.trials import resume_folder
from sb3_continuing.runs import experiment
from sb3_continuing.runs.config import ZOO_CONFIGS, RunConfig
from sb3_continuing.runs.driver import load_run_dir_config, run_experiment
from sb3_continuing.runs.experiment import (
    RENAMED_SWITCHES,
    SWITCHES,
    SwitchRenamedWarning,
    load_experiment,
    switch_kwargs,
)
from sb3_continuing.runs.literal import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SMOKE = {
    "n_timesteps": 120,
    "seeds": 1,
    "hyperparams": {
        "learning_starts": 50,
        "batch_size": 16,
        "buffer_size": 500,
        "log_interval_steps": 60,
        "policy_kwargs": {"net_arch": [16]},
    },
}


def _experiment(tmp_path: Path, settings: list[dict], name: str = "exp") -> Path:
    path = tmp_path / f"{name}.yml"
    data = {
        "figure": "fig:x",
        "conf": "continuing_sac.yml",
        "preset": "paper",
        "n_timesteps": 1000,
        "budget": {"smoke": SMOKE},
        "settings": settings,
    }
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(autouse=True)
def _fresh_notices(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(experiment, "_WARNED", set())


def test_switch_names_are_the_keywords_they_set() -> None:
    for name, switch in SWITCHES.items():
        patch = switch.to_kwargs(1)
        assert name in (patch.get("policy_kwargs") or patch), name
    assert RENAMED_SWITCHES == {
        "toggle_period": "alpha_toggle_period",
        "reward_penalty": "reward_action_penalty",
        "policy_penalty": "policy_action_penalty",
        "c_int": "rnd_coef",
        "network_reset_period": "network_reset_interval",
        "fixed_mu": "mu_tilde",
        "fixed_sigma": "sigma_tilde",
    }


def test_new_name_loads_without_a_notice(tmp_path: Path) -> None:
    path = _experiment(
        tmp_path, [{"name": "rnd", "env": "ContinuingReacher-noreset", "grid": {"rnd_coef": [3]}}]
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exp = load_experiment(path, "smoke")
    (setting,) = exp.settings
    # the setting keeps the name, label and record it had under the old switch name
    assert (setting.name, setting.label, setting.switches) == (
        "rnd_c_int=3",
        "rnd, c_int=3",
        {"c_int": 3},
    )
    assert exp.run_config(setting.name, 0).hyperparams["rnd_coef"] == 3


def test_old_name_is_accepted_with_one_notice_per_name(tmp_path: Path) -> None:
    settings = [
        {"name": "rnd", "env": "ContinuingReacher-noreset", "grid": {"c_int": [3]}},
        {
            "name": "toggle",
            "env": "ContinuingReacher-noreset",
            "switches": {"alpha_toggle": True, "toggle_period": 50, "c_int": 1.0},
        },
    ]
    old = _experiment(tmp_path, settings, "old")
    with pytest.warns(SwitchRenamedWarning) as caught:
        exp = load_experiment(old, "smoke")
    messages = [str(w.message) for w in caught]
    assert len(messages) == 2, messages  # c_int once although two settings use it
    assert any("switch 'c_int' is now named 'rnd_coef'" in m for m in messages)
    assert any("switch 'toggle_period' is now named 'alpha_toggle_period'" in m for m in messages)
    assert all("\n" not in m and str(old) in m for m in messages)
    assert issubclass(SwitchRenamedWarning, FutureWarning)  # shown on the command line
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_experiment(old, "smoke")  # the same names again: no second notice
    new_settings = [
        {"name": "rnd", "env": "ContinuingReacher-noreset", "grid": {"rnd_coef": [3]}},
        {
            "name": "toggle",
            "env": "ContinuingReacher-noreset",
            "switches": {"alpha_toggle": True, "alpha_toggle_period": 50, "rnd_coef": 1.0},
        },
    ]
    new = load_experiment(_experiment(tmp_path, new_settings, "new"), "smoke")
    for a, b in zip(exp.settings, new.settings, strict=True):
        assert (a.name, a.label, a.switches) == (b.name, b.label, b.switches)
        config_a = exp.run_config(a.name, 0).to_dict()
        config_b = new.run_config(b.name, 0).to_dict()
        assert config_a["hyperparams"] == config_b["hyperparams"]
        assert config_a["extra"] == {**config_b["extra"], "experiment": "old"}
    assert exp.run_config("toggle", 0).hyperparams["alpha_toggle_period"] == 50


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        (
            {"switches": {"c_int": 1.0, "rnd_coef": 1.0}},
            "'c_int' and 'rnd_coef' are the same switch ('c_int' is its old name); "
            "give it once, as 'rnd_coef'",
        ),
        (
            {"grid": {"fixed_mu": [0.0], "mu_tilde": [1.0]}},
            "'fixed_mu' and 'mu_tilde' are the same switch",
        ),
    ],
)
def test_old_and_new_name_at_once_is_refused(tmp_path: Path, entry: dict, message: str) -> None:
    path = _experiment(tmp_path, [{"name": "x", "env": "ContinuingReacher-noreset", **entry}])
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")) as err:
        load_experiment(path, "smoke")
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="are the same switch"):
        switch_kwargs({"reward_penalty": 0.1, "reward_action_penalty": 0.1}, "tune")


def test_unknown_switch_suggests_the_new_name(tmp_path: Path) -> None:
    path = _experiment(
        tmp_path, [{"name": "x", "env": "ContinuingReacher-noreset", "switches": {"rnd_coeff": 1}}]
    )
    with pytest.raises(
        ConfigError, match=r"unknown switch 'rnd_coeff' \(did you mean 'rnd_coef'\?\)"
    ):
        load_experiment(path, "smoke")


def test_a_run_folder_written_with_the_old_names_resumes(tmp_path: Path) -> None:
    old = [{"name": "rnd", "env": "ContinuingReacher-noreset", "grid": {"c_int": [0.5]}}]
    with pytest.warns(SwitchRenamedWarning):
        before = load_experiment(_experiment(tmp_path, old, "old"), "smoke")
    folder = tmp_path / "sweep" / "rnd_c_int=0.5" / "seed_0"
    run_experiment(
        before.run_config("rnd_c_int=0.5", 0), run_dir=folder, checkpoint_interval_steps=60
    )
    saved = yaml.safe_load((folder / "config.yml").read_text())
    assert saved["extra"]["switches"] == {"c_int": 0.5}  # what folders from before record
    new = [{"name": "rnd", "env": "ContinuingReacher-noreset", "grid": {"rnd_coef": [0.5]}}]
    after = load_experiment(_experiment(tmp_path, new, "old"), "smoke")  # the file, renamed
    (setting,) = after.settings
    assert setting.name == "rnd_c_int=0.5"  # the same run folder
    assert resume_folder(folder, after.run_config(setting.name, 0), True, 5.0) == folder
    other = [{**new[0], "grid": {"rnd_coef": [0.6]}}]
    changed = load_experiment(_experiment(tmp_path, other, "old"), "smoke")
    config = changed.run_config(changed.settings[0].name, 0)
    assert resume_folder(folder, config, True, 5.0) is None  # another config starts afresh


RESULT = ROOT / "results/combined_final-short-authors_code/ContinuingReacher_rnd_c_int=3/seed_0"


@pytest.mark.skipif(not (RESULT / "config.yml").is_file(), reason="no committed results here")
def test_a_committed_run_folder_is_the_same_config_as_the_renamed_file() -> None:
    saved = yaml.safe_load((RESULT / "config.yml").read_text())
    saved["source"] = str(ZOO_CONFIGS / "continuing_sac.yml")  # written from another checkout
    exp = load_experiment("combined_final", "short", preset="authors_code")
    config = exp.run_config(saved["extra"]["setting"], saved["seed"])
    assert RunConfig.from_dict(saved).to_dict() == config.to_dict()  # resume_folder's comparison
    assert load_run_dir_config(RESULT).extra["switches"] == {"c_int": 3.0}
