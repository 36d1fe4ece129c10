"""Configs as data: shipped files resolve to model keywords, bad files give one-line errors."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import yaml
from torch import nn

import wrappers
from sb3_continuing import ContinuingSAC
from sb3_continuing.runs.config import (
    ZOO_CONFIGS,
    RunConfig,
    load_run_config,
    parse_hyperparams_overrides,
)
from sb3_continuing.runs.experiment import (
    BUDGETS,
    OPTIONAL_BUDGETS,
    SWITCHES,
    load_experiment,
    shipped_experiments,
)
from sb3_continuing.runs.keywords import model_keywords, policy_for_space
from sb3_continuing.runs.literal import ConfigError, parse_literal, parse_policy_kwargs

# Model keywords that experiment switches map to but that ContinuingSAC does not take yet (the
# interventions are being written). A switch that resolves to any *other* unknown keyword fails
# here; once a keyword lands, test_pending_keywords_are_still_pending asks to remove it.
PENDING_KEYWORDS: set[str] = set()
# policy_kwargs of the normalized policies (sb3_continuing/sac/policies.py), pending until
# ContinuingSAC's "MlpPolicy" is that policy.
PENDING_POLICY_KEYWORDS: set[str] = set()
# Tasks named by experiment files that the task registry does not have yet.
PENDING_TASKS: set[str] = set()
TINY = {"policy_kwargs": {"net_arch": [32, 32]}, "buffer_size": 1000, "learning_starts": 50}


def _unknown_key(message: str) -> str:
    marker = "unknown policy_kwargs key '" if "policy_kwargs key" in message else "unknown key '"
    return message.split(marker)[1].split("'")[0]


# ------------------------------------------------------------------------ shipped files
@pytest.mark.parametrize("preset", ["paper", "authors_code", "paper_alpha_toggle"])
@pytest.mark.parametrize("algo", ["continuing_sac", "sac"])
def test_every_task_entry_resolves(algo: str, preset: str) -> None:
    path = ZOO_CONFIGS / f"{algo}.yml"
    data = yaml.safe_load(path.read_text())
    tasks = [k for k in data if k not in ("presets", "default") and not k.startswith("_")]
    assert tasks, "the file has task entries"
    known = set(wrappers.task_names())
    allowed = model_keywords(algo)
    for task in [*tasks, "ContinuingAnt-noreset"]:  # the last one falls back to `default`
        assert task in known, f"{path}: entry {task!r} is not a registered task"
        cfg = load_run_config(task, path, algo, preset=preset)
        assert set(cfg.model_kwargs()) <= allowed
        assert cfg.n_timesteps == 1_000_000


def test_paper_preset_values() -> None:
    """The paper's table (appendix) and the authors' code defaults, number by number."""
    paper = load_run_config("ContinuingReacher-noreset", preset="paper").model_kwargs()
    assert paper["policy_kwargs"] == {"net_arch": [256, 256], "activation_fn": nn.ReLU}
    expected = {
        "buffer_size": 1_000_000,
        "batch_size": 256,
        "gamma": 0.99,
        "learning_rate": 3e-4,
        "critic_learning_rate": 1e-4,
        "ent_coef_learning_rate": 1e-4,
        "tau": 0.005,
        "r_bar_step_size": 3e-4,
    }
    assert {k: paper[k] for k in expected} == expected
    authors = load_run_config("ContinuingReacher-noreset", preset="authors_code").model_kwargs()
    assert (authors["critic_learning_rate"], authors["ent_coef_learning_rate"]) == (1e-3, 1e-3)
    assert authors["learning_starts"] == 5000
    assert authors["learning_rate"] == 3e-4
    toggle = load_run_config("CorridorAnt-noreset", preset="paper_alpha_toggle").model_kwargs()
    assert toggle["ent_coef_learning_rate"] == 1e-3
    assert toggle["critic_learning_rate"] == 1e-4


def test_paper_preset_builds_the_papers_networks() -> None:
    cfg = load_run_config(
        "ContinuingReacher-noreset", preset="paper", hyperparams={"buffer_size": 1000}
    )
    kwargs = cfg.model_kwargs()
    model = ContinuingSAC(cfg.policy, wrappers.make_env(cfg.env), seed=0, **kwargs)
    linear = [m for m in model.critic.qf0 if isinstance(m, nn.Linear)]
    assert [m.out_features for m in linear] == [256, 256, 1]
    assert sum(isinstance(m, nn.ReLU) for m in model.critic.qf0) == 2
    assert model.batch_size == 256
    assert model.gamma == 0.99
    assert model.tau == 0.005


@pytest.mark.parametrize("path", shipped_experiments(), ids=lambda p: p.stem)
def test_every_experiment_resolves(path: Path) -> None:
    """Every (setting, seed) of every budget resolves to keywords ContinuingSAC / SAC accept."""
    known = set(wrappers.task_names())
    budgets = yaml.safe_load(path.read_text())["budget"]
    for budget in BUDGETS:
        if budget in OPTIONAL_BUDGETS and budget not in budgets:
            continue  # `medium` is defined by the central claims' files only
        exp = load_experiment(path, budget)
        assert exp.figure.startswith("fig:"), "names the paper's figure"
        assert len(exp.grid()) == len(exp.settings) * len(exp.seeds)
        if budget == "paper":
            assert len(exp.seeds) == 10
        for setting in exp.settings:
            assert setting.env in known | PENDING_TASKS, f"{path}: unknown task {setting.env}"
            if setting.env in PENDING_TASKS:
                continue
            try:
                cfg = exp.run_config(setting.name, exp.seeds[0])
            except ConfigError as exc:
                message = str(exc)
            else:
                message = ""
            if message:
                assert "key '" in message, message
                assert _unknown_key(message) in PENDING_KEYWORDS | PENDING_POLICY_KEYWORDS, message
                continue
            assert cfg.n_timesteps == exp.n_timesteps
            assert cfg.extra["setting"] == setting.name
            assert set(cfg.model_kwargs()) <= model_keywords(setting.algo)


def test_budget_scales_steps_and_seeds() -> None:
    path = ZOO_CONFIGS / "experiments" / "r_bar_variance_ReacherNoReset.yml"
    smoke, short, medium, paper = (load_experiment(path, b) for b in BUDGETS)
    assert (smoke.n_timesteps, len(smoke.seeds)) == (400, 1)
    assert (short.n_timesteps, len(short.seeds)) == (100_000, 5)
    assert (medium.n_timesteps, len(medium.seeds)) == (200_000, 5)
    assert (paper.n_timesteps, paper.seeds) == (1_000_000, list(range(10)))
    cfg = smoke.run_config("noreset", 0)
    assert cfg.hyperparams["policy_kwargs"] == {"net_arch": [32, 32], "activation_fn": "nn.ReLU"}
    assert cfg.hyperparams["learning_starts"] == 50
    assert paper.run_config("noreset", 3).hyperparams["learning_starts"] == 100


def test_grid_expands_to_the_product() -> None:
    exp = load_experiment(ZOO_CONFIGS / "experiments" / "no_reset_fixed_mu_sigma.yml")
    assert len(exp.settings) == 5 * 4
    names = {s.name for s in exp.settings}
    assert "fixed_fixed_mu=-0.5_fixed_sigma=0.3" in names
    s = exp.setting("fixed_fixed_mu=0_fixed_sigma=3")
    assert s.switches == {"fixed_mu": 0.0, "fixed_sigma": 3.0}


def test_pending_keywords_are_still_pending() -> None:
    landed = PENDING_KEYWORDS & set(inspect.signature(ContinuingSAC.__init__).parameters)
    assert not landed, f"remove {sorted(landed)} from PENDING_KEYWORDS: they are keywords now"
    used = {k for sw in SWITCHES.values() for k in sw.to_kwargs(1) if k != "policy_kwargs"}
    assert used >= PENDING_KEYWORDS, "every pending keyword is the target of a switch"
    # and every switch reaches a keyword that exists (or is pending)
    known = set(inspect.signature(ContinuingSAC.__init__).parameters) | PENDING_KEYWORDS
    assert used <= known, f"switches to unknown keywords: {sorted(used - known)}"
    policy = ContinuingSAC.policy_aliases["MlpPolicy"]
    landed_pk = PENDING_POLICY_KEYWORDS & set(inspect.signature(policy.__init__).parameters)
    assert not landed_pk, f"remove {sorted(landed_pk)} from PENDING_POLICY_KEYWORDS"


def test_round_trip_through_config_yml(tmp_path: Path) -> None:
    cfg = load_run_config(
        "ContinuingReacher-reset",
        hyperparams={"policy_kwargs": "dict(net_arch=[64], activation_fn=nn.Tanh)"},
        seed=7,
    )
    (tmp_path / "config.yml").write_text(yaml.safe_dump(cfg.to_dict()))
    again = RunConfig.from_dict(yaml.safe_load((tmp_path / "config.yml").read_text()))
    assert again.model_kwargs() == cfg.model_kwargs()
    assert again.model_kwargs()["policy_kwargs"]["activation_fn"] is nn.Tanh
    assert (again.seed, again.env, again.n_timesteps) == (7, "ContinuingReacher-reset", 1_000_000)


# -------------------------------------------------------------------------- no eval, ever
def test_policy_kwargs_string_is_parsed_as_literals() -> None:
    kwargs = parse_policy_kwargs(
        "dict(net_arch=dict(pi=[64, 64], qf=[400, 300]), activation_fn=th.nn.ELU,"
        " log_std_init=-2.5)"
    )
    assert kwargs == {
        "net_arch": {"pi": [64, 64], "qf": [400, 300]},
        "activation_fn": nn.ELU,
        "log_std_init": -2.5,
    }
    assert parse_policy_kwargs({"activation_fn": "nn.LeakyReLU", "net_arch": [8]}) == {
        "activation_fn": nn.LeakyReLU,
        "net_arch": [8],
    }


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('touch {witness}')",
        "dict(net_arch=[64], activation_fn=__import__('os').system('x'))",
        "dict(net_arch=[2**8])",
        "dict(f=lambda: 0)",
        "dict(net_arch=[64], activation_fn=nn.Module.__subclasses__)",
        "dict(**x)",
    ],
)
def test_code_in_policy_kwargs_is_refused(text: str, tmp_path: Path) -> None:
    witness = tmp_path / "pwned"  # what the first text would create, were it run
    text = text.replace("{witness}", str(witness))
    conf = tmp_path / "evil.yml"
    conf.write_text(yaml.safe_dump({"default": {"n_timesteps": 100, "policy_kwargs": text}}))
    with pytest.raises(ConfigError) as info:
        load_run_config("ContinuingReacher-noreset", conf)
    message = str(info.value)
    assert "\n" not in message
    assert str(conf) in message
    assert not witness.exists()


def test_python_tags_in_yaml_are_refused(tmp_path: Path) -> None:
    conf = tmp_path / "tag.yml"
    conf.write_text("default:\n  n_timesteps: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(ConfigError, match=r"tag\.yml:2:16: malformed YAML"):
        load_run_config("ContinuingReacher-noreset", conf)


def test_unknown_key_names_key_and_file(tmp_path: Path) -> None:
    conf = tmp_path / "typo.yml"
    conf.write_text("default:\n  n_timesteps: 100\n  leaning_rate: 0.001\n")
    with pytest.raises(ConfigError) as info:
        load_run_config("ContinuingReacher-noreset", conf)
    assert str(info.value) == (
        f"{conf}: default: unknown key 'leaning_rate' for algo 'continuing_sac' "
        "(did you mean 'learning_rate'?)"
    )


def test_unknown_policy_kwargs_key(tmp_path: Path) -> None:
    conf = tmp_path / "pk.yml"
    conf.write_text("default:\n  n_timesteps: 100\n  policy_kwargs: {net_arc: [32]}\n")
    with pytest.raises(ConfigError, match=r"unknown policy_kwargs key 'net_arc'.*'net_arch'"):
        load_run_config("ContinuingReacher-noreset", conf)


def test_unknown_experiment_key_and_switch(tmp_path: Path) -> None:
    bad = tmp_path / "exp.yml"
    bad.write_text("figure: fig:x\nn_timesteps: 10\nsettings: [{name: a, env: X}]\nseed: 3\n")
    with pytest.raises(ConfigError, match=rf"^{bad}: unknown key 'seed'; accepted: "):
        load_experiment(bad)
    bad.write_text(
        "figure: fig:x\nn_timesteps: 10\nsettings:\n"
        "  - {name: a, env: X, switches: {alpha_togle: true}}\n"
    )
    with pytest.raises(
        ConfigError, match=r"unknown switch 'alpha_togle' \(did you mean 'alpha_toggle'"
    ):
        load_experiment(bad)


def test_malformed_yaml_is_one_line_with_position(tmp_path: Path) -> None:
    conf = tmp_path / "broken.yml"
    conf.write_text("default:\n  n_timesteps: [100\n  policy: MlpPolicy\n")
    with pytest.raises(ConfigError) as info:
        load_run_config("ContinuingReacher-noreset", conf)
    message = str(info.value)
    assert message.startswith(f"{conf}:")
    assert "malformed YAML" in message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"r_bar_step_size": -1e-3}, "r_bar_step_size must be > 0, got -0.001"),
        ({"learning_rate": 0}, "learning_rate must be > 0"),
        ({"gamma": 1.5}, "gamma must be in (0, 1], got 1.5"),
        ({"batch_size": 12.5}, "batch_size must be an integer, got 12.5"),
        ({"learning_starts": "soon"}, "learning_starts must be a number, got 'soon'"),
        ({"learning_starts": -1}, "learning_starts must be >= 0"),
    ],
)
def test_out_of_range_values(override: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_run_config("ContinuingReacher-noreset", hyperparams=override)
    assert message in str(info.value)


def test_runner_keys_cannot_be_set(tmp_path: Path) -> None:
    conf = tmp_path / "seed.yml"
    conf.write_text("default:\n  n_timesteps: 100\n  seed: 3\n")
    with pytest.raises(ConfigError, match="key 'seed' is set by the runner"):
        load_run_config("ContinuingReacher-noreset", conf)


def test_hyperparams_overrides_are_literals() -> None:
    parsed = parse_hyperparams_overrides(
        ["learning_starts:50", "ent_coef:auto", "policy_kwargs:dict(activation_fn=nn.Tanh)"]
    )
    assert parsed == {
        "learning_starts": 50,
        "ent_coef": "auto",
        "policy_kwargs": {"activation_fn": "nn.Tanh"},
    }
    with pytest.raises(ConfigError, match="expected key:value"):
        parse_hyperparams_overrides(["learning_starts"])


def test_parse_literal_negative_and_names() -> None:
    assert parse_literal("[-1, +2.5, True, None, 'x']") == [-1, 2.5, True, None, "x"]
    with pytest.raises(ConfigError, match=r"unknown name 'nn\.Bogus'"):
        parse_literal("dict(activation_fn=nn.Bogus)")


def test_sac_entry_has_no_continuing_keywords(tmp_path: Path) -> None:
    conf = tmp_path / "sac.yml"
    conf.write_text("default:\n  n_timesteps: 100\n  r_bar_step_size: 0.001\n")
    with pytest.raises(ConfigError, match="unknown key 'r_bar_step_size' for algo 'sac'"):
        load_run_config("ContinuingReacher-noreset", conf, "sac")
    ok = load_run_config("ContinuingHopper-reset", algo="sac", hyperparams=TINY)
    assert "log_interval_steps" not in ok.model_kwargs()  # goes to the metrics callback
    assert ok.hyperparams["log_interval_steps"] == 1000


def test_policy_follows_the_observation_space() -> None:
    """rl-zoo's choice: Dict -> MultiInputPolicy, an image Box -> CnnPolicy, else MlpPolicy."""
    from gymnasium import spaces

    vector = spaces.Box(-1.0, 1.0, (4,))
    image = spaces.Box(0, 255, (64, 64, 3), dtype="uint8")
    both = spaces.Dict({"image": image, "proprio": vector})
    assert [policy_for_space(p, both) for p in ("MlpPolicy", "CnnPolicy")] == 2 * [
        "MultiInputPolicy"
    ]
    assert policy_for_space("MlpPolicy", image) == "CnnPolicy"
    assert policy_for_space("MultiInputPolicy", vector) == "MlpPolicy"
    assert policy_for_space("MlpPolicy", vector) == "MlpPolicy"
    assert policy_for_space("my_pkg.Policy", both) == "my_pkg.Policy"  # not one of SB3's names


def test_misspelled_model_keyword_gets_a_suggestion() -> None:
    env = wrappers.make_env("ContinuingReacher-noreset")
    with pytest.raises(TypeError) as err:
        ContinuingSAC("MlpPolicy", env, r_bar_stepsize=1e-3)
    assert str(err.value) == (
        "ContinuingSAC got an unexpected keyword argument 'r_bar_stepsize' "
        "(did you mean 'r_bar_step_size'?)"
    )
    with pytest.raises(TypeError, match=r"'zzz'$"):  # nothing close: no hint
        ContinuingSAC("MlpPolicy", env, zzz=1)


def test_the_medium_budget_is_the_central_claims_and_refused_elsewhere() -> None:
    budgets = {
        p.stem: (e.n_timesteps, len(e.seeds))
        for p in shipped_experiments()
        if p.stem
        in (
            "r_bar_variance_ReacherNoReset",
            "alpha_toggle",
            "norms_critic",
            "combined_final",
            "penalties",
        )
        for e in [load_experiment(p, "medium")]
    }
    assert budgets == {
        "r_bar_variance_ReacherNoReset": (200_000, 5),
        "alpha_toggle": (200_000, 5),
        "norms_critic": (200_000, 5),
        "combined_final": (200_000, 5),
        "penalties": (100_000, 3),
    }
    with pytest.raises(ConfigError) as error:
        load_experiment("sparse_tasks", "medium")
    assert str(error.value).endswith(
        "sparse_tasks.yml: no budget 'medium' in this file; its budgets: smoke, short, paper"
    )
