"""DMC tasks through shimmy: names, flattening, no hidden time limit, state round trip."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from wrappers import make_env, task_names
from wrappers.state import get_env_state, set_env_state
from wrappers.tasks.dmc import DMC_TASKS, DMCTask, dmc_name, make_dmc

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity")


def test_every_listed_task_exists_in_dm_control_and_is_registered() -> None:
    from dm_control import suite

    assert set(suite.BENCHMARKING) <= set(DMC_TASKS)
    assert set(DMC_TASKS) <= set(suite.ALL_TASKS)
    names = set(task_names())
    for domain, task in DMC_TASKS:
        assert f"{dmc_name(domain, task)}-reset" in names
        assert f"{dmc_name(domain, task)}-noreset" in names
    assert "DMC-ball_in_cup-catch-noreset" in names


def test_cheetah_flattened_observation_is_dm_controls() -> None:
    env = make_env("DMC-cheetah-run-noreset")
    obs, _ = env.reset(seed=0)
    layer = env.env
    assert isinstance(layer, DMCTask)
    assert layer.observation_keys == ["position", "velocity"]
    physics = env.unwrapped._env.physics  # type: ignore[attr-defined]
    assert obs.dtype == np.float32
    assert obs.shape == (17,)
    # cheetah's "position" is qpos without the root x, "velocity" is qvel.
    np.testing.assert_array_equal(obs[:8], physics.data.qpos[1:].astype(np.float32))
    np.testing.assert_array_equal(obs[8:], physics.data.qvel.astype(np.float32))


@pytest.mark.parametrize(("suffix", "period"), [("-reset", 1000), ("-noreset", None)])
def test_cheetah_both_ways_and_no_hidden_time_limit(suffix: str, period: int | None) -> None:
    env = make_env("DMC-cheetah-run" + suffix)
    assert env.spec is not None
    assert env.spec.max_episode_steps == period
    env.reset(seed=0)
    env.action_space.seed(0)
    ends = []
    for t in range(1100):  # past dm_control's own 1000-step episode
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert 0.0 <= reward <= 1.0
        assert info["original_reward"] == reward
        assert not terminated
        if t < 500:
            assert obs in env.observation_space
        if truncated:
            ends.append(t + 1)
            env.reset()
    assert ends == ([1000] if period else [])


def test_cheetah_passes_the_checkers() -> None:
    env = make_env("DMC-cheetah-run-noreset")
    sb3_check_env(env)
    gym_check_env(env.unwrapped, skip_render_check=True)


def test_seeded_resets_are_reproducible_and_state_round_trips() -> None:
    # reacher-easy keeps its target in the model, not in qpos: the state must hold it too.
    a, b = make_env("DMC-reacher-easy-reset"), make_env("DMC-reacher-easy-reset")
    first, _ = a.reset(seed=5)
    again, _ = a.reset(seed=5)
    np.testing.assert_array_equal(first, again)
    other, _ = b.reset(seed=6)
    assert not np.array_equal(first, other)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(60, 2))
    for act in actions[:20]:
        a.step(act)
    set_env_state(b, get_env_state(a))
    for act in actions[20:]:
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    # ... and the next reset draws the same episode in both (dm_control's RandomState).
    np.testing.assert_array_equal(a.reset()[0], b.reset()[0])


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="time_limit is fixed"):
        make_dmc("cheetah", "run", task_kwargs={"time_limit": 10})
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        make_dmc("cheetah", "run", render_mode="human")


def test_renders_rgb_array_headless() -> None:
    env = make_env("DMC-cheetah-run-noreset", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None
    assert frame.shape == (240, 320, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 5  # a picture, not a blank buffer
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize(("domain", "task"), DMC_TASKS)
def test_every_dmc_task_constructs_both_ways_and_steps(domain: str, task: str) -> None:
    for suffix, period in (("-reset", 1000), ("-noreset", None)):
        env = make_env(dmc_name(domain, task) + suffix)
        assert env.spec is not None
        assert env.spec.max_episode_steps == period
        if suffix == "-noreset":
            sb3_check_env(env)
        env.reset(seed=0)
        env.action_space.seed(0)
        for _ in range(500):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert obs in env.observation_space
            assert info["original_reward"] == reward
            assert not truncated
            if terminated:
                env.reset()
        env.close()
