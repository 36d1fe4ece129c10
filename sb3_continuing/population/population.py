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
from sb3_continuing.population.agent_state import (
    _copy_adam_state,
    _decode_state,
    _encode_state,
    _load_adam_state,
    renumber_states,
)
from sb3_continuing.population.buffer import PopulationReplayBuffer, _AgentSlot
from sb3_continuing.population.keywords import (
    PER_AGENT_KEYWORDS,
    SHARED_KEYWORDS,
    check_population_keywords,
)
from sb3_continuing.population.stacked_update import StackedAdam, noise_draws
from sb3_continuing.population.stacking import build_stacked, network_modules
from sb3_continuing.sac.continuing_sac import ContinuingSAC
from wrappers import make_env

SelfPopulation = TypeVar("SelfPopulation", bound="ContinuingSACPopulation")

#: The per-agent values of an update that move between steps, copied to the device with each
#: step's transitions (columns of the step's rows, in this order).
_UPDATE_VALUES = ("r_bar", "target_entropy", "alpha_toggle_on", "temperature_paused")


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
    def _build_stacked(self) -> None:
        self.stacked, self.settings, self.eta_q = build_stacked(
            self.agents, self.per_agent, self.device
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
        for net, modules in zip(nets, network_modules(agent), strict=True):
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
        for net, modules in zip(nets, network_modules(agent), strict=True):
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


def _progress_bar(total: int) -> Any:
    try:
        from tqdm.rich import tqdm
    except ImportError:  # pragma: no cover
        from tqdm import tqdm
    return tqdm(total=total)


__all__ = ["PER_AGENT_KEYWORDS", "SHARED_KEYWORDS", "ContinuingSACPopulation", "renumber_states"]
