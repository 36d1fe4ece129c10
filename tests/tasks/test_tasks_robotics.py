"""ContinuingFetchReach(01) and ContinuingPointMaze (Gymnasium-Robotics), on real MuJoCo physics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from wrappers import make_env
from wrappers.state import get_env_state, set_env_state
from wrappers.tasks.fetch_reach import ContinuingFetchReach
from wrappers.tasks.point_maze import ContinuingPointMaze

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity")


def _steps_500_random(name: str, period: int | None, rewards: set, originals: set) -> gym.Env:
    env = make_env(name)
    assert env.spec is not None
    assert env.spec.max_episode_steps == period
    env.reset(seed=0)
    env.action_space.seed(0)
    truncations = []
    for t in range(500):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert reward in rewards
        assert info["original_reward"] in originals
        assert info["goal_reached"] == (reward == 100.0)
        assert not terminated
        if truncated:
            truncations.append(t + 1)
            env.reset()
    assert truncations == (list(range(period, 501, period)) if period else [])
    return env


# ====================================================================== FetchReach
@pytest.mark.parametrize(
    ("name", "period", "threshold"),
    [
        ("ContinuingFetchReach-reset", 50, 0.05),
        ("ContinuingFetchReach-noreset", None, 0.05),
        ("ContinuingFetchReach01-reset", 50, 0.1),
        ("ContinuingFetchReach01-noreset", None, 0.1),
    ],
)
def test_fetch_constructs_both_ways_and_steps_500_random_actions(
    name: str, period: int | None, threshold: float
) -> None:
    env = _steps_500_random(name, period, {0.0, 100.0}, {0.0, -1.0})
    assert env.unwrapped.distance_threshold == threshold  # type: ignore[attr-defined]


def _far_goal_fetch(seed: int = 0) -> gym.Env:
    """A Fetch task whose goal is far from the start, so that no random step reaches it."""
    env = make_env("ContinuingFetchReach-noreset")
    obs, _ = env.reset(seed=seed)
    env.unwrapped.goal = obs["achieved_goal"] + np.array([0.15, -0.15, 0.1])  # type: ignore[attr-defined]
    return env


def test_fetch_passes_the_checkers() -> None:
    env = _far_goal_fetch()
    sb3_check_env(env.unwrapped)  # SB3 checks a GoalEnv's compute_reward on the base env
    gym_check_env(make_env("ContinuingFetchReach-noreset").unwrapped, skip_render_check=True)


def _settle(env: gym.Env) -> np.ndarray:
    """One zero-action step; returns where the gripper is (it stays there under zero action)."""
    obs, *_ = env.step(np.zeros(4, dtype=np.float32))
    return obs["achieved_goal"]


@pytest.mark.parametrize(
    ("name", "offset", "reached"),
    [
        ("ContinuingFetchReach-noreset", 0.04, True),
        ("ContinuingFetchReach-noreset", 0.07, False),
        ("ContinuingFetchReach01-noreset", 0.07, True),
        ("ContinuingFetchReach01-noreset", 0.12, False),
    ],
)
def test_fetch_reach_pays_100_and_shows_the_new_goal(
    name: str, offset: float, reached: bool
) -> None:
    env = make_env(name)
    env.reset(seed=1)
    task = env.unwrapped
    assert isinstance(task, ContinuingFetchReach)
    grip = _settle(env)
    goal = grip + np.array([offset, 0.0, 0.0])
    task.goal = goal.copy()
    obs, reward, _, _, info = env.step(np.zeros(4, dtype=np.float32))
    assert info["distance"] == pytest.approx(offset, abs=2e-3)
    assert info["goal_reached"] is reached
    assert reward == (100.0 if reached else 0.0)
    assert info["original_reward"] == (0.0 if reached else -1.0)
    np.testing.assert_allclose(obs["achieved_goal"], grip, atol=2e-3)
    if reached:
        assert info["reaches"] == 1
        assert not np.allclose(obs["desired_goal"], goal)  # the new goal, already
        np.testing.assert_array_equal(obs["desired_goal"], task.goal)
        start = task.initial_gripper_xpos
        assert np.all(np.abs(obs["desired_goal"] - start) <= 0.15 + 1e-9)
    else:
        np.testing.assert_array_equal(obs["desired_goal"], goal)
    # compute_reward is the continuing reward, vectorized.
    rewards = task.compute_reward(np.stack([grip, grip]), np.stack([goal, grip + 1.0]), None)
    np.testing.assert_array_equal(rewards, [100.0 if reached else 0.0, 0.0])


def test_fetch_reset_moves_only_the_robot() -> None:
    env = make_env("ContinuingFetchReach-reset")
    obs, _ = env.reset(seed=2)
    task = env.unwrapped
    start = obs["achieved_goal"].copy()
    task.goal = start + np.array([0.0, 0.3, 0.2])  # out of reach of random actions  # type: ignore[attr-defined]
    goal = task.goal.copy()  # type: ignore[attr-defined]
    env.action_space.seed(2)
    for _ in range(50):
        obs, _, _, truncated, _ = env.step(env.action_space.sample())
    assert truncated
    assert np.linalg.norm(obs["achieved_goal"] - start) > 0.05
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs["desired_goal"], goal)
    np.testing.assert_allclose(obs["achieved_goal"], start, atol=1e-6)
    # A seeded reset restarts the task: the goal is drawn again, reproducibly.
    first, _ = env.reset(seed=5)
    again, _ = env.reset(seed=5)
    np.testing.assert_array_equal(first["desired_goal"], again["desired_goal"])
    assert not np.array_equal(first["desired_goal"], goal)
    env.reset(options={"new_goal": True})
    assert not np.array_equal(task.goal, first["desired_goal"])  # type: ignore[attr-defined]


DIRECTIONS = [
    (1, 0, 0),
    (-1, 0, 0),
    (0, 1, 0),
    (0, -1, 0),
    (0, 0, 1),
    (0, 0, -1),
    (1, 1, 1),
    (-1, -1, 1),
]


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_fetch_gripper_cannot_leave_the_box(direction: tuple[int, int, int]) -> None:
    env = _far_goal_fetch()
    task = env.unwrapped
    assert isinstance(task, ContinuingFetchReach)
    np.testing.assert_allclose(task.box_low, [1.05, 0.4, 0.4])
    np.testing.assert_allclose(task.box_high, [1.55, 1.1, 0.8])
    action = np.array([*direction, 0.0], dtype=np.float32)
    for _ in range(40):
        obs, *_ = env.step(action)
        grip = obs["achieved_goal"]
        # the gripper follows its clipped target through a soft weld: at most ~4 mm outside
        assert np.all(grip >= task.box_low - 5e-3), grip
        assert np.all(grip <= task.box_high + 5e-3), grip
    # Pushed along one axis, it got to the face (the box, not the arm's reach, stopped it),
    # except the table top, which the fingers touch about 2 cm above the grip site.
    if sum(map(abs, direction)) != 1:
        return
    for axis, sign in enumerate(direction):
        if sign > 0:
            assert grip[axis] == pytest.approx(task.box_high[axis], abs=0.01)
        elif sign < 0 and axis < 2:
            assert grip[axis] == pytest.approx(task.box_low[axis], abs=0.01)


def test_fetch_without_the_box_leaves_it() -> None:
    env = make_env("ContinuingFetchReach-noreset", keep_in_box=False)
    env.reset(seed=0)
    for _ in range(40):
        obs, *_ = env.step(np.array([1.0, 0.0, 1.0, 0.0], dtype=np.float32))
    assert obs["achieved_goal"][0] > 1.6
    assert obs["achieved_goal"][2] > 0.85


def test_fetch_state_round_trip() -> None:
    a, b = make_env("ContinuingFetchReach-reset"), make_env("ContinuingFetchReach-reset")
    a.reset(seed=3)
    b.reset(seed=9)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(30, 4)).astype(np.float32)
    for act in actions[:10]:
        a.step(act)
    set_env_state(b, get_env_state(a))
    for act in actions[10:]:
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
        assert ra == rb


def test_fetch_bad_arguments() -> None:
    with pytest.raises(ValueError, match="distance_threshold must be > 0"):
        ContinuingFetchReach(distance_threshold=0.0)
    with pytest.raises(TypeError, match="reward_type is fixed"):
        ContinuingFetchReach(reward_type="dense")
    with pytest.raises(TypeError, match="options must be a dict"):
        ContinuingFetchReach().reset(options="x")  # type: ignore[arg-type]


# ====================================================================== PointMaze
@pytest.mark.parametrize(
    ("name", "period"), [("ContinuingPointMaze-reset", 300), ("ContinuingPointMaze-noreset", None)]
)
def test_maze_constructs_both_ways_and_steps_500_random_actions(
    name: str, period: int | None
) -> None:
    env = _steps_500_random(name, period, {0.0, 100.0}, {0.0, 1.0})
    obs, *_ = env.step(env.action_space.sample())
    # `observation` is the ball's velocity only; its position is `achieved_goal`.
    np.testing.assert_array_equal(obs["observation"], env.unwrapped.data.qvel)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(obs["achieved_goal"], env.unwrapped.data.qpos)  # type: ignore[attr-defined]


def test_maze_passes_the_checkers() -> None:
    env = make_env("ContinuingPointMaze-noreset")
    env.reset(seed=0)
    sb3_check_env(env.unwrapped)
    gym_check_env(make_env("ContinuingPointMaze-noreset").unwrapped, skip_render_check=True)


def _place_ball(task: ContinuingPointMaze, xy: np.ndarray) -> None:
    qpos = task.data.qpos.copy()
    qpos[:2] = xy
    task.point_env.set_state(qpos, np.zeros(2))


@pytest.mark.parametrize(("offset", "reached"), [(0.0, True), (0.40, True), (0.50, False)])
def test_maze_reach_pays_100_and_shows_the_new_goal(offset: float, reached: bool) -> None:
    env = make_env("ContinuingPointMaze-noreset")
    env.reset(seed=4)
    task = env.unwrapped
    assert isinstance(task, ContinuingPointMaze)
    goal = task.goal.copy()
    _place_ball(task, goal + np.array([0.0, offset]))
    obs, reward, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["distance"] == pytest.approx(offset, abs=1e-6)
    assert reward == (100.0 if reached else 0.0)
    assert info["original_reward"] == (1.0 if reached else 0.0)
    assert info["goal_reached"] is reached
    if reached:
        assert not np.array_equal(obs["desired_goal"], goal)
        np.testing.assert_array_equal(obs["desired_goal"], task.goal)
        assert np.linalg.norm(obs["desired_goal"] - obs["achieved_goal"]) > 0.45
        # the model's target site (what a video shows) moved too
        np.testing.assert_allclose(
            task.point_env.model.site_pos[task.target_site_id][:2], task.goal
        )
    else:
        np.testing.assert_array_equal(obs["desired_goal"], goal)


def test_stock_continuing_maze_shows_the_old_goal_on_a_reach() -> None:
    # The reason for ContinuingPointMaze.step: Gymnasium-Robotics returns the stale goal.
    import gymnasium_robotics  # noqa: F401  (registers the maze ids)

    stock = gym.make(
        "PointMaze_Open_Diverse_G-v3", continuing_task=True, reset_target=True
    ).unwrapped
    stock.reset(seed=4)
    goal = stock.goal.copy()
    qpos = stock.data.qpos.copy()
    qpos[:2] = goal
    stock.point_env.set_state(qpos, np.zeros(2))
    obs, reward, *_ = stock.step(np.zeros(2, dtype=np.float32))
    assert reward == 1.0
    np.testing.assert_array_equal(obs["desired_goal"], goal)  # stale
    assert not np.array_equal(stock.goal, goal)


def test_maze_reset_moves_only_the_ball() -> None:
    env = make_env("ContinuingPointMaze-reset")
    env.reset(seed=6)
    task = env.unwrapped
    assert isinstance(task, ContinuingPointMaze)
    task.goal = np.array([2.0, -1.0])  # far from the reset cell
    task.update_target_site_pos()
    env.action_space.seed(6)
    for _ in range(300):
        obs, _, _, truncated, _ = env.step(env.action_space.sample())
    assert truncated
    assert np.linalg.norm(obs["achieved_goal"] - [-2.0, 1.0]) > 0.36
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs["desired_goal"], [2.0, -1.0])
    # The ball is back in the reset cell (1, 1), centre (-2, 1), with PointMaze's ±0.25 noise.
    assert np.all(np.abs(obs["achieved_goal"] - [-2.0, 1.0]) <= 0.25)
    np.testing.assert_array_equal(obs["observation"], [0.0, 0.0])
    first, _ = env.reset(seed=8)
    again, _ = env.reset(seed=8)
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])


def test_maze_state_round_trip() -> None:
    a, b = make_env("ContinuingPointMaze-noreset"), make_env("ContinuingPointMaze-noreset")
    a.reset(seed=3)
    b.reset(seed=11)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, size=(60, 2)).astype(np.float32)
    for act in actions[:20]:
        a.step(act)
    set_env_state(b, get_env_state(a))
    for act in actions[20:]:
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
        assert ra == rb


def test_maze_bad_arguments() -> None:
    with pytest.raises(TypeError, match="continuing_task is fixed"):
        ContinuingPointMaze(continuing_task=False)
    with pytest.raises(ValueError, match="at least two goal cells"):
        ContinuingPointMaze(maze_map=[[1, 1, 1], [1, "R", 1], [1, "G", 1], [1, 1, 1]])
