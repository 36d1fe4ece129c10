"""CorridorAnt, the sparse tasks and the task list / CLI, on real MuJoCo physics."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv
from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv
from gymnasium.utils.env_checker import check_env

import wrappers
from wrappers import get_spec, list_tasks, make_env
from wrappers.list import format_table, main
from wrappers.tasks.sparse import wrap_angle

TASKS = {  # name: (reset period, reset penalty)
    "CorridorAnt": (1000, 50.0),
    "SparseHalfCheetah": (1000, 0.0),
    "SparseInvertedPendulum": (1000, 0.0),
    "SparseInvertedDoublePendulum": (1000, 0.0),
}


@pytest.mark.parametrize("task", sorted(TASKS))
def test_constructs_both_ways_passes_check_env_and_steps(task: str) -> None:
    period, penalty = TASKS[task]
    spec, _ = get_spec(task + "-reset")
    assert (spec.reset_period, spec.reset_penalty) == (period, penalty)
    for suffix in ("-reset", "-noreset"):
        env = make_env(task + suffix)
        assert env.spec is not None
        assert env.spec.max_episode_steps == (period if suffix == "-reset" else None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "is different from the unwrapped version"
            check_env(env, skip_render_check=True)
        env = make_env(task + suffix)
        env.reset(seed=0)
        env.action_space.seed(0)
        for _ in range(500 if suffix == "-noreset" else 30):
            obs, _, term, trunc, info = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs)
            assert "original_reward" in info
            if task.startswith("Sparse"):
                assert not term  # no state-based resets
            if term or trunc:
                env.reset()
        env.close()


@pytest.mark.parametrize("task", ["SparseInvertedPendulum", "SparseHalfCheetah"])
def test_reset_version_truncates_at_1000_and_noreset_never(task: str) -> None:
    env = make_env(task + "-reset")
    env.reset(seed=0)
    zeros = np.zeros(env.action_space.shape)
    flags = [env.step(zeros)[3] for _ in range(1000)]
    assert flags == [False] * 999 + [True]
    env = make_env(task + "-noreset")
    env.reset(seed=0)
    assert not any(env.step(zeros)[3] for _ in range(2000))


# ----------------------------------------------------------------------------- CorridorAnt
def _push_sideways(task: str, force_y: float, steps: int = 200) -> tuple[float, float, bool]:
    """Push the torso sideways; return the largest |y| of the torso and of the body, and a fall."""
    env = make_env(task + "-noreset")
    env.reset(seed=0)
    u = env.unwrapped
    torso = u.model.body("torso").id
    torso_y, reach = 0.0, 0.0
    ant_geoms = [g for g in range(u.model.ngeom) if u.model.geom_bodyid[g] != 0]
    for _ in range(steps):
        u.data.xfrc_applied[torso, 1] = force_y
        _, _, term, _, _ = env.step(np.zeros(8))
        torso_y = max(torso_y, abs(float(u.data.qpos[1])))
        # Outermost extent of the ant's geoms along y (centre + radius).
        extent = np.abs(u.data.geom_xpos[ant_geoms, 1]) + u.model.geom_size[ant_geoms, 0]
        reach = max(reach, float(extent.max()))
        if term:
            return torso_y, reach, True
    return torso_y, reach, False


@pytest.mark.parametrize("force_y", [10.0, -10.0])
def test_walls_stop_the_ant_at_one_metre(force_y: float) -> None:
    # 10 N is about the ant's weight; over 200 steps (10 s) it carries a free ant ~50 m.
    torso_y, reach, fell = _push_sideways("CorridorAnt", force_y)
    assert not fell
    assert 0.5 < torso_y < 1.0  # pushed to the wall and held there
    assert 0.97 < reach < 1.02  # the body touches the wall and penetrates it by at most ~2 cm
    torso_y_free, _, _ = _push_sideways("ContinuingAnt", force_y)
    assert torso_y_free > 3.0  # the same push without walls carries it far past 1 m


def test_corridor_asset_ships_in_the_package_with_two_walls() -> None:
    path = Path(wrappers.asset_path("corridor_ant.xml"))
    assert path.parent == Path(wrappers.__file__).resolve().parent / "assets"
    env = make_env("CorridorAnt-noreset")
    u = env.unwrapped
    assert Path(u.fullpath) == path
    for name, y in (("wall_left", 1.0), ("wall_right", -1.0)):
        geom = u.model.geom(name)
        assert geom.type[0] == 0  # mjGEOM_PLANE: an infinite half-space
        np.testing.assert_allclose(geom.pos, [0.0, y, 0.5])
        env.reset(seed=0)
        normal = u.data.geom_xmat[geom.id].reshape(3, 3)[:, 2]
        np.testing.assert_allclose(normal, [0.0, -y, 0.0], atol=1e-12)  # faces the corridor


def test_rolling_onto_its_back_is_a_state_reset_to_the_start_pose() -> None:
    env = make_env("CorridorAnt-reset")
    env.reset(seed=0)
    u = env.unwrapped
    qpos = u.init_qpos.copy()
    qpos[:3] = (4.0, 0.0, 0.6)
    qpos[3:7] = (0.0, 1.0, 0.0, 0.0)  # upside down (180° about x), dropped from 0.6 m
    u.set_state(qpos, np.zeros(u.model.nv))
    for _ in range(10):
        _, r, term, trunc, info = env.step(np.zeros(8))
        if term:
            break
    assert term  # lands on its back: torso below 0.3 m
    assert not trunc
    assert u.data.qpos[2] < 0.3
    assert u.data.xmat[u.model.body("torso").id].reshape(3, 3)[2, 2] < -0.99  # belly up
    assert r == pytest.approx(info["original_reward"] - 50.0)
    env.reset()
    assert np.all(np.abs(u.data.qpos - u.init_qpos) <= 0.1 + 1e-12)  # start pose, with noise


# ----------------------------------------------------------------------------- cheetah
def _cheetah_at(env: gym.Env, dx: float) -> None:
    u = env.unwrapped
    qpos = u.data.qpos.copy()
    qpos[0] += dx
    u.set_state(qpos, np.zeros(u.model.nv))


@pytest.mark.parametrize(("dx", "expected"), [(3.1, 100.0), (-3.1, -100.0), (2.9, 0.0)])
def test_cheetah_pays_once_per_3_metres(dx: float, expected: float) -> None:
    env = make_env("SparseHalfCheetah-noreset")
    env.reset(seed=0)
    _cheetah_at(env, dx)
    zeros = np.zeros(6)
    _, r, _, _, info = env.step(zeros)
    assert r == expected
    assert info["reward_sparse"] == expected
    assert info["payments"] == int(np.sign(expected))
    rewards = [env.step(zeros)[1] for _ in range(20)]  # standing still: nothing more
    assert rewards == [0.0] * 20


def test_cheetah_trackers_follow_the_running_min_and_max() -> None:
    env = make_env("SparseHalfCheetah-noreset")
    env.reset(seed=0)
    zeros = np.zeros(6)
    _cheetah_at(env, 2.0)
    assert env.step(zeros)[1] == 0.0  # 2 m: not yet
    _cheetah_at(env, 1.05)
    _, r, _, _, info = env.step(zeros)  # 3.05 m past the running minimum
    assert r == 100.0
    assert info["x_min"] == info["x_max"] == info["x_position"]
    _cheetah_at(env, -2.0)
    assert env.step(zeros)[1] == 0.0  # 2 m back from the last payment
    _cheetah_at(env, 2.0)
    assert env.step(zeros)[1] == 0.0  # forward again, still within 3 m of the running min
    _cheetah_at(env, -3.05)
    assert env.step(zeros)[1] == -100.0  # 3.05 m below the running max


def test_cheetah_reset_is_not_movement() -> None:
    env = make_env("SparseHalfCheetah-reset")
    env.reset(seed=0)
    _cheetah_at(env, 9.5)
    assert env.step(np.zeros(6))[1] == 100.0
    env.reset()  # carries the cheetah back 9.5 m: the trackers restart, nothing is paid
    u = env.unwrapped
    assert u.x_min == u.x_max == float(u.data.qpos[0])
    assert abs(u.x_min) <= 0.1
    rewards = [env.step(np.zeros(6))[1] for _ in range(10)]
    assert rewards == [0.0] * 10


def test_cheetah_original_reward_and_pitch_limit() -> None:
    env = make_env("SparseHalfCheetah-noreset")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.full(6, 0.5))
    assert info["original_reward"] == pytest.approx(
        info["reward_forward"] + info["reward_ctrl"], abs=1e-12
    )
    assert info["reward_ctrl"] == pytest.approx(-0.1 * 6 * 0.25)
    u = env.unwrapped
    rooty = u.model.joint("rooty").id
    assert bool(u.model.jnt_limited[rooty])
    np.testing.assert_allclose(u.model.jnt_range[rooty], [-1.2, 1.2])
    # Spin the body about the pitch axis: the limit stops it; the stock cheetah flips over.
    peaks = []
    for env_ in (u, HalfCheetahEnv()):
        env_.reset(seed=0)
        qvel = np.zeros(env_.model.nv)
        qvel[2] = 15.0
        qpos = env_.data.qpos.copy()
        qpos[1] = 1.0  # in the air
        env_.set_state(qpos, qvel)
        peak = 0.0
        for _ in range(40):
            env_.step(np.zeros(6))
            peak = max(peak, abs(float(env_.data.qpos[2])))
        peaks.append(peak)
    assert peaks[0] < 1.5
    assert peaks[1] > math.pi / 2


# ----------------------------------------------------------------------------- pendulums
@pytest.mark.parametrize(
    ("angle", "expected"),
    [(0.19, 1.0), (0.21, 0.0), (-0.19, 1.0), (-0.21, 0.0), (2 * math.pi + 0.1, 1.0)],
)
def test_pendulum_pays_within_0_2_rad(angle: float, expected: float) -> None:
    env = make_env("SparseInvertedPendulum-noreset")
    env.reset(seed=0)
    u = env.unwrapped
    qpos = np.array([0.0, angle])
    u.set_state(qpos, np.zeros(2))
    obs, r, term, _, info = env.step(np.zeros(1))
    wrapped = wrap_angle(angle)
    assert abs(info["pole_angle"] - wrapped) < 0.005  # one step under gravity moves it a little
    assert obs[1] == info["pole_angle"]
    assert r == expected
    assert not term
    # What the stock task would pay, on the raw angle: nothing once the pole went round.
    assert info["original_reward"] == (expected if abs(angle) < math.pi else 0.0)


def test_pendulum_swings_freely_and_never_terminates() -> None:
    env = make_env("SparseInvertedPendulum-noreset")
    env.reset(seed=0)
    u = env.unwrapped
    assert not bool(u.model.jnt_limited[u.model.joint("hinge").id])
    assert bool(InvertedPendulumEnv().model.jnt_limited[1])  # the stock hinge is limited
    u.set_state(np.array([0.0, 1.0]), np.array([0.0, 0.0]))
    angles = []
    for _ in range(100):
        obs, _, term, trunc, _ = env.step(np.zeros(1))
        assert not term
        assert not trunc
        assert -math.pi < obs[1] <= math.pi
        angles.append(float(u.data.qpos[1]))
    assert max(angles) > math.pi  # fell through horizontal and swung past the bottom


def test_wrap_angle_range() -> None:
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-0.3) == pytest.approx(-0.3)


def _double_pendulum_with_elbow(env: gym.Env, elbow: float) -> None:
    u = env.unwrapped
    u.set_state(np.array([0.0, 0.0, elbow]), np.zeros(3))


@pytest.mark.parametrize(("elbow", "expected"), [(0.75, 1.0), (0.93, 0.0)])
def test_double_pendulum_tip_height_rule(elbow: float, expected: float) -> None:
    env = make_env("SparseInvertedDoublePendulum-noreset")
    env.reset(seed=0)
    _double_pendulum_with_elbow(env, elbow)
    height_before = 0.6 + 0.6 * math.cos(elbow)  # 1.039 and 0.956
    _, r, term, _, info = env.step(np.zeros(1))
    assert info["tip_height"] == pytest.approx(height_before, abs=0.03)
    assert info["tip_height"] == pytest.approx(float(env.unwrapped.data.site_xpos[0][2]))
    assert r == expected
    assert not term  # the stock task terminates below 1; this one never does
    if expected == 0.0:
        assert info["reward_survive"] == 0.0  # the stock alive bonus is gone too


def test_double_pendulum_fallen_keeps_going() -> None:
    env = make_env("SparseInvertedDoublePendulum-noreset")
    env.reset(seed=0)
    _double_pendulum_with_elbow(env, 2.5)
    for _ in range(50):
        _, r, term, _, info = env.step(np.zeros(1))
        assert not term
        assert r == (1.0 if info["tip_height"] >= 1.0 else 0.0)


# ----------------------------------------------------------------------------- list / CLI
def test_list_tasks_rows() -> None:
    rows = {row["name"]: row for row in list_tasks()}
    assert set(rows) == set(wrappers.task_names())
    ant = rows["CorridorAnt-reset"]
    assert ant["base_task"] == "Ant-v5"
    assert ant["reset_period"] == 1000
    assert ant["reset_penalty"] == 50.0
    assert ant["observation_shape"] == (105,)
    assert ant["action_shape"] == (8,)
    assert rows["CorridorAnt-noreset"]["reset_period"] is None
    assert rows["ContinuingReacher-reset"]["reset_period"] == 50
    assert rows["ContinuingHopper-noreset"]["reset_penalty"] == 500.0
    assert [r["name"] for r in list_tasks("halfcheetah")] == [
        "SparseHalfCheetah-noreset",
        "SparseHalfCheetah-reset",
    ]


def test_format_table_aligns_columns() -> None:
    lines = format_table(list_tasks("Sparse")).splitlines()
    assert lines[0].split()[:3] == ["name", "base", "task"]
    starts = {line.index("HalfCheetah-v5") for line in lines if "HalfCheetah-v5" in line}
    assert len(starts) == 1  # the base-task column starts at the same place on every row
    assert lines[0].index("base task") == starts.pop()


def test_cli_prints_every_name_and_rejects_unknown_flags(capsys: pytest.CaptureFixture) -> None:
    assert main(["--filter", "ContinuingReacher"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 3
    assert out[1].split()[:5] == ["ContinuingReacher-noreset", "Reacher-v5", "none", "0", "(10,)"]
    assert out[2].split()[:5] == ["ContinuingReacher-reset", "Reacher-v5", "50", "0", "(10,)"]
    assert main(["--json", "--filter", "CorridorAnt-reset"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["reset_penalty"] == 50.0
    assert main(["--filter", "nothing-like-this"]) == 1

    proc = subprocess.run(
        [sys.executable, "-m", "wrappers.list", "--bogus"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1
    assert "unrecognized arguments: --bogus" in proc.stderr


# ----------------------------------------------------------------------------- render, packaging
@pytest.mark.parametrize("task", sorted(TASKS))
def test_renders_rgb_array_headless(task: str) -> None:
    env = make_env(task + "-noreset", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (48, 64, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()


REPO = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.name for p in (REPO / "wrappers" / "assets").glob("*.xml"))


def test_every_asset_is_package_data() -> None:
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["wrappers"]
    assert "assets/*.xml" in patterns
    assert {"continuing_reacher.xml", "corridor_ant.xml", "sparse_half_cheetah.xml"} <= set(SHIPPED)


def test_assets_are_found_after_a_non_editable_install(tmp_path: Path) -> None:
    pytest.importorskip("setuptools")
    # Build from a copy, so that the build directory does not land in the shared working tree.
    src = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for name in ("wrappers", "sb3_continuing"):
        shutil.copytree(REPO / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "setup.cfg", "README.md"):
        if (REPO / name).exists():
            shutil.copy(REPO / name, src / name)
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(src)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    assert sorted(p.name for p in (target / "wrappers" / "assets").glob("*.xml")) == SHIPPED
    code = (
        "import wrappers\n"
        "for name in ['CorridorAnt-noreset', 'ContinuingReacher-reset', "
        "'SparseHalfCheetah-reset', 'SparseInvertedPendulum-reset']:\n"
        "    env = wrappers.make_env(name); env.reset(seed=0); print(env.unwrapped.fullpath)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env={"PYTHONPATH": str(target),
        "MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"}, capture_output=True, text=True,
        timeout=120, check=True,
    )  # fmt: skip
    paths = proc.stdout.split()
    assert len(paths) == 4
    assert all(Path(p).is_relative_to(target / "wrappers" / "assets") for p in paths)
