"""Experiment files: the paper's figures as settings, seeds and budgets, and their switches.

An experiment file (``zoo_configs/experiments/*.yml``, one per figure of the paper, see
:func:`load_experiment`) names its curves by **switches** (:data:`SWITCHES`), each the model
keyword it sets; a setting resolves into a :class:`~sb3_continuing.runs.config.RunConfig`
through the hyper-parameter file it names.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_continuing.common.suggest import did_you_mean
from sb3_continuing.runs.config import (
    ZOO_CONFIGS,
    RunConfig,
    deep_merge,
    default_conf_file,
    load_run_config,
    load_yaml,
    shipped_path,
)
from sb3_continuing.runs.keywords import ALGOS, check_number
from sb3_continuing.runs.literal import ConfigError, require_mapping

EXPERIMENTS_DIR = ZOO_CONFIGS / "experiments"

BUDGETS: tuple[str, ...] = ("smoke", "short", "medium", "paper")
#: budgets an experiment file may leave out (the others fall back on the file's top level)
OPTIONAL_BUDGETS: tuple[str, ...] = ("medium",)


# ------------------------------------------------------------------------------ switches
@dataclass(frozen=True)
class Switch:
    """One experiment switch: its name in experiment files is the model keyword it sets.

    :param doc: what it does.
    :param to_kwargs: ``value -> patch`` laid on the model keywords (nested ``policy_kwargs``
        are merged).
    :param tag: the name a setting records the switch under (its grid suffix in setting names
        and labels, ``extra.switches`` of ``config.yml``, what the plots' ``--x`` reads): the
        switch's name before switch names were the keywords (``c_int`` for ``rnd_coef``), so
        that run folders, results and plots made before keep their names and a sweep resumes
        them. Empty: the switch's name. A tag other than the name is also accepted in
        experiment files, with a :class:`SwitchRenamedWarning`.
    """

    doc: str
    to_kwargs: Callable[[Any], dict[str, Any]]
    tag: str = ""


class SwitchRenamedWarning(FutureWarning):
    """An experiment file names a switch by its old name (``c_int``: now ``rnd_coef``).

    A :class:`FutureWarning`, so that the command line shows it (Python hides
    :class:`DeprecationWarning` outside ``__main__``); given once per old name and process.
    """


def _kw(name: str) -> Callable[[Any], dict[str, Any]]:
    return lambda v: {name: v}


def _pkw(name: str) -> Callable[[Any], dict[str, Any]]:
    return lambda v: {"policy_kwargs": {name: v}}


#: The one place where experiment switches meet model keywords. A switch is named by the
#: keyword it sets (``policy_kwargs`` entries by their key), so experiment files, the tuner and
#: ``ContinuingSAC`` spell it alike; ``tag`` keeps the old name of the switches that had another
#: (``tests/runs/test_config.py`` checks every shipped file against
#: :class:`~sb3_continuing.ContinuingSAC`'s signature).
SWITCHES: dict[str, Switch] = {
    # SAC / continuing SAC hyper-parameters that figures sweep
    "gamma": Switch("discount rate γ", _kw("gamma")),
    "r_bar_step_size": Switch("average-reward step size α_R̄", _kw("r_bar_step_size")),
    "r_bar_estimator": Switch("'ema' (paper) or 'td' (value-based)", _kw("r_bar_estimator")),
    "target_entropy": Switch("target entropy H̄ (a number)", _kw("target_entropy")),
    "ent_coef_learning_rate": Switch("temperature step size", _kw("ent_coef_learning_rate")),
    # interventions (paper sections 4-5, appendix)
    "net_norm": Switch("'layer' (layer norm) or 'pnorm' in the critic", _pkw("net_norm")),
    "norm_actor": Switch("also normalize the actor (else critic only)", _pkw("norm_actor")),
    "alpha_toggle": Switch("α̃-toggle on/off", _kw("alpha_toggle")),
    "alpha_tilde": Switch("the fixed temperature α̃ of the toggle", _kw("alpha_tilde")),
    "alpha_toggle_period": Switch(
        "steps per period of the α̃-toggle", _kw("alpha_toggle_period"), "toggle_period"
    ),
    "q_scaled_objective": Switch("policy objective Q/η_Q − α̂ log π/|A|", _kw("q_scaled_objective")),
    "reward_action_penalty": Switch(
        "τ of the reward action penalty −τ‖a‖²", _kw("reward_action_penalty"), "reward_penalty"
    ),
    "policy_action_penalty": Switch(
        "λ of the policy action penalty λ‖a‖₂", _kw("policy_action_penalty"), "policy_penalty"
    ),
    "rnd_coef": Switch("RND on, with intrinsic reward coefficient c_int", _kw("rnd_coef"), "c_int"),
    "network_reset_interval": Switch(
        "re-initialize actor and critics every N steps",
        _kw("network_reset_interval"),
        "network_reset_period",
    ),
    "network_reset_variant": Switch(
        "'keep_alpha', 'alpha' or 'target_entropy'", _kw("network_reset_variant")
    ),
    # diagnostics of section 4
    "policy_objective": Switch(
        "'sac', 'no_entropy' (drop −α log π) or 'entropy_only' (J^H = −α^s log π)",
        _kw("policy_objective"),
    ),
    "critic_mode": Switch(
        "'learned', 'fixed' (never trained) or 'reinitialized' (every step)", _kw("critic_mode")
    ),
    "mu_tilde": Switch(
        "act with a = tanh(x), x ~ N(μ̃, σ̃): the fixed mean μ̃", _kw("mu_tilde"), "fixed_mu"
    ),
    "sigma_tilde": Switch("the fixed standard deviation σ̃", _kw("sigma_tilde"), "fixed_sigma"),
    # the authors' code (docs/interventions.md, "The authors' code")
    "adaptive_target_entropy": Switch(
        "the authors' adaptive target entropy (None: with the α̃-toggle)",
        _kw("adaptive_target_entropy"),
    ),
    "policy_delay": Switch(
        "actor and temperature learn on every N-th gradient step, N times in a row",
        _kw("policy_delay"),
    ),
}
#: Old switch names (the tags that differ from the name) -> the switch's name now.
RENAMED_SWITCHES: dict[str, str] = {
    sw.tag: name for name, sw in SWITCHES.items() if sw.tag and sw.tag != name
}
_WARNED: set[str] = set()


def switch_tag(name: str) -> str:
    """The name a setting records switch ``name`` under (:attr:`Switch.tag`, else the name)."""
    return SWITCHES[name].tag or name


def _switch_name(name: str, where: str) -> str:
    """The switch of ``name`` (a switch's name or its old name), or a one-line ConfigError."""
    if name in SWITCHES:
        return name
    if name in RENAMED_SWITCHES:
        return RENAMED_SWITCHES[name]
    hint = did_you_mean(name, SWITCHES)
    raise ConfigError(
        f"{where}: unknown switch {name!r}{hint}; accepted: {', '.join(sorted(SWITCHES))}"
    )


def _one_per_switch(switches: Mapping[str, Any], where: str) -> dict[str, str]:
    """``{given name: switch name}``; a switch given under both its names is a ConfigError."""
    seen: dict[str, str] = {}
    for given in switches:
        name = _switch_name(str(given), where)
        if name in seen:
            raise ConfigError(
                f"{where}: {seen[name]!r} and {given!r} are the same switch "
                f"({switch_tag(name)!r} is its old name); give it once, as {name!r}"
            )
        seen[name] = str(given)
    return {given: name for name, given in seen.items()}


def read_switches(switches: Mapping[str, Any], where: str) -> dict[str, Any]:
    """An experiment file's ``{switch: value}`` as a setting records it (keys: the switches'
    :attr:`~Switch.tag`). An old name (:data:`RENAMED_SWITCHES`) is accepted with a one-line
    :class:`SwitchRenamedWarning` (once per name).

    >>> read_switches({"rnd_coef": 1.0, "alpha_tilde": 0.02}, "file.yml")
    {'c_int': 1.0, 'alpha_tilde': 0.02}

    :param switches: the mapping as written (``switches:``, or ``grid:`` keys).
    :param where: file and entry, for messages.
    :raises ConfigError: for an unknown switch, or one given under its old and new name.
    """
    names = _one_per_switch(switches, where)
    for given, name in names.items():
        if given != name and given not in _WARNED:
            _WARNED.add(given)
            warnings.warn(
                f"{where}: switch {given!r} is now named {name!r} (the model keyword it sets); "
                f"the old name still works",
                SwitchRenamedWarning,
                stacklevel=2,
            )
    return {switch_tag(names[str(k)]): v for k, v in switches.items()}


def switch_kwargs(switches: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Model keyword patch of a ``{switch: value}`` mapping (a switch's name or its tag).

    >>> switch_kwargs({"rnd_coef": 3.0, "net_norm": "layer"}, "tune")
    {'rnd_coef': 3.0, 'policy_kwargs': {'net_norm': 'layer'}}
    """
    names = _one_per_switch(switches, where)
    patch: dict[str, Any] = {}
    for given, value in switches.items():
        patch = deep_merge(patch, SWITCHES[names[str(given)]].to_kwargs(value))
    return patch


# ------------------------------------------------------------------------------ experiments
@dataclass
class Setting:
    """One curve of a figure: algorithm, task, switches and extra hyper-parameters.

    ``switches`` are keyed by each switch's :attr:`Switch.tag` (what ``config.yml`` records).
    """

    name: str
    algo: str
    env: str
    switches: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    label: str = ""


@dataclass
class Experiment:
    """A figure of the paper at one budget: its settings, seeds and steps.

    :param name: file stem.
    :param path: the experiment file.
    :param figure: the paper's figure label.
    :param settings: one per curve (grids already expanded).
    :param seeds: seeds of every setting.
    :param n_timesteps: steps per run.
    :param conf: hyper-parameter file per algo.
    :param preset: preset of every run.
    :param budget: the budget name.
    :param budget_hyperparams: overrides of the budget (tiny networks for ``smoke``...).
    :param plot: how to plot it (``kind``, ``metric``, ``x``...).
    """

    name: str
    path: str
    figure: str
    settings: list[Setting]
    seeds: list[int]
    n_timesteps: int
    conf: dict[str, str]
    preset: str | None
    budget: str
    budget_hyperparams: dict[str, Any] = field(default_factory=dict)
    plot: dict[str, Any] = field(default_factory=dict)
    description: str = ""

    def setting(self, name: str) -> Setting:
        for s in self.settings:
            if s.name == name:
                return s
        raise ConfigError(f"{self.path}: no setting {name!r}")

    def grid(self) -> list[tuple[str, int]]:
        """Every ``(setting name, seed)`` pair, the sweep's grid."""
        return [(s.name, seed) for s in self.settings for seed in self.seeds]

    def run_config(self, setting_name: str, seed: int) -> RunConfig:
        """The resolved :class:`RunConfig` of one ``(setting, seed)``."""
        s = self.setting(setting_name)
        where = f"{self.path}: settings.{s.name}"
        patch = deep_merge(switch_kwargs(s.switches, where), s.hyperparams)
        patch = deep_merge(patch, self.budget_hyperparams)
        conf = self.conf.get(s.algo) or str(default_conf_file(s.algo))
        return load_run_config(
            s.env,
            conf,
            s.algo,
            preset=self.preset,
            hyperparams=patch,
            n_timesteps=self.n_timesteps,
            seed=seed,
            overrides_where=where,
            extra={
                "experiment": self.name,
                "figure": self.figure,
                "setting": s.name,
                "label": s.label or s.name,
                "switches": s.switches,
                "budget": self.budget,
            },
        )


_EXPERIMENT_KEYS = frozenset(
    {
        "figure",
        "description",
        "conf",
        "preset",
        "seeds",
        "n_timesteps",
        "budget",
        "settings",
        "plot",
    }
)
_SETTING_KEYS = frozenset({"name", "label", "algo", "env", "switches", "hyperparams", "grid"})
_BUDGET_KEYS = frozenset({"n_timesteps", "seeds", "hyperparams"})


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def load_experiment(
    path: str | Path, budget: str = "paper", preset: str | None = None
) -> Experiment:
    """Read an experiment file at a budget.

    An experiment file has ``figure`` (the paper's label), ``description``, ``conf`` (a
    hyper-parameter file, or ``{algo: file}``, relative to ``zoo_configs/``), ``preset``,
    ``seeds`` (a count or a list), ``n_timesteps``, ``budget`` (``smoke``/``short``/
    ``medium``/``paper``, each ``{n_timesteps, seeds, hyperparams}`` overriding the top
    level), ``plot`` and ``settings``: a list of ``{name, label, algo, env, switches,
    hyperparams, grid}`` where ``grid: {switch: [values]}`` expands one entry into the product
    of its values (named ``name_switch=value``).

    :param path: the file (a bare stem is looked up in ``zoo_configs/experiments``).
    :param budget: ``smoke``, ``short``, ``medium`` (only in the files that define it: the
        central claims' 200,000 × 5 or 100,000 × 3) or ``paper``.
    :param preset: replaces the file's ``preset`` for every run (``paper``, ``authors_code``...:
        a figure under the paper's text or the authors' code).
    :raises ConfigError: naming the file and key of any problem.
    """
    path = shipped_path(path)
    if not path.exists() and not path.suffix and (EXPERIMENTS_DIR / f"{path}.yml").exists():
        path = EXPERIMENTS_DIR / f"{path}.yml"
    where = str(path)
    if budget not in BUDGETS:
        raise ConfigError(f"unknown budget {budget!r}; accepted: {', '.join(BUDGETS)}")
    data = require_mapping(load_yaml(path), where)
    for key in data:
        if key not in _EXPERIMENT_KEYS and not key.startswith("_"):
            raise ConfigError(
                f"{where}: unknown key {key!r}; accepted: {', '.join(sorted(_EXPERIMENT_KEYS))}"
            )
    budgets = require_mapping(data.get("budget"), f"{where}: budget")
    for name, values in budgets.items():
        if name not in BUDGETS:
            raise ConfigError(f"{where}: unknown budget {name!r}; accepted: {', '.join(BUDGETS)}")
        for key in require_mapping(values, f"{where}: budget.{name}"):
            if key not in _BUDGET_KEYS:
                raise ConfigError(
                    f"{where}: unknown key {key!r} in budget.{name}; "
                    f"accepted: {', '.join(sorted(_BUDGET_KEYS))}"
                )
    if budget in OPTIONAL_BUDGETS and budget not in budgets:
        raise ConfigError(
            f"{where}: no budget {budget!r} in this file; its budgets: "
            f"{', '.join(b for b in BUDGETS if b in budgets or b not in OPTIONAL_BUDGETS)}"
        )
    chosen = require_mapping(budgets.get(budget), f"{where}: budget.{budget}")
    seeds_value = chosen.get("seeds", data.get("seeds", 10))
    if isinstance(seeds_value, int) and not isinstance(seeds_value, bool) and seeds_value > 0:
        seeds = list(range(seeds_value))
    elif isinstance(seeds_value, list) and all(isinstance(s, int) for s in seeds_value):
        seeds = list(seeds_value)
    else:
        raise ConfigError(f"{where}: seeds must be a positive count or a list of ints")
    if "n_timesteps" not in chosen and "n_timesteps" not in data:
        raise ConfigError(f"{where}: no n_timesteps (top level or budget.{budget})")
    steps_value = chosen.get("n_timesteps", data.get("n_timesteps"))
    steps = int(check_number("n_timesteps", steps_value, where))
    if steps <= 0:
        raise ConfigError(f"{where}: n_timesteps must be > 0, got {steps}")
    conf_value = data.get("conf", {})
    if isinstance(conf_value, str):
        conf_map = {a: conf_value for a in ALGOS}
    else:
        conf_map = {
            str(k): str(v) for k, v in require_mapping(conf_value, f"{where}: conf").items()
        }
    conf_paths = {}
    for algo, file in conf_map.items():
        p = Path(file)
        conf_paths[algo] = str(p if p.is_absolute() or p.exists() else ZOO_CONFIGS / p)
    raw_settings = data.get("settings")
    if not isinstance(raw_settings, list) or not raw_settings:
        raise ConfigError(f"{where}: settings must be a non-empty list")
    settings: list[Setting] = []
    for i, raw in enumerate(raw_settings):
        s_where = f"{where}: settings[{i}]"
        raw = require_mapping(raw, s_where)
        for key in raw:
            if key not in _SETTING_KEYS:
                raise ConfigError(
                    f"{s_where}: unknown key {key!r}; accepted: {', '.join(sorted(_SETTING_KEYS))}"
                )
        for key in ("name", "env"):
            if key not in raw:
                raise ConfigError(f"{s_where}: missing key {key!r}")
        algo = str(raw.get("algo", "continuing_sac"))
        if algo not in ALGOS:
            raise ConfigError(f"{s_where}: unknown algo {algo!r}; accepted: {', '.join(ALGOS)}")
        raw_switches = require_mapping(raw.get("switches"), f"{s_where}.switches")
        switches = read_switches(raw_switches, s_where)
        switch_kwargs(switches, s_where)
        raw_grid = require_mapping(raw.get("grid"), f"{s_where}.grid")
        grid = read_switches(raw_grid, f"{s_where}.grid")
        switch_kwargs({k: None for k in grid}, f"{s_where}.grid")
        combos: list[dict[str, Any]] = [{}]
        for given, (key, values) in zip(raw_grid, grid.items(), strict=True):
            if not isinstance(values, list) or not values:
                raise ConfigError(f"{s_where}.grid.{given}: expected a non-empty list of values")
            combos = [{**c, key: v} for c in combos for v in values]
        for combo in combos:
            suffix = "".join(f"_{k}={_fmt(v)}" for k, v in combo.items())
            label = str(raw.get("label", raw["name"]))
            settings.append(
                Setting(
                    name=f"{raw['name']}{suffix}",
                    algo=algo,
                    env=str(raw["env"]),
                    switches={**switches, **combo},
                    hyperparams=require_mapping(raw.get("hyperparams"), f"{s_where}.hyperparams"),
                    label=label + "".join(f", {k}={_fmt(v)}" for k, v in combo.items()),
                )
            )
    if preset is not None:
        for algo in sorted({s.algo for s in settings}):
            conf = conf_paths.get(algo) or str(default_conf_file(algo))
            known = require_mapping(load_yaml(conf), conf).get("presets") or {}
            if preset not in known:
                raise ConfigError(
                    f"{conf}: unknown preset {preset!r}; accepted: {', '.join(known) or 'none'}"
                )
    names = [s.name for s in settings]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ConfigError(f"{where}: duplicate setting names {sorted(dup)}")
    exp = Experiment(
        name=path.stem,
        path=where,
        figure=str(data.get("figure", "")),
        settings=settings,
        seeds=seeds,
        n_timesteps=steps,
        conf=conf_paths,
        preset=preset if preset is not None else data.get("preset"),
        budget=budget,
        budget_hyperparams=require_mapping(chosen.get("hyperparams"), f"{where}: budget.{budget}"),
        plot=require_mapping(data.get("plot"), f"{where}: plot"),
        description=str(data.get("description", "")),
    )
    return exp


def shipped_experiments() -> list[Path]:
    """Every experiment file under ``zoo_configs/experiments``."""
    return sorted(EXPERIMENTS_DIR.glob("*.yml"))
