"""Stacking K agents: their networks, optimizers and temperatures as one :class:`StackedSAC`.

:func:`build_stacked` is what :class:`~sb3_continuing.population.population.ContinuingSACPopulation`
trains; :func:`network_modules` gives an agent's layer lists in the order they are stacked (the
actor's latent, mean and log-std layers, the Q-networks, their targets).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th

from sb3_continuing.population.stacked_update import (
    StackedNet,
    StackedSAC,
    UpdateSettings,
    modules_of,
)
from sb3_continuing.sac.continuing_sac import ContinuingSAC
from sb3_continuing.sac.fast_update import _flatten_features

__all__ = ["build_stacked", "check_agent", "network_modules"]


def network_modules(agent: ContinuingSAC) -> list[list[th.nn.Module]]:
    """The layer lists of an agent's networks, in the order the population stacks them: the
    actor's latent, mean and log-std layers, the Q-networks, their targets."""
    actor = agent.actor
    return [
        modules_of(actor.latent_pi),
        modules_of(actor.mu),
        modules_of(actor.log_std),
        *(modules_of(q) for q in agent.critic.q_networks),
        *(modules_of(q) for q in agent.critic_target.q_networks),
    ]


def check_agent(agent: ContinuingSAC) -> None:
    """Refuse an agent whose networks cannot be stacked (one line naming its settings)."""
    actor, critic = agent.actor, agent.critic
    if not (
        _flatten_features(actor)
        and _flatten_features(critic)
        and not agent.use_sde
        and all(StackedNet.supports(m) for m in network_modules(agent))
    ):
        raise ValueError(
            "ContinuingSACPopulation needs MLP networks of Linear, ReLU, LayerNorm and PNorm "
            "on a Box observation (no CNN, other activations or gSDE); got policy_kwargs="
            f"{agent.policy_kwargs!r}"
        )
    if agent.n_envs != 1:
        raise ValueError("ContinuingSACPopulation gives each agent one task, not a VecEnv")


def build_stacked(
    agents: list[ContinuingSAC], per_agent_settings: dict[str, Any], device: th.device
) -> tuple[StackedSAC, UpdateSettings, th.Tensor | None]:
    """The agents' networks, optimizers and temperatures stacked (:class:`StackedSAC`), the
    update's settings, and every agent's η_Q (None without the Q-scaled objective)."""
    for agent in agents:
        check_agent(agent)
    layer_lists = [network_modules(a) for a in agents]
    nets = [
        StackedNet.from_modules([m[j] for m in layer_lists]) for j in range(len(layer_lists[0]))
    ]
    n_q = len(agents[0].critic.q_networks)
    latent, mu, log_std = nets[:3]
    q_nets, q_targets = nets[3 : 3 + n_q], nets[3 + n_q :]
    for q in q_targets:
        for t in q.parameters():
            t.requires_grad_(False)
    learned = agents[0].ent_coef_optimizer is not None
    resets = agents[0].network_reset_state is not None
    log_ent_coef = th.stack(
        [
            (a.log_ent_coef.detach() if learned else th.log(a.ent_coef_tensor)).reshape(1, 1)  # type: ignore[union-attr]
            for a in agents
        ]
    ).clone()

    def rates(schedule: str) -> th.Tensor:
        values = [float(getattr(a, schedule)(1)) for a in agents]
        return th.tensor(values, device=device)

    stacked = StackedSAC(
        latent,
        mu,
        log_std,
        q_nets,
        q_targets,
        log_ent_coef,
        rates("lr_schedule"),
        rates("critic_lr_schedule"),
        rates("ent_coef_lr_schedule") if learned else None,
        # per-agent step counts (StackedAdam) where an agent's optimizer can be cleared alone
        per_agent_rates=(
            "learning_rate" in per_agent_settings or resets,
            "learning_rate" in per_agent_settings
            or "critic_learning_rate" in per_agent_settings
            or resets,
        ),
    )
    first = agents[0]

    def per_agent(values: list[float]) -> th.Tensor:
        return th.tensor(values, dtype=th.float32, device=device).view(-1, 1, 1)

    settings = UpdateSettings(
        gamma=float(first.gamma),
        tau=float(first.tau),
        target_entropy=per_agent([float(a.target_entropy) for a in agents]),
        policy_action_penalty=per_agent([a.policy_action_penalty for a in agents]),
        alpha_tilde=per_agent([a.alpha_tilde for a in agents]),
        policy_objective=first.policy_objective,
        temperature_loss=first.temperature_loss,
        action_dim=int(np.prod(first.action_space.shape)),  # type: ignore[arg-type]
        epsilon=float(first.actor.action_dist.epsilon),
    )
    eta_q: th.Tensor | None = None
    if first.q_scale is not None:
        eta_q = th.tensor(
            [a.q_scale.eta_q for a in agents],  # type: ignore[union-attr]
            dtype=th.float64,
            device=device,
        )
    return stacked, settings, eta_q
