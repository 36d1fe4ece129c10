"""Exact save/restore of a task's state (issue 7's simulator-state protocol)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from wrappers import make_env
from wrappers.state import get_env_state, set_env_state


def _plain(value: object) -> bool:
    """Only plain data: containers of numbers, strings, bools, None and numpy arrays."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, (bool, int, float, str, np.ndarray, np.generic))


def _run(env: gym.Env, actions: np.ndarray) -> list[tuple]:
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.copy(), float(r), term, trunc, info))
        if term or trunc:
            obs, _ = env.reset()
            out.append((obs.copy(), "reset"))
    return out


@pytest.mark.parametrize(
    "task",
    [
        "ContinuingReacher-reset",
        "ContinuingHopper-noreset",
        "SparseHalfCheetah-reset",
        # Contacts with the floor and walls: here a restore without qacc_warmstart diverges.
        "CorridorAnt-noreset",
    ],
)
def test_restored_env_continues_bit_for_bit(task: str) -> None:
    rng = np.random.default_rng(42)
    env_a = make_env(task)
    env_a.reset(seed=7)
    shape = env_a.action_space.shape
    warmup = rng.uniform(-1, 1, size=(137, *shape))
    after = rng.uniform(-1, 1, size=(200, *shape))
    _run(env_a, warmup)
    state = pickle.loads(pickle.dumps(get_env_state(env_a)))  # as a checkpoint would hold it
    assert _plain(state)

    env_b = make_env(task)
    env_b.reset(seed=12345)  # a different start: the state must replace all of it
    set_env_state(env_b, state)
    # Even MuJoCo's stale derived arrays (xpos after mj_step lags qpos by a substep) agree.
    data_a, data_b = env_a.unwrapped.data, env_b.unwrapped.data
    for name in ("qpos", "qvel", "qacc_warmstart", "xpos", "xipos", "cfrc_ext"):
        np.testing.assert_array_equal(getattr(data_a, name), getattr(data_b, name), err_msg=name)
    run_a, run_b = _run(env_a, after), _run(env_b, after)
    assert len(run_a) == len(run_b)
    for step_a, step_b in zip(run_a, run_b, strict=True):
        np.testing.assert_array_equal(step_a[0], step_b[0])
        assert step_a[1:4] == step_b[1:4]
        if len(step_a) == 5:  # info: every reward part and counter, bit for bit
            assert step_a[4].keys() == step_b[4].keys()
            for key in step_a[4]:
                np.testing.assert_array_equal(step_a[4][key], step_b[4][key], err_msg=key)
    if task == "ContinuingReacher-reset":
        # 137 + 200 steps cross time-based resets at 150, 200, ..., 300 (arm noise from np_random).
        assert sum(1 for s in run_a if s[1] == "reset") == 4
    if task == "ContinuingHopper-noreset":
        assert sum(1 for s in run_a if s[1] == "reset") > 0  # crosses state-based resets
    if task == "SparseHalfCheetah-reset":
        assert env_b.unwrapped.get_task_state() == env_a.unwrapped.get_task_state()


def test_task_fields_travel_with_the_state() -> None:
    env_a = make_env("ContinuingReacher-reset")
    env_a.reset(seed=1)
    for _ in range(20):
        env_a.step(env_a.action_space.sample())
    env_a.unwrapped.reaches = 3  # stands in for reaches made during the run
    state = get_env_state(env_a)
    env_b = make_env("ContinuingReacher-reset")
    env_b.reset(seed=2)
    assert not np.array_equal(env_b.unwrapped.goal, env_a.unwrapped.goal)
    set_env_state(env_b, state)
    np.testing.assert_array_equal(env_b.unwrapped.goal, env_a.unwrapped.goal)
    assert env_b.unwrapped.reaches == 3
    time_limits = [w for w in (env_b, env_b.env) if isinstance(w, gym.wrappers.TimeLimit)]
    assert time_limits[0]._elapsed_steps == 20
    # The state is a copy: stepping A afterwards does not change what was saved.
    goal_saved = state["layers"][-1]["task"]["goal"].copy()
    env_a.unwrapped._set_goal(np.array([0.1, 0.1]))
    np.testing.assert_array_equal(state["layers"][-1]["task"]["goal"], goal_saved)


def test_restored_env_needs_no_reset_and_action_space_rng_is_kept() -> None:
    env_a = make_env("SparseInvertedPendulum-noreset")
    env_a.reset(seed=3)
    env_a.action_space.seed(9)
    for _ in range(5):
        env_a.step(env_a.action_space.sample())
    state = get_env_state(env_a)
    env_b = make_env("SparseInvertedPendulum-noreset")  # never reset
    set_env_state(env_b, state)
    a_next, b_next = env_a.action_space.sample(), env_b.action_space.sample()
    np.testing.assert_array_equal(a_next, b_next)
    np.testing.assert_array_equal(env_a.step(a_next)[0], env_b.step(b_next)[0])


def test_mismatched_chain_or_bad_state_is_refused() -> None:
    env_a = make_env("ContinuingReacher-reset")
    env_a.reset(seed=0)
    state = get_env_state(env_a)
    with pytest.raises(ValueError, match=r"wrapper chain .* differs from the saved"):
        set_env_state(make_env("ContinuingReacher-noreset"), state)
    with pytest.raises(ValueError, match="wrapper chain"):
        set_env_state(make_env("SparseHalfCheetah-reset"), state)
    with pytest.raises(TypeError, match="state must be a dict"):
        set_env_state(env_a, [1, 2])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="version 99 is not supported"):
        set_env_state(env_a, {**state, "version": 99})
    with pytest.raises(TypeError, match="cannot capture the simulator of PendulumEnv"):
        get_env_state(gym.make("Pendulum-v1"))


def test_a_state_saved_as_a_joint_limit_engages_restores_bit_for_bit() -> None:
    """Reacher's elbow under random actions runs into its joint limit: after some steps the
    saved (stale) island arrays are empty while a forward pass of the saved position has the
    limit's row (``iacc`` sized 0 against 2). Restoring used to refuse such a state ("saved
    MuJoCo iacc has shape (0,), this model's is (2,)"), and a sweep's resume then restarted
    the run from step 0 (issue 12)."""
    a, b = make_env("ContinuingReacher-noreset"), make_env("ContinuingReacher-noreset")
    a.reset(seed=0)
    b.reset(seed=1)
    model, data = a.unwrapped.model, a.unwrapped.data
    rng = np.random.default_rng(0)
    varied = 0
    for _ in range(200):
        probe = mujoco.MjData(model)
        probe.qpos[:], probe.qvel[:] = data.qpos, data.qvel
        mujoco.mj_forward(model, probe)
        varied += probe.nidof != data.nidof  # the stale arrays' size is not the forward's
        set_env_state(b, get_env_state(a))
        action = rng.uniform(-1, 1, 2)
        ra, rb = a.step(action), b.step(action)
        assert np.array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]
    assert varied >= 1  # the trajectory does reach the case (at step 35 with MuJoCo 3.11)
