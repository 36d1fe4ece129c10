"""Registry, ContinuingReacher and the continuing locomotion tasks, on real MuJoCo physics."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
from gymnasium.utils.env_checker import check_env

import wrappers
from wrappers import get_spec, make_env, task_names
from wrappers.tasks.locomotion import ContinuingLocomotion
from wrappers.tasks.reacher import ContinuingReacher

CORE_TASKS = [
    "ContinuingReacher",
    "ContinuingHopper",
    "ContinuingWalker2d",
    "ContinuingAnt",
    "ContinuingHumanoid",
]
PERIODS = {"ContinuingReacher": 50, **{n: 1000 for n in CORE_TASKS[1:]}}
PENALTIES = {
    "ContinuingReacher": 0.0,
    "ContinuingHopper": 500.0,
    "ContinuingWalker2d": 100.0,
    "ContinuingAnt": 50.0,
    "ContinuingHumanoid": 50.0,
}


def _chain(env: gym.Env) -> list[gym.Env]:
    layers = [env]
    while hasattr(layers[-1], "env"):
        layers.append(layers[-1].env)
    return layers


def _time_limits(env: gym.Env) -> list[int]:
    return [w._max_episode_steps for w in _chain(env) if isinstance(w, gym.wrappers.TimeLimit)]


# ----------------------------------------------------------------------------- registry
@pytest.mark.parametrize("task", CORE_TASKS)
def test_registered_both_ways_with_design_periods(task: str) -> None:
    assert {task + "-reset", task + "-noreset"} <= set(task_names())
    spec, with_resets = get_spec(task + "-reset")
    assert with_resets
    assert spec.reset_period == PERIODS[task]
    assert spec.reset_penalty == PENALTIES[task]
    assert get_spec(task + "-noreset") == (spec, False)
    with make_env(task + "-reset") as env:
        assert _time_limits(env) == [PERIODS[task]]
        if PENALTIES[task]:
            penalties = [w.reset_penalty for w in _chain(env) if hasattr(w, "reset_penalty")]
            assert penalties == [PENALTIES[task]]
    with make_env(task + "-noreset") as env:
        assert _time_limits(env) == []
        assert env.spec is not None
        assert env.spec.max_episode_steps is None
    # Also a Gymnasium id.
    with gym.make(task + "-noreset") as env:
        assert _time_limits(env) == []


def test_unknown_name_suggests_the_closest_and_points_to_the_list() -> None:
    with pytest.raises(ValueError, match="Did you mean 'ContinuingHopper-noreset'") as err:
        make_env("ContinuingHoper-noreset")
    message = str(err.value)
    assert "Also close: ContinuingHopper-reset" in message
    assert message.endswith(f"All {len(task_names())} names: python -m wrappers.list")
    assert "\n" not in message
    assert len(message) < 300  # not every name (94 of them: ~3,500 characters)
    # a part of a name gets the names that contain it
    with pytest.raises(ValueError, match="Did you mean 'ContinuingHopper-noreset'"):
        make_env("Hopper")
    with pytest.raises(ValueError, match="unknown task 'bad'"):
        make_env("bad")
    # A base name without the suffix is unknown too, and the hint names a full one.
    with pytest.raises(ValueError, match="Did you mean 'ContinuingReacher-"):
        make_env("ContinuingReacher")


def test_asset_path_errors_name_the_shipped_assets() -> None:
    with pytest.raises(ValueError, match=r"continuing_reacher\.xml"):
        wrappers.registry.asset_path("nope.xml")


def test_kwargs_reach_the_task_constructor() -> None:
    with make_env("ContinuingHopper-noreset", reset_penalty=7.0) as env:
        assert [w.reset_penalty for w in _chain(env) if hasattr(w, "reset_penalty")] == [7.0]
    with pytest.raises(ValueError, match="reset_penalty must be >= 0"):
        make_env("ContinuingHopper-noreset", reset_penalty=-1.0)
    with pytest.raises(ValueError, match="reach_distance must be > 0"):
        make_env("ContinuingReacher-noreset", reach_distance=0.0)


# ----------------------------------------------------------------------------- time limits
def test_noreset_never_truncates_in_10000_steps() -> None:
    env = make_env("ContinuingReacher-noreset")
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(10_000, 2))
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        assert not terminated
        assert not truncated
    assert env.unwrapped.data.time > 10_000 * 0.02 - 1e-6


def test_reset_truncates_at_exactly_its_period() -> None:
    env = make_env("ContinuingReacher-reset")
    env.reset(seed=1)
    truncations = []
    for t in range(1, 151):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        if truncated:
            truncations.append(t)
            env.reset()
    assert truncations == [50, 100, 150]


# ----------------------------------------------------------------------------- Reacher
def _place_goal_at_fingertip(env: ContinuingReacher, offset=(0.0, 0.0), qvel=(0.0, 0.0)) -> None:
    """Arm at rest at a fixed pose (or moving with ``qvel``), goal at fingertip + offset."""
    qpos = env.data.qpos.copy()
    qpos[:2] = (0.7, -1.1)
    env.set_state(qpos, np.zeros(env.model.nv))
    tip = env.get_body_com("fingertip")[:2].copy()
    goal = tip + np.asarray(offset)
    env._set_goal(goal)
    v = env.data.qvel.copy()
    v[:2] = qvel
    env.set_state(env.data.qpos.copy(), v)


def test_reach_at_rest_pays_100_once_and_shows_new_goal() -> None:
    env = make_env("ContinuingReacher-noreset")
    env.reset(seed=3)
    u = env.unwrapped
    _place_goal_at_fingertip(u)
    old_goal = u.goal.copy()
    obs, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert reward == 100.0
    assert info["goal_reached"] is True
    assert info["distance"] < 1e-6
    assert info["fingertip_speed"] < 1e-6
    new_goal = u.goal
    assert np.linalg.norm(new_goal - old_goal) > 1e-3
    assert np.linalg.norm(new_goal) < 0.2
    # The returned observation already holds the new goal and the vector to it.
    np.testing.assert_allclose(obs[4:6], new_goal)
    np.testing.assert_allclose(obs[8:10], u.get_body_com("fingertip")[:2] - new_goal)
    np.testing.assert_allclose(u.data.qpos[2:], new_goal)
    # The stock reward of the step is measured against the goal in force during the step.
    assert info["original_reward"] == pytest.approx(-info["distance"], abs=1e-9)
    assert not terminated
    assert not truncated
    # Next step: the arm is far from the new goal, nothing is paid.
    _, reward, _, _, info = env.step(np.zeros(2))
    assert reward == 0.0
    assert info["goal_reached"] is False


def test_at_goal_but_moving_fast_pays_nothing() -> None:
    env = make_env("ContinuingReacher-noreset")
    env.reset(seed=3)
    u = env.unwrapped
    _place_goal_at_fingertip(u, qvel=(1.0, 0.0))
    goal = u.goal.copy()
    _, reward, _, _, info = env.step(np.zeros(2))
    assert info["distance"] < 0.05  # the distance test passes ...
    assert info["fingertip_speed"] > 0.05  # ... the speed test fails
    assert reward == 0.0
    assert not info["goal_reached"]
    np.testing.assert_array_equal(u.goal, goal)


@pytest.mark.parametrize(("offset", "expected"), [(0.06, 0.0), (0.04, 100.0)])
def test_reach_distance_threshold(offset: float, expected: float) -> None:
    env = make_env("ContinuingReacher-noreset")
    env.reset(seed=3)
    u = env.unwrapped
    _place_goal_at_fingertip(u, offset=(offset, 0.0))
    _, reward, _, _, info = env.step(np.zeros(2))
    assert info["distance"] == pytest.approx(offset, abs=1e-4)
    assert reward == expected


def test_speed_is_the_linear_part_of_fingertip_cvel() -> None:
    env = make_env("ContinuingReacher-noreset")
    env.reset(seed=3)
    u = env.unwrapped
    _place_goal_at_fingertip(u, offset=(0.3, 0.0), qvel=(0.5, -0.2))
    _, _, _, _, info = env.step(np.zeros(2))
    assert info["fingertip_speed"] == pytest.approx(
        float(np.linalg.norm(u.data.body("fingertip").cvel[3:]))
    )
    assert info["fingertip_speed"] > 0


def test_goal_survives_arm_resets_and_seed_redraws_it() -> None:
    env = make_env("ContinuingReacher-reset")
    _obs0, info0 = env.reset(seed=5)
    goal = env.unwrapped.goal.copy()
    np.testing.assert_array_equal(info0["goal"], goal)
    env.action_space.seed(5)
    truncations = [env.step(env.action_space.sample())[3] for _ in range(50)]
    assert truncations == [False] * 49 + [True]  # a time-based reset is due
    goal = env.unwrapped.goal.copy()  # (a reach during the 50 steps may have moved it)
    for _ in range(3):  # time-based resets and plain resets move the arm only
        obs, _ = env.reset()
        np.testing.assert_array_equal(obs[4:6], goal)
        np.testing.assert_array_equal(env.unwrapped.goal, goal)
        assert np.all(np.abs(np.arctan2(obs[2:4], obs[0:2])) <= 0.1 + 1e-12)
        assert np.all(np.abs(obs[6:8]) <= 0.005 + 1e-12)
    obs, _ = env.reset(seed=6)
    assert not np.allclose(obs[4:6], goal)
    obs_again, _ = env.reset(seed=6)
    np.testing.assert_array_equal(obs, obs_again)
    obs, _ = env.reset(options={"new_goal": True})
    assert not np.allclose(obs[4:6], obs_again[4:6])


def test_base_joint_limit_holds_under_constant_max_torque() -> None:
    env = make_env("ContinuingReacher-noreset")
    env.reset(seed=0)
    u = env.unwrapped
    assert tuple(u.model.jnt_range[0]) == (-3.0, 3.0)
    assert bool(u.model.jnt_limited[0])
    peak = 0.0
    for sign in (1.0, -1.0):
        for _ in range(300):
            env.step(np.array([sign, 0.0]))
            peak = max(peak, abs(float(u.data.qpos[0])))
        # Settled against the limit (soft constraint: a few mrad of give under 200 N m).
        assert abs(u.data.qpos[0] - 3.0 * sign) < 0.01
        assert abs(u.data.qvel[0]) < 1e-3
    # MuJoCo's limit is soft (time constant 2 x timestep, the stiffest allowed at dt = 0.01):
    # a full-speed impact overshoots by ~0.42 rad before it is pushed back. Unlimited (stock
    # Reacher-v5), the same 300 steps of torque turn the base joint past 1000 rad.
    assert peak < 3.5


# ----------------------------------------------------------------------------- locomotion
def test_hopper_reward_is_stock_minus_healthy_and_minus_500_on_a_fall() -> None:
    cont = make_env("ContinuingHopper-noreset")
    stock = HopperEnv()
    cont.reset(seed=11)
    stock.reset(seed=11)
    rng = np.random.default_rng(0)
    healthy_steps = 0
    for _ in range(200):
        a = rng.uniform(-1, 1, size=3)
        _, r, term, _, info = cont.step(a)
        _, r_stock, term_stock, _, _ = stock.step(a)
        assert term == term_stock
        assert info["original_reward"] == r_stock
        if term:
            break
        healthy_steps += 1
        assert r == pytest.approx(r_stock - 1.0, abs=1e-12)
        assert info["reward_healthy_removed"] == -1.0
        assert info["reward_reset_penalty"] == 0.0
    assert healthy_steps > 5

    # Hand-set fallen state: torso height 0.5 < 0.7 on both; the step falls.
    for env in (cont.unwrapped, stock):
        qpos = env.init_qpos.copy()
        qpos[1] = 0.5
        env.set_state(qpos, np.zeros(env.model.nv))
    a = np.zeros(3)
    _, r, term, _, info = cont.step(a)
    _, r_stock, term_stock, _, info_stock = stock.step(a)
    assert term
    assert term_stock
    assert info["fell"]
    assert info_stock["reward_survive"] == 0.0  # v5 pays no healthy reward on the falling step
    assert r == pytest.approx(r_stock - 500.0, abs=1e-12)
    assert info["reward_reset_penalty"] == -500.0


@pytest.mark.parametrize(
    ("task", "fallen_z", "healthy_term"),
    [
        ("ContinuingWalker2d", 0.5, 1.0),
        ("ContinuingAnt", 2.5, 1.0),
        ("ContinuingHumanoid", 0.8, 5.0),
    ],
)
def test_other_locomotion_penalties_on_hand_set_falls(
    task: str, fallen_z: float, healthy_term: float
) -> None:
    env = make_env(task + "-noreset")
    env.reset(seed=0)
    _, r, term, _, info = env.step(np.zeros(env.action_space.shape))
    assert not term
    assert r == pytest.approx(info["original_reward"] - healthy_term, abs=1e-9)
    u = env.unwrapped
    qpos = u.init_qpos.copy()
    qpos[1 if task == "ContinuingWalker2d" else 2] = fallen_z
    u.set_state(qpos, np.zeros(u.model.nv))
    _, r, term, _, info = env.step(np.zeros(env.action_space.shape))
    assert term
    assert r == pytest.approx(info["original_reward"] - PENALTIES[task], abs=1e-9)


def test_ant_health_range_is_the_authors() -> None:
    env = make_env("ContinuingAnt-noreset")
    env.reset(seed=0)
    u = env.unwrapped
    for z, healthy in ((0.29, False), (0.31, True), (1.5, True), (2.01, False)):
        qpos = u.init_qpos.copy()
        qpos[2] = z
        u.set_state(qpos, np.zeros(u.model.nv))
        assert bool(u.is_healthy) is healthy, z


def test_locomotion_wrapper_refuses_a_task_without_healthy_term() -> None:
    env = ContinuingLocomotion(gym.make("Pendulum-v1").unwrapped, reset_penalty=1.0)
    env.reset(seed=0)
    with pytest.raises(KeyError, match="reward_survive"):
        env.step(np.zeros(1))
    with pytest.raises(TypeError, match="reset_penalty must be a number"):
        ContinuingLocomotion(HopperEnv(), reset_penalty="big")  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- every task
@pytest.mark.parametrize("task", CORE_TASKS)
def test_check_env_and_500_random_steps_both_ways(task: str) -> None:
    for suffix in ("-reset", "-noreset"):
        env = make_env(task + suffix)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "is different from the unwrapped version"
            check_env(env, skip_render_check=True)
        env = make_env(task + suffix)
        env.reset(seed=0)
        env.action_space.seed(0)
        for _ in range(500 if suffix == "-noreset" else 50):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs)
            assert np.isfinite(r)
            assert "original_reward" in info
            if term or trunc:
                env.reset()
        env.close()


@pytest.mark.parametrize("task", ["ContinuingReacher", "ContinuingHopper"])
def test_renders_rgb_array_headless(task: str) -> None:
    env = make_env(task + "-noreset", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (48, 64, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()


@pytest.mark.parametrize(
    "module",
    [
        "wrappers.registry",
        "wrappers.list",
        "wrappers.state",
        "wrappers.tasks.reacher",
        "wrappers.tasks.locomotion",
        "wrappers.tasks.corridor_ant",
        "wrappers.tasks.sparse",
    ],
)
def test_docstring_examples_run(module: str) -> None:
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0
