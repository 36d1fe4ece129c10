"""The keywords of a population: which of ContinuingSAC's may differ per agent, which may be
shared, and the check that refuses the rest (:func:`check_population_keywords`)."""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

from sb3_continuing.sac.continuing_sac import ContinuingSAC

__all__ = ["PER_AGENT_KEYWORDS", "SHARED_KEYWORDS", "check_population_keywords"]

#: Keywords of ``ContinuingSAC`` that may take one value per agent (``per_agent``).
PER_AGENT_KEYWORDS: tuple[str, ...] = (
    "reward_action_penalty",
    "reward_state_penalty",
    "policy_action_penalty",
    "alpha_tilde",
    "r_bar_step_size",
    "learning_rate",
    "critic_learning_rate",
    "ent_coef_learning_rate",
    "target_entropy",
    "rnd_coef",
)

#: Shared keywords that may differ from ``ContinuingSAC``'s defaults; every other keyword
#: must keep its default (the population refuses it with a one-line error).
SHARED_KEYWORDS: tuple[str, ...] = (
    *PER_AGENT_KEYWORDS,
    "buffer_size",
    "learning_starts",
    "batch_size",
    "policy_delay",
    "tau",
    "gamma",
    "ent_coef",
    "stats_window_size",
    "tensorboard_log",
    "policy_kwargs",
    "verbose",
    "device",
    "log_interval_steps",
    "alpha_toggle",
    "alpha_toggle_period",
    "adaptive_target_entropy",
    "q_scaled_objective",
    "policy_objective",
    "temperature_loss",
    "rnd_kwargs",
    "network_reset_interval",
    "network_reset_variant",
    "network_reset_scope",
)

_LEARNING_RATES = ("learning_rate", "critic_learning_rate", "ent_coef_learning_rate")


def _defaults() -> dict[str, Any]:
    signature = inspect.signature(ContinuingSAC.__init__)
    return {
        name: p.default
        for name, p in signature.parameters.items()
        if p.default is not inspect.Parameter.empty
    }


def check_population_keywords(
    keywords: dict[str, Any], per_agent: dict[str, Sequence[Any]]
) -> None:
    """Refuse, with one line naming the culprit, what a population does not support."""
    defaults = _defaults()
    if "seed" in keywords:
        raise ValueError("ContinuingSACPopulation takes one seed per agent in `seeds`, not seed=")
    for name, value in keywords.items():
        if name not in defaults or name in SHARED_KEYWORDS:
            continue  # an unknown keyword is ContinuingSAC's to refuse
        if value != defaults[name]:
            raise ValueError(
                f"ContinuingSACPopulation does not support {name}={value!r} (it trains with "
                f"{name}={defaults[name]!r}); supported settings: {', '.join(SHARED_KEYWORDS)}"
            )
    for name in per_agent:
        if name not in PER_AGENT_KEYWORDS:
            raise ValueError(
                f"per_agent[{name!r}]: not a per-agent setting; per-agent settings: "
                f"{', '.join(PER_AGENT_KEYWORDS)} (and the seeds); others are shared keywords"
            )
        if name in keywords:
            raise ValueError(f"{name} is given both as a keyword and in per_agent")
    for name in _LEARNING_RATES:
        values = per_agent.get(name, [keywords.get(name)])
        if any(callable(v) for v in values):
            raise ValueError(
                f"ContinuingSACPopulation needs a constant {name} (a float), not a schedule"
            )
    policy_kwargs = keywords.get("policy_kwargs") or {}
    for name in ("optimizer_class", "optimizer_kwargs", "use_expln", "log_std_init"):
        if name in policy_kwargs:
            raise ValueError(f"ContinuingSACPopulation does not support policy_kwargs[{name!r}]")
