"""CompactReplayBuffer: SB3's samples on the same stream, in less memory."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC
from sb3_continuing.common.buffers import CompactReplayBuffer

OBS = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64)
ACT = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def _stream(steps: int, n_envs: int, seed: int = 0):
    """``(obs, next_obs, action, reward, done, infos)`` of ``n_envs`` continuing streams with
    state-based resets (next_obs = reset state = next obs) and time-based resets (next_obs = s_T,
    the next obs is a fresh reset state)."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n_envs, 3))
    for _ in range(steps):
        new_obs = rng.normal(size=(n_envs, 3))  # state after the step, or after a reset
        next_obs = new_obs.copy()
        kinds = rng.choice(3, size=n_envs, p=[0.7, 0.15, 0.15])  # 0 step, 1 state, 2 time reset
        infos = [{} for _ in range(n_envs)]
        for env in np.flatnonzero(kinds == 2):
            next_obs[env] = rng.normal(size=3)  # s_T, never seen as an observation
            infos[env]["TimeLimit.truncated"] = True
        action = rng.uniform(-1, 1, size=(n_envs, 2)).astype(np.float32)
        reward = rng.normal(size=n_envs).astype(np.float32)
        yield obs, next_obs, action, reward, np.zeros(n_envs, dtype=np.float32), infos
        obs = new_obs


def _assert_same_samples(plain: ReplayBuffer, compact: CompactReplayBuffer, seed: int) -> None:
    np.random.seed(seed)  # noqa: NPY002 (SB3 samples from the legacy global RNG)
    a = plain.sample(64)
    np.random.seed(seed)  # noqa: NPY002 (SB3 samples from the legacy global RNG)
    b = compact.sample(64)
    for name in ("observations", "actions", "next_observations", "dones", "rewards"):
        x, y = getattr(a, name), getattr(b, name)
        assert y.dtype == th.float32, name
        th.testing.assert_close(x.float(), y, rtol=0, atol=0, msg=name)


@pytest.mark.parametrize("n_envs", [1, 2])
def test_samples_equal_sb3_buffer_through_wrap_around(n_envs: int) -> None:
    size = 7 * n_envs  # 7 rows: the ring wraps several times in 40 steps
    plain = ReplayBuffer(size, OBS, ACT, device="cpu", n_envs=n_envs)
    compact = CompactReplayBuffer(size, OBS, ACT, device="cpu", n_envs=n_envs)
    for t, step in enumerate(_stream(40, n_envs, seed=n_envs)):
        plain.add(*step)
        compact.add(*step)
        assert (compact.pos, compact.full) == (plain.pos, plain.full)
        _assert_same_samples(plain, compact, seed=t)
    # every stored next observation, not only the sampled ones
    np.testing.assert_array_equal(
        compact.next_observations[:], plain.next_observations.astype(np.float32)
    )
    np.testing.assert_array_equal(compact.observations, plain.observations.astype(np.float32))


def test_only_time_based_resets_and_the_newest_step_are_kept_aside() -> None:
    compact = CompactReplayBuffer(100, OBS, ACT, device="cpu")
    obs = np.zeros((1, 3))
    time_resets = 0
    for t in range(60):
        new_obs = np.full((1, 3), t + 1.0)
        next_obs = new_obs.copy()
        if t % 20 == 9:  # a time-based reset: s_T kept aside
            next_obs[:] = -1.0 - t
            time_resets += 1
        compact.add(obs, next_obs, np.zeros((1, 2)), np.zeros(1), np.zeros(1), [{}])
        obs = new_obs
    assert compact.n_aside == time_resets + 1  # 3 resets, and the newest transition
    # a 1e6-slot Humanoid buffer: observations, actions, rewards, the slot index; < 1.47 GB
    expected = 100 * (3 * 4 + 2 * 4 + 4 + 4) + 16 * 3 * 4
    assert compact.nbytes == expected
    np.testing.assert_array_equal(compact.next_observations[29, 0], [-30.0] * 3)
    np.testing.assert_array_equal(compact.next_observations[59, 0], [60.0] * 3)  # newest


def test_a_stream_that_is_never_continuous_still_samples_right() -> None:
    plain = ReplayBuffer(50, OBS, ACT, device="cpu")
    compact = CompactReplayBuffer(50, OBS, ACT, device="cpu")
    rng = np.random.default_rng(3)
    for _ in range(80):  # obs and next_obs unrelated: every next obs goes aside (pool grows)
        step = (rng.normal(size=(1, 3)), rng.normal(size=(1, 3)), np.zeros((1, 2)), np.ones(1))
        plain.add(*step, np.zeros(1), [{}])
        compact.add(*step, np.zeros(1), [{}])
    assert compact.n_aside == 50  # overwritten transitions gave their slots back
    _assert_same_samples(plain, compact, seed=1)


def test_humanoid_sized_buffer_fits_in_1_5_gb() -> None:
    obs = spaces.Box(-np.inf, np.inf, shape=(348,), dtype=np.float64)
    act = spaces.Box(-0.4, 0.4, shape=(17,), dtype=np.float32)
    compact = CompactReplayBuffer(1_000_000, obs, act, device="cpu")  # pages untouched: cheap
    # (348 + 17 + 1) float32 + one int32 slot index per transition
    assert compact.nbytes == 1_000_000 * (348 + 17 + 1 + 1) * 4 + 16 * 348 * 4
    assert compact.nbytes < 1.5e9


def test_refusals_name_the_culprit() -> None:
    with pytest.raises(TypeError, match="Box observation space, got Dict"):
        CompactReplayBuffer(10, spaces.Dict({"a": OBS}), ACT)
    with pytest.raises(ValueError, match="optimize_memory_usage must be False"):
        CompactReplayBuffer(10, OBS, ACT, optimize_memory_usage=True)
    buf = CompactReplayBuffer(10, OBS, ACT)
    with pytest.raises(ValueError, match="done must be 0"):
        buf.add(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 2)), np.zeros(1), np.ones(1), [{}])


def _model(
    env: gym.Env, buffer_class: type[ReplayBuffer] | None, policy: str = "MlpPolicy"
) -> ContinuingSAC:
    return ContinuingSAC(
        policy,
        env,
        learning_starts=10**9,  # random actions only: the two streams are the same
        buffer_size=150,
        batch_size=8,
        policy_kwargs=dict(net_arch=[8]),
        replay_buffer_class=buffer_class,
        seed=0,
    )


def test_continuing_sac_stream_with_both_reset_kinds_samples_as_sb3() -> None:
    """Hopper falls (state-based resets) and a 60-step time limit (time-based resets)."""
    models = [
        _model(gym.wrappers.TimeLimit(gym.make("Hopper-v5"), 60), cls)
        for cls in (ReplayBuffer, None)
    ]
    for m in models:
        m.learn(400)  # 400 > 150: the ring wraps
    plain, compact = (m.replay_buffer for m in models)
    assert isinstance(compact, CompactReplayBuffer)
    assert models[1].step_metrics.state_resets > 0
    assert models[1].step_metrics.time_resets > 0
    assert 1 <= compact.n_aside <= 1 + 150 // 60 + 1
    for seed in range(3):
        _assert_same_samples(plain, compact, seed)


def test_default_buffer_of_continuing_sac_and_its_fallbacks() -> None:
    assert isinstance(_model(CountingEnv(), None).replay_buffer, CompactReplayBuffer)
    assert type(_model(CountingEnv(), ReplayBuffer).replay_buffer) is ReplayBuffer
    dict_env = gym.wrappers.TransformObservation(
        CountingEnv(), lambda o: {"x": o}, spaces.Dict({"x": CountingEnv().observation_space})
    )
    assert type(_model(dict_env, None, "MultiInputPolicy").replay_buffer) is DictReplayBuffer


def test_save_and_load_replay_buffer_round_trip(tmp_path) -> None:
    env = gym.wrappers.TimeLimit(CountingEnv(), 7)
    model = _model(env, None)
    model.learn(30)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    other = _model(gym.wrappers.TimeLimit(CountingEnv(), 7), None)
    other.load_replay_buffer(tmp_path / "buffer.pkl")
    a, b = model.replay_buffer, other.replay_buffer
    assert isinstance(b, CompactReplayBuffer)
    assert (b.pos, b.full, b.n_aside) == (a.pos, a.full, a.n_aside)
    np.testing.assert_array_equal(b.next_observations[:30], a.next_observations[:30])
    np.testing.assert_array_equal(b.next_observations[6, 0], [7, 0])  # s_T of the time limit
    np.random.seed(0)  # noqa: NPY002
    x = a.sample(16)
    np.random.seed(0)  # noqa: NPY002
    y = b.sample(16)
    th.testing.assert_close(x.next_observations, y.next_observations)
