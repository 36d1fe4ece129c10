"""The population's replay buffer: every agent's transitions as stacked tensors.

:class:`PopulationReplayBuffer` holds them (``[K·capacity, dim]``, agent k's rows from
``k·capacity``); :class:`_AgentSlot` is what an agent's own ``_store_transition`` writes into:
its row of the population's staging arrays for the current step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch as th

if TYPE_CHECKING:
    from sb3_continuing.population.population import ContinuingSACPopulation

__all__ = ["PopulationReplayBuffer"]


class _AgentSlot:
    """What ``ContinuingSAC._store_transition`` calls ``replay_buffer``: the agent's row of the
    population's staging arrays for the current step."""

    def __init__(self, population: ContinuingSACPopulation, index: int) -> None:
        self.population = population
        self.index = index

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        p, k = self.population, self.index
        p._step_obs[k] = obs[0]
        p._step_next_obs[k] = next_obs[0]
        p._step_actions[k] = action[0]
        p._step_rewards[k] = reward[0]


class PopulationReplayBuffer:
    """The K agents' transitions as stacked tensors ``[K, capacity, dim]`` (float32).

    :param n_agents: K.
    :param capacity: transitions kept per agent (the oldest are overwritten).
    :param obs_dim: the flat observation size.
    :param action_dim: ``|A|``.
    :param device: where the tensors live.
    """

    def __init__(
        self, n_agents: int, capacity: int, obs_dim: int, action_dim: int, device: th.device
    ) -> None:
        self.n_agents, self.capacity = n_agents, capacity
        shape = (n_agents * capacity,)
        self.observations = th.empty((*shape, obs_dim), device=device)
        self.next_observations = th.empty((*shape, obs_dim), device=device)
        self.actions = th.empty((*shape, action_dim), device=device)
        self.rewards = th.empty((*shape, 1), device=device)
        self.offsets = th.arange(n_agents, device=device).view(-1, 1) * capacity
        self.pos = 0
        self.full = False

    def size(self) -> int:
        return self.capacity if self.full else self.pos

    def add(
        self, obs: th.Tensor, next_obs: th.Tensor, actions: th.Tensor, rewards: th.Tensor
    ) -> None:
        """One transition of every agent (first dimension K)."""
        rows = self.offsets.view(-1) + self.pos
        self.observations[rows] = obs
        self.next_observations[rows] = next_obs
        self.actions[rows] = actions
        self.rewards[rows] = rewards.view(-1, 1)
        self.pos += 1
        if self.pos == self.capacity:
            self.full, self.pos = True, 0

    def gather(self, indices: th.Tensor) -> tuple[th.Tensor, ...]:
        """Each agent's rows ``indices[k]`` (``[K, batch]``): ``obs, actions, rewards,
        next_obs`` of shape ``[K, batch, dim]``."""
        rows = (indices + self.offsets).view(-1)
        k, b = indices.shape
        return tuple(
            t.index_select(0, rows).view(k, b, -1)
            for t in (self.observations, self.actions, self.rewards, self.next_observations)
        )

    def chronological(self, k: int) -> tuple[th.Tensor, ...]:
        """Agent ``k``'s stored transitions, oldest first."""
        order = th.arange(self.size(), device=self.offsets.device)
        if self.full:
            order = (order + self.pos) % self.capacity
        rows = order + k * self.capacity
        return tuple(
            t.index_select(0, rows)
            for t in (self.observations, self.actions, self.rewards, self.next_observations)
        )
