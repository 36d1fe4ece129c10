r"""DMC tasks: DeepMind Control Suite tasks through shimmy, as ``DMC-<domain>-<task>``.

## Description
Every task of dm_control's benchmarking suite (``suite.BENCHMARKING``) plus the quadruped and
dog locomotion tasks, unchanged except for the time limit, wrapped by shimmy's
``DmControlCompatibilityV0`` (dm-control 1.0.44, shimmy 2.0.1):

* ``DMC-<domain>-<task>-reset``: a time-based reset every 1000 steps (Gymnasium's
  ``TimeLimit``, reported as ``truncated``): the suite's own episode length;
* ``DMC-<domain>-<task>-noreset``: no time limit at all. dm_control's own limit is removed
  (the task is built with ``time_limit=inf``) in both versions, so it never ends an episode
  behind Gymnasium's back.

Names: ``DMC-cheetah-run``, ``DMC-walker-walk``, ``DMC-reacher-easy``, ``DMC-ball_in_cup-catch``
and the rest of :data:`DMC_TASKS` (the domain keeps dm_control's underscores).

## Action space
dm_control's action spec as a float32 ``Box`` (as SB3 recommends; dm_control receives
float64) with the spec's bounds, [−1, 1] for the suite's tasks.

## Observation space
``Box(-inf, inf, (n,), float32)``: dm_control's observation dictionary flattened, each entry
raveled, in the order of its (sorted) keys; :attr:`DMCTask.observation_keys` lists them.

## Rewards
dm_control's reward, unchanged (in [0, 1] per step); ``info["original_reward"]`` is the same
number. shimmy adds ``timestep.discount`` and ``timestep.step_type``.

## Starting state and resets
A reset is dm_control's episode initialisation (``Task.initialize_episode``), as in the paper's
DMControl experiments: unlike this package's own tasks, it is **not** embodiment-only; it also
redraws what the task randomises per episode (reacher's target, ball_in_cup's ball, fish's
target, quadruped escape's terrain). A task that terminates in dm_control (discount 0) reports
``terminated``; the benchmarking tasks never do.

## Arguments
| Parameter              | Default                          | Description                          |
|------------------------|----------------------------------|--------------------------------------|
| ``render_mode``        | None                             | ``None`` or ``"rgb_array"``          |
| ``render_kwargs``      | width 320, height 240, camera 0  | passed to ``physics.render``         |
| ``task_kwargs``        | None                             | task kwargs (not ``time_limit``)     |
| ``environment_kwargs`` | None                             | dm_control ``Environment`` kwargs    |

## Task state (checkpoints)
The base env (:class:`DMCBase`) defines ``get_sim_state()`` / ``set_sim_state()`` for
:mod:`wrappers.state`: MuJoCo's integration state, the model fields that suite tasks change
per episode (target and terrain positions, sizes, colours), dm_control's step counter and the
task's ``RandomState``.

## Version history
* v0 (sb3-continuing 0.1.0): first version.

>>> from wrappers import make_env
>>> env = make_env("DMC-cheetah-run-noreset")
>>> obs, info = env.reset(seed=0)
>>> obs.shape, obs.dtype.name
((17,), 'float32')
"""

from __future__ import annotations

import functools
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wrappers.registry import TaskSpec, register_task
from wrappers.state import MJ_INTEGRATION_FIELDS

__all__ = ["DMC_TASKS", "DMCTask", "dmc_name", "make_dmc"]  # and DMCBase, built lazily

#: (domain, task) pairs registered as ``DMC-<domain>-<task>``: dm_control's benchmarking suite
#: (``suite.BENCHMARKING``, 28 tasks) plus quadruped and dog locomotion.
DMC_TASKS: tuple[tuple[str, str], ...] = (
    ("acrobot", "swingup"),
    ("acrobot", "swingup_sparse"),
    ("ball_in_cup", "catch"),
    ("cartpole", "balance"),
    ("cartpole", "balance_sparse"),
    ("cartpole", "swingup"),
    ("cartpole", "swingup_sparse"),
    ("cheetah", "run"),
    ("finger", "spin"),
    ("finger", "turn_easy"),
    ("finger", "turn_hard"),
    ("fish", "upright"),
    ("fish", "swim"),
    ("hopper", "stand"),
    ("hopper", "hop"),
    ("humanoid", "stand"),
    ("humanoid", "walk"),
    ("humanoid", "run"),
    ("manipulator", "bring_ball"),
    ("pendulum", "swingup"),
    ("point_mass", "easy"),
    ("reacher", "easy"),
    ("reacher", "hard"),
    ("swimmer", "swimmer6"),
    ("swimmer", "swimmer15"),
    ("walker", "stand"),
    ("walker", "walk"),
    ("walker", "run"),
    ("quadruped", "walk"),
    ("quadruped", "run"),
    ("dog", "stand"),
    ("dog", "walk"),
    ("dog", "trot"),
    ("dog", "run"),
)

# Model fields that suite tasks set per episode (targets, terrain, colours); saved with the state.
_MODEL_FIELDS = (
    "body_pos",
    "body_quat",
    "geom_pos",
    "geom_quat",
    "geom_size",
    "geom_rgba",
    "site_pos",
    "site_quat",
    "site_size",
    "site_rgba",
    "mat_rgba",
    "hfield_data",
)
# MjData fields: MuJoCo's integration state, as wrappers.state saves it for Gymnasium's tasks.
_DATA_FIELDS = MJ_INTEGRATION_FIELDS


def dmc_name(domain: str, task: str) -> str:
    """The registry name of a DMC task (without ``-reset``/``-noreset``)."""
    return f"DMC-{domain}-{task}"


@functools.cache
def _base_class() -> type:
    """:class:`DMCBase`, built on first use so that importing :mod:`wrappers` does not import
    dm_control (about 2 s)."""
    from shimmy.dm_control_compatibility import DmControlCompatibilityV0

    class DMCBase(DmControlCompatibilityV0):
        """shimmy's compatibility env plus the simulator-state protocol of wrappers.state."""

        @property
        def np_random(self) -> Any:
            """dm_control's ``RandomState`` of the task (what draws its initial states)."""
            return self._env.task._random

        @np_random.setter
        def np_random(self, value: Any) -> None:
            # shimmy seeds the task with a RandomState; a Generator (Gymnasium's, or one that
            # wrappers.state restores) is Gymnasium-side only and must not replace it.
            if isinstance(value, np.random.RandomState):
                self._env.task._random = value
            else:
                self._np_random = value

        def get_sim_state(self) -> dict[str, Any]:
            physics = self._env.physics
            data, model = physics.data, physics.model
            return {
                "time": float(data.time),
                "data": {n: np.array(getattr(data, n), copy=True) for n in _DATA_FIELDS},
                "model": {n: np.array(getattr(model, n), copy=True) for n in _MODEL_FIELDS},
                "step_count": int(self._env._step_count),
                "reset_next_step": bool(self._env._reset_next_step),
                "random": self._env.task._random.get_state(),
            }

        def set_sim_state(self, state: dict[str, Any]) -> None:
            physics = self._env.physics
            for name, value in state["model"].items():
                getattr(physics.model, name)[...] = value
            with physics.reset_context():  # runs mj_forward on leaving
                for name, value in state["data"].items():
                    getattr(physics.data, name)[...] = value
                physics.data.time = state["time"]
            physics.data.qacc_warmstart[...] = state["data"]["qacc_warmstart"]
            self._env._step_count = state["step_count"]
            self._env._reset_next_step = state["reset_next_step"]
            random = np.random.RandomState()
            random.set_state(state["random"])
            self._env.task._random = random

    DMCBase.__module__ = __name__
    DMCBase.__qualname__ = "DMCBase"
    return DMCBase


def __getattr__(name: str) -> Any:
    if name == "DMCBase":  # ``from wrappers.tasks.dmc import DMCBase``; pickling by reference
        return _base_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class DMCTask(gym.Wrapper[np.ndarray, np.ndarray, Any, np.ndarray]):
    """Flattens a shimmy dm_control env's observations to float32 and reports the reward.

    :param env: a ``DmControlCompatibilityV0`` env (dict observations).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if not isinstance(env.observation_space, spaces.Dict):
            raise TypeError(
                f"DMCTask needs a Dict observation space, got {type(env.observation_space)}"
            )
        self.observation_keys = list(env.observation_space.spaces)
        size = sum(int(np.prod(s.shape or ())) for s in env.observation_space.spaces.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        act = env.action_space
        if not isinstance(act, spaces.Box):
            raise TypeError(f"DMCTask needs a Box action space, got {type(act)}")
        # float32, as SB3 recommends; dm_control receives float64.
        self.action_space = spaces.Box(
            act.low.astype(np.float32), act.high.astype(np.float32), dtype=np.float32
        )

    def _flatten(self, obs: Any) -> np.ndarray:
        parts = [np.asarray(obs[k], dtype=np.float32).ravel() for k in self.observation_keys]
        return np.concatenate(parts)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        return self._flatten(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(
            np.asarray(action, dtype=np.float64)
        )
        reward = float(reward) if reward is not None else 0.0
        info = dict(info)
        info["original_reward"] = reward
        return self._flatten(obs), reward, bool(terminated), bool(truncated), info


def make_dmc(
    domain: str,
    task: str,
    render_mode: str | None = None,
    render_kwargs: dict[str, Any] | None = None,
    task_kwargs: dict[str, Any] | None = None,
    environment_kwargs: dict[str, Any] | None = None,
) -> DMCTask:
    """Build ``DMC-<domain>-<task>`` without any time limit (the registry adds ``TimeLimit``).

    :param domain: dm_control domain, e.g. ``"cheetah"``.
    :param task: dm_control task, e.g. ``"run"``.
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param render_kwargs: ``physics.render`` arguments (``width``, ``height``, ``camera_id``).
    :param task_kwargs: extra task arguments (``time_limit`` is fixed to infinity).
    :param environment_kwargs: dm_control ``Environment`` arguments.
    """
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    task_kwargs = dict(task_kwargs or {})
    if "time_limit" in task_kwargs:
        raise ValueError("time_limit is fixed (infinite); use the -reset task for resets")
    task_kwargs["time_limit"] = math.inf
    from dm_control import suite

    env = suite.load(domain, task, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
    kwargs = {"width": 320, "height": 240, "camera_id": 0, **(render_kwargs or {})}
    base = _base_class()(env, render_mode=render_mode, render_kwargs=kwargs)
    return DMCTask(base)


def _register_all() -> None:
    for domain, task in DMC_TASKS:
        register_task(
            TaskSpec(
                name=dmc_name(domain, task),
                make=make_dmc,
                reset_period=1000,
                base_task=f"dm_control {domain}-{task}",
                paper_name=f"DMControl {domain} {task}",
                reset_penalty=0.0,
                default_kwargs={"domain": domain, "task": task},
            )
        )


_register_all()
