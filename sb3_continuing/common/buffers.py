"""A compact replay buffer for continuing tasks: each observation stored once, as float32.

SB3's :class:`~stable_baselines3.common.buffers.ReplayBuffer` keeps ``obs`` and ``next_obs`` in
two arrays of the observation space's dtype (float64 for MuJoCo) plus ``dones`` and
``timeouts``: 1e6 Humanoid transitions (348-dimensional observations) take about 5.6 GB. In a
continuing task the next observation of a transition is the observation of the next transition
of the same environment at every step but a time-based reset, where SAC stores the pre-reset
observation ``s_T`` and the agent goes on from the reset state (after a state-based reset the
next observation is the post-reset state, which is also the next stored one). So
:class:`CompactReplayBuffer` stores

- ``observations``: float32 (other dtypes as they are), one row per transition and environment;
- ``actions``: float32; ``rewards``: float32; no ``dones`` (a continuing transition has none);
- *aside*: the next observations that are **not** the next stored observation: those of
  time-based resets, and the newest transition's, whose successor is not stored yet. Which
  ones they are is found out by comparison, so no ``info`` key is trusted: when the next
  transition comes in and its observation equals the kept next observation, that copy is
  dropped.

1e6 Humanoid transitions take 1e6·(348 + 17 + 1)·4 bytes ≈ 1.46 GB. A stream in which the next
observation never equals the next stored one (not a continuing stream) degrades gracefully
to one aside copy per transition, never to a wrong sample.

Sampling draws the same random indices as SB3's buffer (same calls to ``np.random``), so on
the same stream and seed it returns the same transitions, equal up to the float32 cast that
SB3's policies apply anyway.

With ``n_steps=n > 1`` (what ``ContinuingSAC(n_steps=n)`` sets up, as SB3's
``NStepReplayBuffer``) a sample is an n-step transition: ``rewards`` holds
``Σ_{k<m} γ^k·r_{t+k}``, ``discounts`` holds ``γ^m`` and ``next_observations`` the next state of
transition ``t+m−1``, with ``m ≤ n`` the number of rewards summed. The sum goes on while the
stream is continuous, through state-based resets (whose next state is the post-reset state, the
next stored one), and stops at the first transition whose next observation is kept aside: a
time-based reset (its next state ``s_T`` is not where the agent went on from) or the newest
transition (its successor is not stored yet). ``dones`` stay 0
(:mod:`sb3_continuing.sac.n_step`).

>>> import numpy as np
>>> from gymnasium import spaces
>>> buf = CompactReplayBuffer(8, spaces.Box(-1, 1, (2,)), spaces.Box(-1, 1, (1,)))
>>> obs = np.zeros((1, 2))
>>> for t in range(3):  # a continuous stream: next_obs of one step is obs of the next
...     nxt = np.full((1, 2), t + 1.0)
...     buf.add(obs, nxt, np.zeros((1, 1)), np.ones(1), np.zeros(1), [{}])
...     obs = nxt
>>> buf.next_observations[:3, 0, 0]
array([1., 2., 3.], dtype=float32)
>>> buf.n_aside  # only the newest transition's next observation is kept aside
1
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import BaseBuffer, ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


def _storage_dtype(dtype: Any) -> np.dtype:
    dtype = np.dtype(dtype)
    return np.dtype(np.float32) if dtype == np.float64 else dtype


class CompactReplayBuffer(ReplayBuffer):
    """Replay buffer of continuing transitions ``(s, a, r, s′, done=0)``, each observation once.

    A drop-in for SB3's :class:`~stable_baselines3.common.buffers.ReplayBuffer` in
    :class:`~sb3_continuing.ContinuingSAC` (its default buffer for Box observations); the
    attributes ``observations``, ``next_observations``, ``actions``, ``rewards``, ``dones``
    keep SB3's shapes (``next_observations`` and ``dones`` are read-only views computed on
    access).

    :param buffer_size: number of transitions kept (split over ``n_envs`` as in SB3).
    :param observation_space: a Box space (use SB3's ``DictReplayBuffer`` for Dict spaces).
    :param action_space: the action space.
    :param device: PyTorch device of the sampled tensors.
    :param n_envs: number of parallel environments; each keeps its own stream.
    :param optimize_memory_usage: must be ``False`` (this buffer already stores every
        observation once; SB3's variant writes into ``dones``).
    :param handle_timeout_termination: accepted for SB3 compatibility; without dones there is
        nothing to mask.
    :param n_steps: rewards summed per sample (n-step returns; 1: one-step transitions and
        ``discounts=None``, as SB3's ``ReplayBuffer``).
    :param gamma: the discount γ of the n-step sums (used only when ``n_steps > 1``).
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        n_steps: int = 1,
        gamma: float = 0.99,
    ) -> None:
        if not isinstance(observation_space, spaces.Box):
            raise TypeError(
                "CompactReplayBuffer needs a Box observation space, got "
                f"{type(observation_space).__name__} (use SB3's DictReplayBuffer for Dict spaces)"
            )
        if optimize_memory_usage:
            raise ValueError(
                "CompactReplayBuffer already stores each observation once: "
                "optimize_memory_usage must be False"
            )
        if not isinstance(buffer_size, (int, np.integer)) or buffer_size <= 0:
            raise ValueError(f"buffer_size must be a positive int, got {buffer_size!r}")
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise ValueError(f"n_steps must be a positive int, got {n_steps!r}")
        BaseBuffer.__init__(
            self, buffer_size, observation_space, action_space, device, n_envs=n_envs
        )
        self.buffer_size = max(int(buffer_size) // n_envs, 1)
        self.optimize_memory_usage = False
        self.handle_timeout_termination = handle_timeout_termination
        self.n_steps = int(n_steps)
        self.gamma = float(gamma)
        obs_dtype = _storage_dtype(observation_space.dtype)
        act_dtype = _storage_dtype(action_space.dtype)
        self.observations = np.zeros((self.buffer_size, n_envs, *self.obs_shape), dtype=obs_dtype)
        self.actions = np.zeros((self.buffer_size, n_envs, self.action_dim), dtype=act_dtype)
        self.rewards = np.zeros((self.buffer_size, n_envs), dtype=np.float32)
        # _aside_slot[i, e] ≥ 0: transition (i, e)'s next observation is _aside_obs[slot]
        self._aside_slot = np.full((self.buffer_size, n_envs), -1, dtype=np.int32)
        self._aside_obs = np.zeros((16, *self.obs_shape), dtype=obs_dtype)
        self._free_slots: list[int] = list(range(15, -1, -1))

    # ------------------------------------------------------------------ SB3-shaped views
    @property
    def next_observations(self) -> _NextObservations:  # type: ignore[override]
        """Read-only view of the next observations, indexable like SB3's array."""
        return _NextObservations(self)

    @property
    def dones(self) -> np.ndarray:  # type: ignore[override]
        """All zeros (read-only): a continuing transition never ends."""
        return np.broadcast_to(np.zeros((), dtype=np.float32), (self.buffer_size, self.n_envs))

    @property
    def timeouts(self) -> np.ndarray:  # type: ignore[override]
        """All zeros (read-only), as in SB3 when there are no dones to mask."""
        return self.dones

    @property
    def n_aside(self) -> int:
        """How many next observations are kept aside (time-based resets and the newest ones)."""
        return int(self._aside_obs.shape[0] - len(self._free_slots))

    @property
    def nbytes(self) -> int:
        """Bytes held by the arrays of this buffer."""
        arrays = (self.observations, self.actions, self.rewards, self._aside_slot, self._aside_obs)
        return int(sum(a.nbytes for a in arrays))

    # ------------------------------------------------------------------ storing
    def _take_slot(self) -> int:
        if not self._free_slots:
            old = self._aside_obs
            self._aside_obs = np.zeros((2 * len(old), *self.obs_shape), dtype=old.dtype)
            self._aside_obs[: len(old)] = old
            self._free_slots = list(range(len(self._aside_obs) - 1, len(old) - 1, -1))
        return self._free_slots.pop()

    def _release(self, index: int, env: int) -> None:
        slot = int(self._aside_slot[index, env])
        if slot >= 0:
            self._free_slots.append(slot)
            self._aside_slot[index, env] = -1

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store one step of every environment (same arguments as SB3's ``add``).

        :raises ValueError: if ``done`` is not all zero (a continuing task has no terminal
            state; SB3's ``ReplayBuffer`` stores episodic transitions).
        """
        if np.any(done):
            raise ValueError(
                "CompactReplayBuffer stores continuing transitions: done must be 0, got "
                f"{np.asarray(done).tolist()} (use SB3's ReplayBuffer for terminal states)"
            )
        pos = self.pos
        obs = np.asarray(obs, dtype=self.observations.dtype).reshape((self.n_envs, *self.obs_shape))
        next_obs = np.asarray(next_obs, dtype=self.observations.dtype).reshape(
            (self.n_envs, *self.obs_shape)
        )
        prev = (pos - 1) % self.buffer_size
        has_prev = (self.full or pos > 0) and prev != pos
        for env in range(self.n_envs):
            if has_prev:
                # the previous transition's next observation is now stored as obs[pos]
                slot = int(self._aside_slot[prev, env])
                if slot >= 0 and (self._aside_obs[slot] == obs[env]).all():
                    self._release(prev, env)
            if self.full:
                self._release(pos, env)  # the transition overwritten here
        self.observations[pos] = obs
        self.actions[pos] = np.asarray(action).reshape((self.n_envs, self.action_dim))
        self.rewards[pos] = np.asarray(reward).reshape(self.n_envs)
        for env in range(self.n_envs):
            # kept until the next observation of this environment shows that it is the same
            slot = self._take_slot()
            self._aside_obs[slot] = next_obs[env]
            self._aside_slot[pos, env] = slot
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full = True
            self.pos = 0

    def reset(self) -> None:
        """Empty the buffer."""
        super().reset()
        self._aside_slot.fill(-1)
        self._free_slots = list(range(len(self._aside_obs) - 1, -1, -1))

    # ------------------------------------------------------------------ sampling
    def _next_obs(self, batch_inds: np.ndarray, env_indices: np.ndarray) -> np.ndarray:
        next_obs = self.observations[(batch_inds + 1) % self.buffer_size, env_indices]
        slots = self._aside_slot[batch_inds, env_indices]
        aside = slots >= 0
        if aside.any():
            next_obs[aside] = self._aside_obs[slots[aside]]
        return next_obs

    def _get_samples(
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> ReplayBufferSamples:
        # the same draw as SB3's ReplayBuffer._get_samples (its legacy global RNG, on purpose)
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))  # noqa: NPY002
        obs = self._normalize_obs(self.observations[batch_inds, env_indices], env)
        actions = self.actions[batch_inds, env_indices]
        dones = np.zeros((len(batch_inds), 1), dtype=np.float32)
        if getattr(self, "n_steps", 1) == 1:  # (a buffer pickled before n_steps has none)
            next_obs = self._normalize_obs(self._next_obs(batch_inds, env_indices), env)
            rewards = self._normalize_reward(
                self.rewards[batch_inds, env_indices].reshape(-1, 1), env
            )
            # fancy indexing already made fresh arrays: no second copy
            arrays = (obs, actions, next_obs, dones, rewards)
            return ReplayBufferSamples(*(self.to_torch(a, copy=False) for a in arrays))  # type: ignore[arg-type]
        last, rewards, discounts = self._n_step_sums(batch_inds, env_indices, env)
        next_obs = self._normalize_obs(self._next_obs(last, env_indices), env)
        return ReplayBufferSamples(
            observations=self.to_torch(obs, copy=False),  # type: ignore[arg-type]
            actions=self.to_torch(actions, copy=False),
            next_observations=self.to_torch(next_obs, copy=False),  # type: ignore[arg-type]
            dones=self.to_torch(dones, copy=False),
            rewards=self.to_torch(rewards, copy=False),
            discounts=self.to_torch(discounts, copy=False),
        )

    def _n_step_sums(
        self, batch_inds: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each sample: the index of its last summed transition ``t+m−1``,
        ``Σ_{k<m} γ^k·r_{t+k}`` and ``γ^m`` (both ``(batch, 1)`` float32)."""
        steps = np.arange(self.n_steps)
        rows = (batch_inds[:, None] + steps) % self.buffer_size  # [batch, n]
        envs = env_indices[:, None]
        # the sum stops at the first transition whose next observation is kept aside (a
        # time-based reset or the newest one): the stream does not go on from there
        stops = self._aside_slot[rows, envs] >= 0
        stops[:, -1] = True
        m = stops.argmax(axis=1) + 1  # rewards summed, 1 … n
        rewards = self._normalize_reward(self.rewards[rows, envs], env)
        weights = np.where(steps < m[:, None], self.gamma**steps, 0.0)
        n_step_rewards = (rewards * weights).sum(axis=1, keepdims=True, dtype=np.float64)
        discounts = (self.gamma ** m[:, None]).astype(np.float32)
        return (batch_inds + m - 1) % self.buffer_size, n_step_rewards.astype(np.float32), discounts


class _NextObservations:
    """``buffer.next_observations[key]`` as if SB3's array were there (read-only)."""

    def __init__(self, buffer: CompactReplayBuffer) -> None:
        self._buffer = buffer
        self.shape = buffer.observations.shape
        self.dtype = buffer.observations.dtype
        self.ndim = len(self.shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        buf = self._buffer
        key = key if isinstance(key, tuple) else (key,)
        rows = np.arange(buf.buffer_size)[key[0]]
        scalar = np.ndim(rows) == 0
        rows = np.atleast_1d(rows)
        envs = np.arange(buf.n_envs)
        grid_rows = np.repeat(rows, buf.n_envs)
        grid_envs = np.tile(envs, len(rows))
        out = buf._next_obs(grid_rows, grid_envs).reshape((len(rows), *self.shape[1:]))
        if scalar:
            return out[0][key[1:]]
        return out[(slice(None), *key[1:])]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        out = self[:]
        return out if dtype is None else out.astype(dtype)
