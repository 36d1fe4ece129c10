"""BallPullUp (simulated ball pull-up, appendix A.5) and the image features extractors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import SAC
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from sb3_continuing.common.extractors import (
    ResNet18,
    ResNet18Extractor,
    SmallCNNExtractor,
)
from wrappers import make_env
from wrappers.tasks.ball_pull_up import BallPullUp


def _ik(env: BallPullUp, target: np.ndarray) -> np.ndarray:
    """Joint angles (elbow q2 > 0) that put the cursor at ``target``."""
    l1, l2 = env.link_lengths
    d = target - env.base
    cos_q2 = (d @ d - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = math.acos(cos_q2)
    q1 = math.atan2(d[1], d[0]) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return np.array([q1, q2])


def _place(env: BallPullUp, ball: tuple[float, float], cursor: tuple[float, float]) -> None:
    env.ball_pos = np.array(ball, dtype=float)
    env.ball_vel = np.zeros(2)
    env.qpos = _ik(env, np.array(cursor))
    env.qvel = np.zeros(2)
    env.cursor = env.cursor_of(env.qpos)
    np.testing.assert_allclose(env.cursor, cursor, atol=1e-9)


# ---------------------------------------------------------------------- construction and API
@pytest.mark.parametrize(
    ("name", "limit"), [("BallPullUp-reset", 250), ("BallPullUp-noreset", None)]
)
def test_constructs_both_ways_and_steps_500_random_actions(name: str, limit: int | None) -> None:
    env = make_env(name)
    assert env.spec is not None
    assert env.spec.max_episode_steps == limit
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    truncations = []
    for t in range(500):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert reward in (1.0, -10.0)
        assert info["original_reward"] == reward
        assert info["ball_above_line"] == (reward == 1.0)
        assert not terminated
        if truncated:
            truncations.append(t + 1)
            obs, _ = env.reset()
    assert truncations == ([250, 500] if limit else [])


def test_gymnasium_and_sb3_checkers_pass() -> None:
    gym_check_env(make_env("BallPullUp-noreset", render_mode="rgb_array").unwrapped)
    sb3_check_env(make_env("BallPullUp-noreset"), warn=True)


def test_observation_layout() -> None:
    env = BallPullUp()
    assert env.observation_space["image"] == spaces.Box(0, 255, (84, 84, 3), np.uint8)
    obs, _ = env.reset(seed=3)
    np.testing.assert_allclose(obs["proprio"], [0.644, 1.966, 0.0, 0.0], atol=1e-6)
    # The home pose points the cursor at the screen's centre.
    np.testing.assert_allclose(env.cursor, [0.5, 0.5], atol=2e-3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"image_size": 4}, "image_size must be an integer >= 8"),
        ({"render_mode": "human"}, "render_mode must be None or 'rgb_array'"),
        ({"line_height": 1.5}, "line_height must be in \\(0, 1\\)"),
        ({"dt": 0.0}, "dt must be a finite number > 0"),
        ({"home_pose": (5.0, 0.0)}, "home_pose must be two angles within joint_limits"),
        ({"joint_limits": ((1.0, 0.0), (0.0, 1.0))}, "joint_limits must be"),
    ],
)
def test_bad_arguments_raise(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BallPullUp(**kwargs)


def test_bad_options_raise() -> None:
    with pytest.raises(TypeError, match="options must be a dict"):
        BallPullUp().reset(options=[1])  # type: ignore[arg-type]


# ---------------------------------------------------------------------- physics and reward
def test_ball_falls_without_input_as_computed_by_hand() -> None:
    env = BallPullUp()
    env.reset(seed=0)
    _place(env, ball=(0.3, 0.8), cursor=(0.7, 0.5))  # cursor far away and at rest
    y, v, dt = 0.8, 0.0, 0.04
    for _ in range(10):
        _, reward, *_ = env.step(np.zeros(2))
        v += (-1.0 - 0.5 * v) * dt  # gravity 1, drag 0.5, semi-implicit Euler
        y += v * dt
        assert reward == 1.0
    assert env.ball_pos[1] == pytest.approx(y, abs=1e-12)
    assert env.ball_pos[0] == pytest.approx(0.3, abs=1e-12)
    assert y < 0.8 - 0.07  # it fell about g·t²/2 = 0.08 in 0.4 s
    # Left alone it ends up on the floor, below the line: -10 per step.
    for _ in range(100):
        _, reward, *_ = env.step(np.zeros(2))
    assert reward == -10.0
    assert env.ball_pos[1] == pytest.approx(env.ball_radius, abs=0.01)


def _sweep(env: BallPullUp, direction: float, steps: int) -> None:
    """Move the cursor vertically (direction +1 up, -1 down) at the arm's full speed."""
    for _ in range(steps):
        qdot = np.linalg.solve(env.jacobian(env.qpos), np.array([0.0, direction]))
        env.step(qdot / np.abs(qdot).max())


def test_ball_rises_when_the_cursor_sweeps_up_under_it() -> None:
    env = BallPullUp()
    env.reset(seed=0)
    _place(env, ball=(0.5, 0.2), cursor=(0.5, 0.1))  # ball below the line, cursor under it
    _sweep(env, +1.0, steps=10)
    assert env.ball_vel[1] > 0.3
    assert env.ball_pos[1] > 0.28  # pushed above the line (0.25) from 0.2
    assert env.step(np.zeros(2))[1] == 1.0

    # Sweeping down over it pushes it down faster than gravity alone.
    falling = BallPullUp()
    falling.reset(seed=0)
    _place(falling, ball=(0.5, 0.6), cursor=(0.5, 0.7))
    pushed = BallPullUp()
    pushed.reset(seed=0)
    _place(pushed, ball=(0.5, 0.6), cursor=(0.5, 0.7))
    _sweep(pushed, -1.0, steps=5)
    for _ in range(5):
        falling.step(np.zeros(2))
    assert pushed.ball_pos[1] < falling.ball_pos[1] - 0.01


def test_cursor_far_from_the_ball_does_not_push_it() -> None:
    moving, still = BallPullUp(), BallPullUp()
    for env in (moving, still):
        env.reset(seed=0)
        _place(env, ball=(0.15, 0.8), cursor=(0.7, 0.3))
    _sweep(moving, +1.0, steps=8)  # the cursor rises from 0.3 but stays > 0.15 away
    for _ in range(8):
        still.step(np.zeros(2))
    assert np.linalg.norm(moving.cursor - moving.ball_pos) > moving.push_radius
    np.testing.assert_array_equal(moving.ball_pos, still.ball_pos)


def test_reward_rule_at_the_line() -> None:
    env = BallPullUp()
    env.reset(seed=0)
    _place(env, ball=(0.3, 0.26), cursor=(0.8, 0.6))
    assert env.step(np.zeros(2))[1] == 1.0  # falls 0.0016 in one step: still above 0.25
    _place(env, ball=(0.3, 0.24), cursor=(0.8, 0.6))
    assert env.step(np.zeros(2))[1] == -10.0


def test_joint_limit_stops_the_joint() -> None:
    env = BallPullUp()
    env.reset(seed=0)
    for _ in range(200):
        obs, *_ = env.step(np.array([0.0, 1.0]))
    assert env.qpos[1] == 3.0
    assert env.qvel[1] == 0.0
    assert obs["proprio"][1] == pytest.approx(3.0)


# ---------------------------------------------------------------------- image
def test_image_shows_the_ball_and_changes_when_it_moves() -> None:
    env = BallPullUp(render_mode="rgb_array")
    env.reset(seed=0)
    _place(env, ball=(0.5, 0.75), cursor=(0.2, 0.5))
    image = env._get_obs()["image"]
    # Pixel (row, col) = ((1 - y)·84, x·84): the ball's centre is white, the background dark.
    np.testing.assert_array_equal(image[21, 42], [240, 240, 240])
    np.testing.assert_array_equal(image[5, 5], [25, 25, 30])
    assert image[63, 10, 0] > 150  # the red line at y = 0.25 (row 63)
    assert image[63, 10, 1] < 100
    obs, *_ = env.step(np.zeros(2))  # the ball falls 0.0016: the picture changes
    assert not np.array_equal(obs["image"], image)
    env.ball_pos = np.array([0.5, 0.4])
    moved = env._get_obs()["image"]
    np.testing.assert_array_equal(moved[21, 42], [25, 25, 30])
    np.testing.assert_array_equal(moved[50, 42], [240, 240, 240])
    frame = env.render()
    assert frame is not None
    assert frame.shape == (256, 256, 3)
    assert frame.dtype == np.uint8


# ---------------------------------------------------------------------- resets and state
def test_reset_moves_only_the_arm() -> None:
    env = make_env("BallPullUp-reset")
    env.reset(seed=1)
    task = env.unwrapped
    assert isinstance(task, BallPullUp)
    env.action_space.seed(1)
    for _ in range(250):
        *_, truncated, _ = env.step(env.action_space.sample())
    assert truncated
    ball_pos, ball_vel = task.ball_pos.copy(), task.ball_vel.copy()
    assert np.linalg.norm(task.qpos - task.home_pose) > 0.1
    obs, _ = env.reset()
    np.testing.assert_array_equal(task.ball_pos, ball_pos)
    np.testing.assert_array_equal(task.ball_vel, ball_vel)
    np.testing.assert_array_equal(obs["proprio"], np.r_[task.home_pose, 0, 0].astype(np.float32))
    # A seeded reset restarts the whole task, reproducibly; new_ball re-places the ball.
    first, _ = env.reset(seed=7)
    again, _ = env.reset(seed=7)
    np.testing.assert_array_equal(first["image"], again["image"])
    before = task.ball_pos.copy()
    env.reset(options={"new_ball": True})
    assert not np.array_equal(task.ball_pos, before)


def test_deterministic_given_the_seed_and_state_round_trip() -> None:
    a, b = BallPullUp(), BallPullUp()
    a.reset(seed=5)
    b.reset(seed=5)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(60, 2))
    for act in actions[:30]:
        a.step(act)
        b.step(act)
    state = a.get_task_state()
    out_a = [a.step(act)[0] for act in actions[30:]]
    a.set_task_state(state)
    out_again = [a.step(act)[0] for act in actions[30:]]
    out_b = [b.step(act)[0] for act in actions[30:]]
    for x, y, z in zip(out_a, out_again, out_b, strict=True):
        np.testing.assert_array_equal(x["image"], y["image"])
        np.testing.assert_array_equal(x["proprio"], z["proprio"])
        np.testing.assert_array_equal(x["image"], z["image"])


# ---------------------------------------------------------------------- extractors
def _transposed_space() -> spaces.Dict:
    return spaces.Dict(
        {
            "image": spaces.Box(0, 255, (3, 84, 84), np.uint8),
            "proprio": spaces.Box(-4, 4, (4,), np.float32),
        }
    )


def test_resnet18_has_resnet18s_parameter_count() -> None:
    # torchvision's resnet18 has 11,689,512 parameters, of which the 1000-way classifier holds
    # 512·1000 + 1000 = 513,000: the trunk has 11,176,512.
    assert sum(p.numel() for p in ResNet18(3, 64, "batch").parameters()) == 11_176_512


@pytest.mark.parametrize(
    ("cls", "kwargs"),
    [
        (SmallCNNExtractor, {}),
        (ResNet18Extractor, {"width": 8}),
        (ResNet18Extractor, {"width": 8, "norm": "group", "image_features_dim": 32}),
    ],
)
def test_extractor_output_shapes(cls: type, kwargs: dict) -> None:
    extractor = cls(_transposed_space(), proprio_net_arch=(32, 16), **kwargs)
    dim = kwargs.get("image_features_dim", 256) + 16
    assert extractor.features_dim == dim
    batch = {"image": th.rand(5, 3, 84, 84), "proprio": th.randn(5, 4)}
    assert extractor(batch).shape == (5, dim)


def test_extractor_accepts_channel_last_images_and_rejects_bad_spaces() -> None:
    space = make_env("BallPullUp-noreset").observation_space
    extractor = SmallCNNExtractor(space, image_features_dim=8, proprio_net_arch=())
    assert extractor.features_dim == 8 + 4
    out = extractor({"image": th.rand(2, 84, 84, 3), "proprio": th.zeros(2, 4)})
    assert out.shape == (2, 12)
    with pytest.raises(TypeError, match="needs a Dict observation space"):
        SmallCNNExtractor(spaces.Box(0, 1, (4,)))
    with pytest.raises(ValueError, match="found no image key"):
        SmallCNNExtractor(spaces.Dict({"x": spaces.Box(0, 1, (4,))}))
    with pytest.raises(ValueError, match="norm must be one of"):
        ResNet18Extractor(_transposed_space(), norm="layer")


def _sac_100_steps(cls: type, kwargs: dict) -> SAC:
    model = SAC(
        "MultiInputPolicy",
        make_env("BallPullUp-noreset"),
        policy_kwargs={"features_extractor_class": cls, "features_extractor_kwargs": kwargs},
        buffer_size=500,
        learning_starts=50,
        batch_size=16,
        seed=0,
    )
    model.learn(100)
    assert model.num_timesteps == 100
    assert isinstance(model.actor.features_extractor, cls)
    # SB3 transposed the channel-last image for the extractor.
    assert model.observation_space["image"].shape == (3, 84, 84)  # type: ignore[index]
    return model


def test_sac_runs_with_the_small_cnn() -> None:
    model = _sac_100_steps(SmallCNNExtractor, {})
    obs = make_env("BallPullUp-noreset").reset(seed=0)[0]
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2,)


def test_sac_runs_with_a_narrow_resnet18() -> None:
    _sac_100_steps(ResNet18Extractor, {"width": 4})


@pytest.mark.slow
def test_sac_runs_with_the_full_resnet18() -> None:
    # About 200 s on one core (50 gradient steps of batch 16 through four ResNet-18 passes).
    _sac_100_steps(ResNet18Extractor, {})


def test_wrappers_state_round_trip() -> None:
    from wrappers.state import get_env_state, set_env_state

    a, b = make_env("BallPullUp-reset"), make_env("BallPullUp-reset")
    a.reset(seed=2)
    b.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(260, 2)).astype(np.float32)
    for act in actions[:200]:
        a.step(act)
    set_env_state(b, get_env_state(a))
    for act in actions[200:]:  # across the time-based reset at step 250
        oa, ra, _, ta, _ = a.step(act)
        ob, rb, _, tb, _ = b.step(act)
        np.testing.assert_array_equal(oa["image"], ob["image"])
        np.testing.assert_array_equal(oa["proprio"], ob["proprio"])
        assert (ra, ta) == (rb, tb)
        if ta:
            np.testing.assert_array_equal(a.reset()[0]["image"], b.reset()[0]["image"])
