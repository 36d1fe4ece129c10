"""The paper's settings have one source, ``PAPER_SETTINGS``; the YAML presets, the experiment
switches and the shipped experiment files are checked against it.

``PAPER_SETTINGS`` (``sb3_continuing/interventions/hooks.py``) holds the paper's values by model
keyword. The switch table cannot hold values (a switch sets whatever a file gives it) and is
named by the same keywords, so every paper setting is written as switches as it stands. The
YAML presets are data the configs load (rl-zoo's format, shipped as files and edited by users),
so they keep their values and these tests fail when one departs from the table.
"""

from __future__ import annotations

from typing import Any

import pytest

from sb3_continuing import PAPER_SETTINGS
from sb3_continuing.runs.config import ZOO_CONFIGS, load_yaml
from sb3_continuing.runs.experiment import (
    SWITCHES,
    load_experiment,
    shipped_experiments,
    switch_kwargs,
)

TOGGLE = PAPER_SETTINGS["alpha_toggle"]


def _as_switches(setting: dict[str, Any]) -> dict[str, Any]:
    flat = {k: v for k, v in setting.items() if k != "policy_kwargs"}
    return {**flat, **setting.get("policy_kwargs", {})}


@pytest.mark.parametrize("name", list(PAPER_SETTINGS))
def test_every_paper_setting_is_written_as_switches_of_the_same_names(name: str) -> None:
    switches = _as_switches(PAPER_SETTINGS[name])
    assert set(switches) <= set(SWITCHES), f"{name}: no switch for {set(switches) - set(SWITCHES)}"
    assert switch_kwargs(switches, name) == PAPER_SETTINGS[name]


def test_the_alpha_toggle_preset_is_the_paper_preset_with_the_tables_step_size() -> None:
    presets = load_yaml(ZOO_CONFIGS / "continuing_sac.yml")["presets"]
    assert presets["paper_alpha_toggle"] == {
        **presets["paper"],
        "ent_coef_learning_rate": TOGGLE["ent_coef_learning_rate"],
    }
    assert (
        PAPER_SETTINGS["alpha_toggle_ln"]["ent_coef_learning_rate"]
        == (TOGGLE["ent_coef_learning_rate"])
    )
    # SB3's SAC has one learning rate: its α̃-toggle preset is its paper preset
    sac = load_yaml(ZOO_CONFIGS / "sac.yml")["presets"]
    assert sac["paper_alpha_toggle"] == sac["paper"]


def test_shipped_alpha_toggle_runs_use_the_tables_values() -> None:
    checked = 0
    for path in shipped_experiments():
        exp = load_experiment(path, "paper")
        for setting in exp.settings:
            if not setting.switches.get("alpha_toggle"):
                continue
            hyper = exp.run_config(setting.name, 0).hyperparams
            where = f"{path.name}: {setting.name}"
            if exp.preset == "paper_alpha_toggle":
                assert hyper["ent_coef_learning_rate"] == TOGGLE["ent_coef_learning_rate"], where
            prefix = setting.name.split("_alpha_tilde=")[0]
            swept = {
                s.switches.get("alpha_tilde")
                for s in exp.settings
                if s.name.split("_alpha_tilde=")[0] == prefix
            }
            if "alpha_tilde" in setting.name:  # a grid over α̃ includes the paper's
                assert TOGGLE["alpha_tilde"] in swept, where
            else:
                assert hyper["alpha_tilde"] == TOGGLE["alpha_tilde"], where
            norm = hyper.get("policy_kwargs", {})
            if norm.get("net_norm") == "layer":  # α̃-toggle-LN: layer norm in actor and critic
                assert {k: norm[k] for k in ("net_norm", "norm_actor")} == (
                    PAPER_SETTINGS["alpha_toggle_ln"]["policy_kwargs"]
                ), where
            checked += 1
    assert checked > 10
