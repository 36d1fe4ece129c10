"""Many ContinuingSAC agents in one process: a sweep's seeds and settings trained together.

:class:`ContinuingSACPopulation` holds K agents that share the task, the network shape and the
batch and buffer sizes, and may differ in their seed and per-agent settings
(:data:`PER_AGENT_KEYWORDS`). One population step is one environment step and one update of
every agent, exactly what K separate :class:`~sb3_continuing.ContinuingSAC` runs do; agents
never share data. Their networks are stacked (:mod:`sb3_continuing.population.stacked_update`), so
the update's many small operations are paid once per K agents instead of once per agent.

Each agent is an ordinary ``ContinuingSAC`` underneath (built with the agent's seed and
settings: the same checks, the same initial parameters as a single run with that seed, its own
task instance, R̄, α̃-toggle, step metrics and logger). The population runs the agents'
collection code (``_sample_action`` in the warm-up, ``_store_transition``, ``_on_step``: reset
transitions, reward penalty, R̄, the toggle's periods, the step-scheduled logging) and replaces
only ``train()`` by the stacked update; random draws come from per-agent generators. With
``tensorboard_log`` set every agent writes the run folder a single run writes
(``progress.csv``, TensorBoard, ``hyperparameters.json``); :meth:`agent` copies agent i's
networks, optimizer state and replay buffer into its ``ContinuingSAC`` (save, load, predict).

>>> from sb3_continuing import ContinuingSACPopulation
>>> population = ContinuingSACPopulation(
...     "MlpPolicy", "ContinuingReacher-noreset", seeds=[0, 1],
...     per_agent=dict(reward_action_penalty=[0.0, 1e-3]),
...     learning_starts=50, batch_size=32, policy_kwargs=dict(net_arch=[32]),
... )
>>> _ = population.learn(100)
>>> population.agent(1).reward_action_penalty, population.agent(1).num_timesteps
(0.001, 100)
"""

from __future__ import annotations

import base64
import inspect
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import safe_mean

from sb3_continuing.common.nan_guard import check_finite
from sb3_continuing.common.step_order import TRAIN_KEYS, actor_updates_at
from sb3_continuing.interventions.q_scaling import next_eta_q
from sb3_continuing.population.stacked_update import (
    StackedAdam,
    StackedNet,
    StackedSAC,
    UpdateSettings,
    modules_of,
    noise_draws,
)
from sb3_continuing.sac.continuing_sac import ContinuingSAC
from sb3_continuing.sac.fast_update import _flatten_features
from wrappers import make_env

SelfPopulation = TypeVar("SelfPopulation", bound="ContinuingSACPopulation")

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

#: The per-agent values of an update that move between steps, copied to the device with each
#: step's transitions (columns of the step's rows, in this order).
_UPDATE_VALUES = ("r_bar", "target_entropy", "alpha_toggle_on", "temperature_paused")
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


class ContinuingSACPopulation:
    """K ContinuingSAC agents trained in one process on stacked networks.

    One step of the population is one environment step and one update of every agent. Each
    agent has its own task instance (seeded with its seed), replay buffer, R̄, temperature,
    optimizer state and intervention state; ``population.agent(i)`` is agent i as an ordinary
    :class:`~sb3_continuing.ContinuingSAC`.

    :param policy: ``"MlpPolicy"`` (MLPs of ``Linear``, ``ReLU`` and optionally layer norm or
        pnorm, ``policy_kwargs`` as for ``ContinuingSAC``; no CNN extractor or gSDE).
    :param env: a ``make_env`` name, or a function that returns a new task (called once per
        agent).
    :param seeds: one seed per agent (the number of agents K); two agents with the same seed
        and different settings start as two single runs with that seed would.
    :param per_agent: keyword → list with one value per agent, for the keywords of
        :data:`PER_AGENT_KEYWORDS` (τ, λ, c_int, α̃, α_R̄, the learning rates, the target
        entropy).
    :param keywords: every other keyword is one of ContinuingSAC's, shared by all agents; those
        outside :data:`SHARED_KEYWORDS` must keep their defaults.
    """

    def __init__(
        self,
        policy: str,
        env: str | Callable[[], gym.Env],
        seeds: Sequence[int],
        per_agent: dict[str, Sequence[Any]] | None = None,
        **keywords: Any,
    ) -> None:
        seeds = list(seeds)
        if not seeds or not all(isinstance(s, (int, np.integer)) for s in seeds):
            raise ValueError(f"seeds must be a non-empty list of ints, got {seeds!r}")
        per_agent = {k: list(v) for k, v in (per_agent or {}).items()}
        for name, values in per_agent.items():
            if len(values) != len(seeds):
                raise ValueError(
                    f"per_agent[{name!r}] has {len(values)} values for {len(seeds)} agents"
                )
        check_population_keywords(keywords, per_agent)
        if not (isinstance(env, str) or callable(env)):
            raise TypeError(f"env must be a make_env name or a function, got {env!r}")
        self.seeds = [int(s) for s in seeds]
        self.per_agent = per_agent
        self.keywords = dict(keywords)
        agents = []
        for k, seed in enumerate(self.seeds):
            agent_keywords = {**keywords, **{n: v[k] for n, v in per_agent.items()}}
            task = make_env(env) if isinstance(env, str) else env()
            agents.append(ContinuingSAC(policy, task, seed=seed, **agent_keywords))
        self._assemble(agents)

    def _assemble(self, agents: list[ContinuingSAC]) -> None:
        """Stack the agents' networks, optimizers and buffers (``seeds`` and ``per_agent`` set)."""
        self.agents = agents
        first = self.agents[0]
        if len({agent.rnd is None for agent in self.agents}) > 1:
            raise ValueError("per_agent['rnd_coef'] must be set for every agent or for none")
        self.device = first.device
        self.n_agents = len(self.agents)
        self.num_timesteps = 0
        self._n_updates = 0
        self.agent_run_dirs: list[str] = []
        self._build_stacked()
        obs_dim = int(np.prod(first.observation_space.shape))  # type: ignore[arg-type]
        self.action_dim = int(np.prod(first.action_space.shape))  # type: ignore[arg-type]
        capacity = first.replay_buffer.buffer_size  # type: ignore[union-attr]
        self.replay_buffer = PopulationReplayBuffer(
            self.n_agents, capacity, obs_dim, self.action_dim, self.device
        )
        self._slots = [_AgentSlot(self, k) for k in range(self.n_agents)]
        # One row per agent, the step's one copy to the device: obs | next obs | action |
        # reward (the transition) | the observation the next step acts on | the update's
        # per-agent values (R̄, H̄, α̃-toggle on, temperature paused: ``_UPDATE_VALUES``).
        a, values = 2 * obs_dim, len(_UPDATE_VALUES)
        b = a + self.action_dim
        width = b + 1 + obs_dim + values
        self._step_rows = np.zeros((self.n_agents, width), dtype=np.float32)
        self._step_obs = self._step_rows[:, :obs_dim]
        self._step_next_obs = self._step_rows[:, obs_dim:a]
        self._step_actions = self._step_rows[:, a:b]
        self._step_rewards = self._step_rows[:, b]
        self._step_following = self._step_rows[:, b + 1 : b + 1 + obs_dim]
        self._step_values = self._step_rows[:, width - values :]
        self._transition_columns = (obs_dim, a, b, b + 1)
        # the device's view of the last copy: the next step's observations, and the values
        # for the update of the same step (None: not copied yet, or used)
        self._device_obs: th.Tensor | None = None
        self._staged_values: th.Tensor | None = None
        self._last_stats: dict[str, th.Tensor] = {}
        # per-agent generators: batch indices, the update's noise and the acting noise
        self.generators = [
            th.Generator(device=self.device).manual_seed(seed) for seed in self.seeds
        ]
        # RND's mask and a network reset's new weights are drawn inside the agent's own code,
        # from torch's CPU generator: each agent gets its own state of it
        self._cpu_rng_states = [
            th.Generator().manual_seed(seed + 1).get_state() for seed in self.seeds
        ]

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_state(self, k: int) -> dict[str, Any]:
        """What agent ``k``'s checkpoint (of :meth:`agent`) needs besides the agent to rejoin
        this population exactly (:meth:`from_agents`): its place, the population's update count
        and buffer position, the agent's generators. JSON-friendly.

        :param k: the agent.
        """
        return {
            "index": k,
            "seeds": list(self.seeds),
            "per_agent": sorted(self.per_agent),
            "n_updates": self._n_updates,
            "buffer_pos": self.replay_buffer.pos,
            "buffer_full": self.replay_buffer.full,
            "generator": _encode_state(self.generators[k].get_state()),
            "cpu_rng": _encode_state(self._cpu_rng_states[k]),
        }

    @classmethod
    def from_agents(
        cls: type[SelfPopulation],
        agents: Sequence[ContinuingSAC],
        states: Sequence[dict[str, Any]],
    ) -> SelfPopulation:
        """The population that wrote these agents' checkpoints, as it was then: agents loaded
        from checkpoints of :meth:`agent` (``sb3_continuing.runs.checkpoint.load_checkpoint``) with
        their :meth:`checkpoint_state`; training on continues bit for bit (CPU) as if it had
        not stopped.

        :param agents: every agent of the population, in its order, loaded at the same step
            (or some of them, with their states renumbered by :func:`renumber_states`: a
            smaller population of the same agents).
        :param states: their :meth:`checkpoint_state`, in the same order.
        :raises ValueError: if they are not one population's agents at one step.
        """
        agents = list(agents)
        if not agents or len(states) != len(agents):
            raise ValueError(f"{len(agents)} agents for {len(states)} checkpoint states")
        first = states[0]
        for k, (agent, state) in enumerate(zip(agents, states, strict=True)):
            same = {key: state[key] for key in ("seeds", "per_agent", "n_updates", "buffer_pos")}
            if state["index"] != k or same != {key: first[key] for key in same}:
                raise ValueError(f"agent {k}'s checkpoint is not agent {k} of this population")
            if agent.num_timesteps != agents[0].num_timesteps:
                raise ValueError(
                    f"agents at different steps ({agents[0].num_timesteps}, "
                    f"{agent.num_timesteps}): not one population's checkpoint"
                )
        if len(first["seeds"]) != len(agents):
            raise ValueError(f"the population had {len(first['seeds'])} agents, got {len(agents)}")
        self = cls.__new__(cls)
        self.seeds = [int(seed) for seed in first["seeds"]]
        self.per_agent = {
            name: [getattr(a, name, None) for a in agents] for name in first["per_agent"]
        }
        self.keywords = {}
        self._assemble(agents)
        self.num_timesteps = int(agents[0].num_timesteps)
        self._n_updates = int(first["n_updates"])
        for k, state in enumerate(states):
            self.generators[k].set_state(_decode_state(state["generator"]))
            self._cpu_rng_states[k] = _decode_state(state["cpu_rng"])
        self.replay_buffer.pos = int(first["buffer_pos"])
        self.replay_buffer.full = bool(first["buffer_full"])
        s = self.stacked
        for k, agent in enumerate(agents):
            _load_adam_state(s.actor_optimizer, s.actor_params, agent.actor.optimizer, k)
            _load_adam_state(s.critic_optimizer, s.critic_params, agent.critic.optimizer, k)
            if s.ent_coef_optimizer is not None and agent.ent_coef_optimizer is not None:
                ent = agent.ent_coef_optimizer
                _load_adam_state(s.ent_coef_optimizer, [s.log_ent_coef], ent, k)
            self._load_buffer(k, agent)
        return self

    def drop_agents(self, indices: Sequence[int]) -> list[ContinuingSAC]:
        """Stop training agents ``indices`` (a pruned trial): the population goes on with the
        others, re-stacked without them, so they cost nothing more; may be called between two
        steps of :meth:`learn`. The others keep their parameters, optimizer states, buffers and
        generators (their arithmetic from then on is that of the smaller stack).

        :param indices: agents to drop, not all of them.
        :return: the dropped agents, brought up to date (:meth:`agent`), in ``indices`` order.
        """
        drop = set(indices)
        if not drop <= set(range(self.n_agents)):
            raise IndexError(f"agents {sorted(drop)} out of range for {self.n_agents} agents")
        keep = [k for k in range(self.n_agents) if k not in drop]
        if not keep:
            raise ValueError("drop_agents would drop every agent; stop learning instead")
        dropped = [self.agent(k) for k in indices]
        agents = [self.agent(k) for k in keep]
        states = renumber_states([self.checkpoint_state(k) for k in keep])
        obs = getattr(self, "_obs", None)
        hook = self.__dict__.get("hook")
        rebuilt = type(self).from_agents(agents, states)
        self.__dict__.clear()
        self.__dict__.update(rebuilt.__dict__)
        if hook is not None:
            self.__dict__["hook"] = hook
        if obs is not None:  # learn() is under way: its current observations, without them
            self._obs = obs[keep]
        return dropped

    def _load_buffer(self, k: int, agent: ContinuingSAC) -> None:
        """Agent ``k``'s transitions (oldest first in its own buffer, as :meth:`agent` wrote
        them) into its rows of the population's buffer, where the population had them."""
        buffer = agent.replay_buffer
        assert isinstance(buffer, ReplayBuffer)
        size = buffer.buffer_size if buffer.full else buffer.pos
        order = np.arange(size)
        if buffer.full:
            order = (order + buffer.pos) % buffer.buffer_size
        pop = self.replay_buffer
        places = np.arange(size)
        if size == pop.capacity:  # wrapped: the oldest transition sits at the write position
            places = (places + int(pop.pos)) % pop.capacity
        rows = th.as_tensor(places + k * pop.capacity, device=self.device)
        parts = (
            (pop.observations, buffer.observations[order, 0]),
            (pop.next_observations, np.asarray(buffer.next_observations[order])[:, 0]),
            (pop.actions, buffer.actions[order, 0]),
            (pop.rewards, buffer.rewards[order, 0].reshape(-1, 1)),
        )
        for target, values in parts:
            target[rows] = th.as_tensor(np.asarray(values, dtype=np.float32), device=self.device)

    # ------------------------------------------------------------------ set-up
    def _check_agent(self, agent: ContinuingSAC) -> None:
        actor, critic = agent.actor, agent.critic
        if not (
            _flatten_features(actor)
            and _flatten_features(critic)
            and not agent.use_sde
            and all(StackedNet.supports(m) for m in _network_modules(agent))
        ):
            raise ValueError(
                "ContinuingSACPopulation needs MLP networks of Linear, ReLU, LayerNorm and PNorm "
                "on a Box observation (no CNN, other activations or gSDE); got policy_kwargs="
                f"{agent.policy_kwargs!r}"
            )
        if agent.n_envs != 1:
            raise ValueError("ContinuingSACPopulation gives each agent one task, not a VecEnv")

    def _build_stacked(self) -> None:
        for agent in self.agents:
            self._check_agent(agent)
        layer_lists = [_network_modules(a) for a in self.agents]
        nets = [
            StackedNet.from_modules([m[j] for m in layer_lists]) for j in range(len(layer_lists[0]))
        ]
        n_q = len(self.agents[0].critic.q_networks)
        latent, mu, log_std = nets[:3]
        q_nets, q_targets = nets[3 : 3 + n_q], nets[3 + n_q :]
        for q in q_targets:
            for t in q.parameters():
                t.requires_grad_(False)
        learned = self.agents[0].ent_coef_optimizer is not None
        resets = self.agents[0].network_reset_state is not None
        log_ent_coef = th.stack(
            [
                (a.log_ent_coef.detach() if learned else th.log(a.ent_coef_tensor)).reshape(1, 1)  # type: ignore[union-attr]
                for a in self.agents
            ]
        ).clone()

        def rates(schedule: str) -> th.Tensor:
            values = [float(getattr(a, schedule)(1)) for a in self.agents]
            return th.tensor(values, device=self.device)

        self.stacked = StackedSAC(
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
                "learning_rate" in self.per_agent or resets,
                "learning_rate" in self.per_agent
                or "critic_learning_rate" in self.per_agent
                or resets,
            ),
        )
        first = self.agents[0]

        def per_agent(values: list[float]) -> th.Tensor:
            return th.tensor(values, dtype=th.float32, device=self.device).view(-1, 1, 1)

        self.settings = UpdateSettings(
            gamma=float(first.gamma),
            tau=float(first.tau),
            target_entropy=per_agent([float(a.target_entropy) for a in self.agents]),
            policy_action_penalty=per_agent([a.policy_action_penalty for a in self.agents]),
            alpha_tilde=per_agent([a.alpha_tilde for a in self.agents]),
            policy_objective=first.policy_objective,
            temperature_loss=first.temperature_loss,
            action_dim=int(np.prod(first.action_space.shape)),  # type: ignore[arg-type]
            epsilon=float(first.actor.action_dist.epsilon),
        )
        self.eta_q: th.Tensor | None = None
        if first.q_scale is not None:
            self.eta_q = th.tensor(
                [a.q_scale.eta_q for a in self.agents],  # type: ignore[union-attr]
                dtype=th.float64,
                device=self.device,
            )

    # ------------------------------------------------------------------ learning
    def learn(
        self: SelfPopulation,
        total_timesteps: int,
        progress_bar: bool = False,
        tb_log_name: str = "ContinuingSAC",
        reset_num_timesteps: bool = True,
    ) -> SelfPopulation:
        """Train every agent for ``total_timesteps`` steps (population steps, one per agent).

        :param total_timesteps: environment steps of each agent.
        :param progress_bar: show a progress bar (tqdm) of the population's steps.
        :param tb_log_name: each agent's run folder is ``tensorboard_log/<tb_log_name>_<n>``,
            as for a single run (``n`` counts up over the agents).
        :param reset_num_timesteps: as in SB3 (``False``: go on where the last ``learn``
            stopped, in the same run folders).
        """
        if reset_num_timesteps:
            self.num_timesteps = 0
        total = [
            agent._setup_learn(
                total_timesteps, None, reset_num_timesteps, tb_log_name, progress_bar=False
            )[0]
            for agent in self.agents
        ]
        self.agent_run_dirs = [
            folder
            for agent in self.agents
            if agent.tensorboard_log is not None and (folder := agent.logger.get_dir())
        ]
        end = total[0]
        self._obs = np.stack([np.asarray(a._last_obs, dtype=np.float32)[0] for a in self.agents])
        self._device_obs = self._staged_values = None  # copied again from these
        bar = _progress_bar(end - self.num_timesteps) if progress_bar else None
        try:
            while self.num_timesteps < end:
                self._collect_step(end)
                if self.num_timesteps > self.agents[0].learning_starts:
                    self._train_step()
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            for agent in self.agents:
                agent._hyperparameters_folder = None
            self._staged_values = None  # an update() after learn() reads the agents' own
        return self

    def _noise(self, shape: tuple[int, ...]) -> th.Tensor:
        """Standard normal draws ``[K, *shape]``, agent k's from agent k's generator."""
        return th.stack([th.randn(shape, generator=g, device=self.device) for g in self.generators])

    def _collect_step(self, total_timesteps: int) -> None:
        first = self.agents[0]
        if self.num_timesteps < first.learning_starts:
            sampled = [a._sample_action(first.learning_starts, None, 1) for a in self.agents]
            actions = np.concatenate([s[0] for s in sampled])
            buffer_actions = np.concatenate([s[1] for s in sampled]).astype(np.float32)
        else:
            with th.no_grad():
                obs = self._device_obs  # the last step's copy carried them
                if obs is None:
                    obs = th.as_tensor(self._obs, device=self.device)
                obs = obs.unsqueeze(1)
                noise = self._noise((1, self.action_dim))
                scaled, _ = self.stacked.action_log_prob(obs, noise, self.settings.epsilon)
            buffer_actions = scaled.squeeze(1).cpu().numpy()
            actions = first.policy.unscale_action(buffer_actions)
        self.num_timesteps += 1
        log_due = self.num_timesteps - first._last_log_step >= first.log_interval_steps
        if log_due:
            self._record_train_stats()
        for k, agent in enumerate(self.agents):
            new_obs, rewards, dones, infos = agent.env.step(actions[k : k + 1])  # type: ignore[union-attr]
            agent.num_timesteps = self.num_timesteps
            agent._update_info_buffer(infos, dones)
            agent._store_transition(
                self._slots[k],  # type: ignore[arg-type]
                buffer_actions[k : k + 1],
                new_obs,  # type: ignore[arg-type]
                rewards,
                dones,
                infos,
            )
            agent._episode_num += int(np.sum(dones))
            agent._update_current_progress_remaining(self.num_timesteps, total_timesteps)
            schedule = agent.network_reset_state
            if schedule is not None and schedule.due(self.num_timesteps):
                with self._agent_random_state(k):  # the new weights come from torch's generator
                    agent._on_step()  # logging window, network reset
                self._load_reset_agent(k)
            else:
                agent._on_step()  # logging window
            self._obs[k] = np.asarray(new_obs, dtype=np.float32)[0]
        self._step_following[:] = self._obs
        self._step_values[:] = self._update_values()
        # the step's one copy to the device (a copy on the CPU too: the rows are reused)
        rows = th.from_numpy(self._step_rows).to(self.device, copy=True)
        o, a, b, c = self._transition_columns
        self.replay_buffer.add(rows[:, :o], rows[:, o:a], rows[:, a:b], rows[:, b])
        self._device_obs = rows[:, c : c + o]
        self._staged_values = rows[:, c + o :]

    def _update_values(self) -> np.ndarray:
        """The per-agent values of the next update, ``[K, len(_UPDATE_VALUES)]`` (float32): R̄,
        the target entropy H̄, whether the α̃-toggle is on and whether the temperature is
        paused (1.0 or 0.0; 0.0 where the switch is off)."""
        first = self.agents[0]
        toggle = first.alpha_toggle_state is not None
        resets = first.network_reset_state is not None
        return np.array(
            [
                [
                    a.r_bar,
                    float(a.target_entropy),
                    toggle and a.alpha_toggle_state.on,  # type: ignore[union-attr]
                    resets and not a._temperature_updates_enabled(),
                ]
                for a in self.agents
            ],
            dtype=np.float32,
        )

    def _load_reset_agent(self, k: int) -> None:
        """Agent ``k``'s networks were re-initialized by its own network reset (its modules, a
        copy of the critics in the targets, cleared optimizers, maybe α, H̄ or R̄): write them
        into its slices and clear its slices of the optimizers."""
        agent, s = self.agents[k], self.stacked
        nets = [s.latent, s.mu, s.log_std, *s.critics, *s.critic_targets]
        for net, modules in zip(nets, _network_modules(agent), strict=True):
            net.load_from_modules(k, modules)
        for optimizer in (s.actor_optimizer, s.critic_optimizer):
            assert isinstance(optimizer, StackedAdam)
            optimizer.reset_agent(k)
        with th.no_grad():
            if agent.log_ent_coef is not None:
                s.log_ent_coef[k].copy_(agent.log_ent_coef.view(1, 1))
            cleared = (
                agent.network_reset_scope == "agent" and agent.network_reset_variant != "alpha"
            )
            if s.ent_coef_optimizer is not None and cleared:
                s.ent_coef_optimizer.reset_agent(k)  # as reset_networks clears the temperature's

    def _sample_batch(self) -> tuple[tuple[th.Tensor, ...], th.Tensor]:
        """Each agent's batch indices and update noise, from its own generator."""
        size, batch = self.replay_buffer.size(), self.agents[0].batch_size
        draws = noise_draws(self._actor_updates())
        indices, noise = [], []
        for g in self.generators:
            indices.append(th.randint(size, (batch,), generator=g, device=self.device))
            noise.append(th.randn((draws, batch, self.action_dim), generator=g, device=self.device))
        batch_data = self.replay_buffer.gather(th.stack(indices))
        return batch_data, th.stack(noise, dim=1)

    def _train_step(self) -> None:
        (obs, actions, rewards, next_obs), noise = self._sample_batch()
        self.update(obs, actions, rewards, next_obs, noise)

    def update(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        rewards: th.Tensor,
        next_obs: th.Tensor,
        noise: th.Tensor,
    ) -> dict[str, th.Tensor]:
        """One gradient step of every agent on the given batches (``[K, batch, dim]``) and
        standard normal draws (``[n, K, batch, |A|]``, in the single agent's order: for
        ``π(·|s)`` and ``π(·|s′)``; with ``policy_delay=d`` only ``π(·|s′)``'s on a step without
        actor update, and ``d`` for ``π(·|s)`` on one with: :meth:`StackedSAC.update`)."""
        values = self._staged_values  # copied with the step's transitions
        self._staged_values = None
        if values is None:  # an update outside learn(): the agents' values now, one copy
            values = th.from_numpy(self._update_values()).to(self.device)
        r_bar = values[:, 0].view(-1, 1, 1)
        first = self.agents[0]
        if first.rnd is not None:
            rewards = self._with_intrinsic_rewards(obs, actions, rewards, next_obs)
        if first.target_entropy_adapter is not None or first.network_reset_state is not None:
            # H̄ moves: at each period end of the adaptive target entropy, at a reset's draw
            self.settings.target_entropy = values[:, 1].view(-1, 1, 1)
        toggle_on = paused = None
        if first.alpha_toggle_state is not None:
            toggle_on = values[:, 2] > 0.5
        if first.network_reset_state is not None:  # the agent's own rule: toggle, reset-α
            paused = values[:, 3] > 0.5
        stats = self.stacked.update(
            obs,
            actions,
            rewards,
            next_obs,
            noise,
            r_bar,
            self.settings,
            toggle_on=toggle_on,
            q_scale=None if self.eta_q is None else self._move_eta_q,
            temperature_paused=paused,
            actor_updates=self._actor_updates(),
        )
        self._n_updates += 1
        self._last_stats.update(stats)  # the actor's keep their last step's under policy_delay
        return stats

    def _actor_updates(self) -> int:
        """The actor steps of the next update (TD3's delayed policy update)."""
        return actor_updates_at(self._n_updates, self.agents[0].policy_delay)

    def _with_intrinsic_rewards(
        self, obs: th.Tensor, actions: th.Tensor, rewards: th.Tensor, next_obs: th.Tensor
    ) -> th.Tensor:
        """RND, agent by agent with the agent's own code (``_interventions_before_batch``: its
        intrinsic reward and predictor step; not stacked), its Bernoulli mask drawn from the
        agent's own CPU random state: the rewards ``r + c_int·r_int`` of the critic target."""
        out = []
        for k, agent in enumerate(self.agents):
            agent._train_stats = defaultdict(list)  # this step's values only
            data = ReplayBufferSamples(
                obs[k], actions[k], next_obs[k], th.zeros_like(rewards[k]), rewards[k]
            )
            with self._agent_random_state(k):
                agent._interventions_before_batch(data)
            out.append(agent._with_intrinsic_reward(rewards[k]))
        return th.stack(out)

    @contextmanager
    def _agent_random_state(self, k: int) -> Iterator[None]:
        """Inside the block torch's CPU generator is agent ``k``'s own; outside it is as it
        was."""
        with th.random.fork_rng(devices=[]):
            th.set_rng_state(self._cpu_rng_states[k])
            try:
                yield
            finally:
                self._cpu_rng_states[k] = th.get_rng_state()

    def _move_eta_q(self, min_q: th.Tensor) -> th.Tensor:
        """η_Q of every agent moved by its batch's min-Q values (the Q-scaled objective)."""
        assert self.eta_q is not None
        self.eta_q = next_eta_q(self.eta_q, min_q)
        return self.eta_q

    # ------------------------------------------------------------------ logging
    def _record_train_stats(self) -> None:
        """Write the last update's per-agent values into each agent's logger (read out of the
        stacked tensors only when a logging window ends)."""
        if not self._last_stats:
            return
        values = {
            key: self._last_stats[key].tolist() for key in TRAIN_KEYS if key in self._last_stats
        }
        for k, agent in enumerate(self.agents):
            agent._n_updates = self._n_updates
            for key, logged in agent._train_stats.items():  # RND's, logged by the agent
                agent.logger.record(key, logged[-1])
            for key, per_agent in values.items():
                if "loss" in key:
                    check_finite(key, per_agent[k], self.num_timesteps)
                agent.logger.record(key, per_agent[k])
            agent.logger.record("train/learning_rate", agent.lr_schedule(1))
            agent.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")

    # ------------------------------------------------------------------ one agent
    def agent(self, i: int) -> ContinuingSAC:
        """Agent ``i`` as an ordinary :class:`~sb3_continuing.ContinuingSAC`, brought up to
        date: networks, optimizer state, temperature, η_Q and replay buffer are copied in (R̄,
        the α̃-toggle, the task and its step count are the agent's own already). The same
        object on every call; the population goes on training its stacked copy."""
        if not 0 <= i < self.n_agents:
            raise IndexError(f"agent index {i} out of range for {self.n_agents} agents")
        agent = self.agents[i]
        s = self.stacked
        nets = [s.latent, s.mu, s.log_std, *s.critics, *s.critic_targets]
        for net, modules in zip(nets, _network_modules(agent), strict=True):
            net.copy_to_modules(i, modules)
        _copy_adam_state(s.actor_optimizer, s.actor_params, agent.actor.optimizer, i)
        _copy_adam_state(s.critic_optimizer, s.critic_params, agent.critic.optimizer, i)
        with th.no_grad():
            if agent.log_ent_coef is not None and agent.ent_coef_optimizer is not None:
                agent.log_ent_coef.copy_(s.log_ent_coef[i].view(1))
                assert s.ent_coef_optimizer is not None
                _copy_adam_state(
                    s.ent_coef_optimizer, [s.log_ent_coef], agent.ent_coef_optimizer, i
                )
        if agent.q_scale is not None and self.eta_q is not None:
            agent.q_scale.eta_q = float(self.eta_q[i])
        agent._n_updates = self._n_updates
        self._copy_buffer(i, agent)
        return agent

    def _copy_buffer(self, i: int, agent: ContinuingSAC) -> None:
        buffer = agent.replay_buffer
        assert isinstance(buffer, ReplayBuffer)
        buffer.reset()
        obs, actions, rewards, next_obs = (
            t.cpu().numpy() for t in self.replay_buffer.chronological(i)
        )
        zero = np.zeros(1, dtype=np.float32)
        for t in range(len(obs)):
            buffer.add(
                obs[t : t + 1], next_obs[t : t + 1], actions[t : t + 1], rewards[t], zero, [{}]
            )

    def online_average_rewards(self) -> list[float]:
        """Each agent's mean learning reward over every step so far."""
        return [a.online_average_reward for a in self.agents]

    def mean_episode_reward(self) -> list[float]:
        """Each agent's ``rollout/ep_rew_mean`` (NaN without a completed episode)."""
        return [safe_mean([ep["r"] for ep in a.ep_info_buffer]) for a in self.agents]  # type: ignore[union-attr]


def _network_modules(agent: ContinuingSAC) -> list[list[th.nn.Module]]:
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


def _copy_adam_state(
    source: Any, params: list[th.Tensor], target: th.optim.Optimizer, i: int
) -> None:
    """Write agent ``i``'s slice of a stacked optimizer's moments into an agent's Adam."""
    target_params = [p for group in target.param_groups for p in group["params"]]
    for stacked, p in zip(params, target_params, strict=True):
        if isinstance(source, StackedAdam):
            j = next(n for n, q in enumerate(source.params) if q is stacked)
            step = float(source.steps[i])
            moments = source.exp_avg[j], source.exp_avg_sq[j]
        else:
            state = source.state.get(stacked)
            if not state:
                continue
            step = float(state["step"])
            moments = state["exp_avg"], state["exp_avg_sq"]
        if step == 0:
            continue
        exp_avg, exp_avg_sq = (_agent_slice(m, i, p.shape) for m in moments)
        target.state[p] = {
            "step": th.tensor(step, dtype=th.float32),
            "exp_avg": exp_avg,
            "exp_avg_sq": exp_avg_sq,
        }


def _load_adam_state(
    target: Any, params: list[th.Tensor], source: th.optim.Optimizer, i: int
) -> None:
    """Write an agent's Adam moments and step count into slice ``i`` of a stacked optimizer
    (the reverse of :func:`_copy_adam_state`)."""
    source_params = [p for group in source.param_groups for p in group["params"]]
    for stacked, p in zip(params, source_params, strict=True):
        state = source.state.get(p)
        if not state:
            continue  # no step taken yet
        step = float(state["step"])
        moments = state["exp_avg"], state["exp_avg_sq"]
        if isinstance(target, StackedAdam):
            j = next(n for n, q in enumerate(target.params) if q is stacked)
            target.steps[i] = step
            stacked_moments = target.exp_avg[j], target.exp_avg_sq[j]
        else:
            stacked_state = target.state[stacked]
            if not stacked_state:
                stacked_state.update(
                    step=th.tensor(step, dtype=th.float32, device=stacked.device),
                    exp_avg=th.zeros_like(stacked),
                    exp_avg_sq=th.zeros_like(stacked),
                )
            elif float(stacked_state["step"]) != step:
                others = float(stacked_state["step"])
                raise ValueError(f"agent {i}'s Adam took {step:g} steps, the others {others:g}")
            stacked_moments = stacked_state["exp_avg"], stacked_state["exp_avg_sq"]
        with th.no_grad():
            for into, value in zip(stacked_moments, moments, strict=True):
                into[i].copy_(_stacked_layout(value, into.shape[1:]))


def _stacked_layout(value: th.Tensor, shape: th.Size) -> th.Tensor:
    """A module's tensor in its stacked slice's layout (the reverse of :func:`_agent_slice`)."""
    value = value.detach()
    if value.dim() == 2:  # a Linear's weight [out, in] -> [in, out]
        return value.T
    return value.reshape(shape)


def _encode_state(state: th.Tensor) -> str:
    """A generator's state (a uint8 tensor) as text for a JSON manifest."""
    return base64.b64encode(state.cpu().numpy().tobytes()).decode("ascii")


def _decode_state(text: str) -> th.Tensor:
    return th.frombuffer(bytearray(base64.b64decode(text)), dtype=th.uint8).clone()


def _agent_slice(stacked: th.Tensor, i: int, shape: th.Size) -> th.Tensor:
    """Agent ``i``'s part of a stacked tensor in its module's layout."""
    part = stacked[i].detach()
    if part.dim() == 2 and part.shape[0] == 1:  # a bias, a LayerNorm's scale or shift [1, n]
        part = part[0]
    elif part.dim() == 2:  # a Linear's weight [in, out]
        part = part.T
    return part.reshape(shape).clone()


def _progress_bar(total: int) -> Any:
    try:
        from tqdm.rich import tqdm
    except ImportError:  # pragma: no cover
        from tqdm import tqdm
    return tqdm(total=total)


def renumber_states(states: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The :meth:`~ContinuingSACPopulation.checkpoint_state` of some agents of one population,
    renumbered as a population of their own, in the given order: what
    :meth:`~ContinuingSACPopulation.from_agents` needs to rebuild part of a population (as
    :meth:`~ContinuingSACPopulation.drop_agents` leaves it: the same agents, the smaller stack).

    :param states: the agents' states, each agent once.
    :raises ValueError: if they are not agents of one population at one step.
    """
    if not states:
        raise ValueError("no checkpoint states to renumber")
    first = states[0]
    indices = [int(state["index"]) for state in states]
    for state in states:
        same = {key: state[key] for key in ("seeds", "per_agent", "n_updates", "buffer_pos")}
        if same != {key: first[key] for key in same}:
            raise ValueError(f"agent {state['index']}'s checkpoint is of another population")
    if len(set(indices)) != len(indices) or not all(0 <= i < len(first["seeds"]) for i in indices):
        raise ValueError(f"agents {indices} are not distinct agents of the population")
    seeds = [first["seeds"][i] for i in indices]
    return [{**state, "index": new, "seeds": seeds} for new, state in enumerate(states)]


__all__ = ["PER_AGENT_KEYWORDS", "SHARED_KEYWORDS", "ContinuingSACPopulation", "renumber_states"]
