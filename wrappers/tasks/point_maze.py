r"""ContinuingPointMaze: Gymnasium-Robotics' PointMaze_Open_Diverse_G-v3 as a continuing task.

## Description
A force-actuated green ball moves in an open 5×7 maze (``OPEN_DIVERSE_G``: one reset cell, 14
goal cells), as in ``PointMaze_Open_Diverse_G-v3`` (Gymnasium-Robotics 1.4.2), with the changes
of the paper's *continuing PointMaze* and of the authors' code:

1. the reward is ``reach_reward`` (100) on the step the goal is reached, else 0;
2. the goal moves only on a reach (``continuing_task=True``, ``reset_target=True``); a reset
   moves the ball only, the goal stays;
3. ``observation`` keeps only the ball's velocity: its position is ``achieved_goal``.

Gymnasium-Robotics' own continuing maze returns the *old* ``desired_goal`` on the step on which
its goal changes; here the observation of a reach step already shows the new goal.

## Action space
``Box(-1, 1, (2,), float32)``: the force on the ball in x and y, as in PointMaze.

## Observation space
``Dict`` (works with SB3's ``MultiInputPolicy``):

| key               | shape | content                                 |
|-------------------|-------|-----------------------------------------|
| ``observation``   | (2,)  | ball velocity x, y (m/s)                |
| ``achieved_goal`` | (2,)  | ball position x, y (m)                  |
| ``desired_goal``  | (2,)  | goal position x, y (m)                  |

## Rewards
``reward = reach_reward · 1[‖p_ball − g‖ ≤ 0.45]`` after the step, against the goal in force
during the step; ``compute_reward(achieved, desired, info)`` computes the same function
(vectorized). ``info``: ``original_reward`` (PointMaze's sparse reward ``1[d ≤ 0.45]``, which
its continuing version also pays once per reach), ``goal_reached`` (bool), ``distance``,
``reaches`` (count since the goal was last drawn by a reset) and PointMaze's ``success``.

## Starting state and resets
A reset puts the ball at rest in the maze's reset cell (cell (1, 1), centre (−2, 1)) with
PointMaze's uniform noise of ±0.25 m per axis; the goal stays. A goal is drawn (a random goal
cell plus the same noise) at the first reset, at every ``reset(seed=...)`` (a seed restarts
the whole task) and on ``reset(options={"new_goal": True})`` (PointMaze's ``goal_cell`` /
``reset_cell`` options also restart it); on a reach a new goal is drawn more than 0.45 m from
the ball. The task never terminates; ``-reset`` truncates every 300 steps (a time-based reset
of the ball), ``-noreset`` never.

## Arguments
| Parameter               | Default            | Description                                   |
|-------------------------|--------------------|-----------------------------------------------|
| ``reach_reward``        | 100.0              | reward of a reach                             |
| ``maze_map``            | ``OPEN_DIVERSE_G`` | PointMaze map (at least two goal cells)       |
| ``render_mode``         | None               | ``None``, ``"rgb_array"``, ``"depth_array"``  |
| other keyword arguments | —                  | to ``PointMazeEnv`` (``position_noise_range``) |

## Task state (checkpoints)
``get_task_state()`` / ``set_task_state()`` hold the goal, the last reset position, the reach
counter and whether the next reset must draw a goal (see :mod:`wrappers.state`); the ball's
MuJoCo state is saved apart.

## Version history
* v0 (sb3-continuing 0.1.0): first version, from Gymnasium-Robotics
  ``PointMaze_Open_Diverse_G-v3``.

>>> from wrappers import make_env
>>> env = make_env("ContinuingPointMaze-noreset")
>>> obs, info = env.reset(seed=0)
>>> {k: v.shape for k, v in obs.items()}
{'observation': (2,), 'achieved_goal': (2,), 'desired_goal': (2,)}
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium_robotics.envs.maze.maps import OPEN_DIVERSE_G
from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv

from wrappers.registry import TaskSpec, register_task

__all__ = ["ContinuingPointMaze"]

_REACH_DISTANCE = 0.45  # PointMaze's own success distance


class ContinuingPointMaze(PointMazeEnv):
    """PointMaze with a persistent goal, a sparse reach reward and a velocity-only observation.

    :param reach_reward: reward of a reach.
    :param maze_map: PointMaze map; defaults to ``OPEN_DIVERSE_G``.
    :param kwargs: passed to ``PointMazeEnv`` (e.g. ``render_mode``).
    """

    def __init__(
        self,
        reach_reward: float = 100.0,
        maze_map: list[list[Any]] | None = None,
        **kwargs: Any,
    ) -> None:
        for fixed in ("continuing_task", "reset_target", "reward_type"):
            if fixed in kwargs:
                raise TypeError(f"{fixed} is fixed in ContinuingPointMaze and cannot be passed")
        self._reach_reward = float(reach_reward)
        self._draw_goal_on_reset = True
        self.reaches = 0
        super().__init__(
            maze_map=OPEN_DIVERSE_G if maze_map is None else maze_map,
            reward_type="sparse",
            continuing_task=True,
            reset_target=True,
            **kwargs,
        )
        if len(self.maze.unique_goal_locations) < 2:
            raise ValueError("maze_map needs at least two goal cells for the goal to move")
        self.goal = np.zeros(2)
        self.reset_pos = np.zeros(2)
        box = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {"observation": box, "achieved_goal": box, "desired_goal": box}
        )
        self._ezpickle_args = ()
        self._ezpickle_kwargs = {"reach_reward": reach_reward, "maze_map": maze_map, **kwargs}

    # ------------------------------------------------------------------ rules
    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray | float:
        """The continuing reward ``reach_reward · 1[d ≤ 0.45]`` (vectorized)."""
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return (self._reach_reward * (d <= _REACH_DISTANCE)).astype(np.float64)

    def _get_obs(self, point_obs: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "observation": point_obs[2:].copy(),
            "achieved_goal": point_obs[:2].copy(),
            "desired_goal": self.goal.copy(),
        }

    # ------------------------------------------------------------------ gym API
    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        point_obs, _, _, _, info = self.point_env.step(action)
        achieved = point_obs[:2]
        distance = float(np.linalg.norm(achieved - self.goal))
        reached = distance <= _REACH_DISTANCE
        if reached:
            self.reaches += 1
            self.update_goal(achieved)  # draws until the new goal is > 0.45 m from the ball
            # The target site hangs from the world body: show it at once in a rendered frame.
            sid = self.target_site_id
            self.point_env.data.site_xpos[sid] = self.point_env.model.site_pos[sid]
        reward = self._reach_reward if reached else 0.0
        info.update(
            original_reward=float(reached),  # PointMaze's sparse reward
            goal_reached=reached,
            success=reached,
            distance=distance,
            reaches=self.reaches,
        )
        if self.render_mode == "human":
            self.render()
        return self._get_obs(point_obs), reward, False, False, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        opts = dict(options or {})
        new_goal = bool(opts.pop("new_goal", False))
        restart = self._draw_goal_on_reset or seed is not None or new_goal or bool(opts)
        if restart:
            # PointMaze's reset: a new goal, then the ball in the reset cell.
            obs, info = super().reset(seed=seed, options=opts or None)
            self.reaches = 0
            self._draw_goal_on_reset = False
        else:
            # Move the ball only: PointMaze's reset position rule with the goal kept.
            self.reset_pos = self.add_xy_position_noise(self.generate_reset_pos())
            self.point_env.init_qpos[:2] = self.reset_pos
            point_obs, info = self.point_env.reset()
            obs = self._get_obs(point_obs)
        info["success"] = bool(np.linalg.norm(obs["achieved_goal"] - self.goal) <= _REACH_DISTANCE)
        info["goal"] = self.goal.copy()
        return obs, info

    # ------------------------------------------------------------------ checkpoints
    def get_task_state(self) -> dict[str, Any]:
        """Goal, last reset position, reach counter, pending-goal flag (:mod:`wrappers.state`)."""
        return {
            "goal": self.goal.copy(),
            "reset_pos": self.reset_pos.copy(),
            "reaches": self.reaches,
            "draw_goal_on_reset": self._draw_goal_on_reset,
        }

    def set_task_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_task_state` returned (the ball's MuJoCo state is set apart)."""
        self.goal = np.array(state["goal"], dtype=np.float64)
        self.reset_pos = np.array(state["reset_pos"], dtype=np.float64)
        self.point_env.init_qpos[:2] = self.reset_pos
        self.reaches = int(state["reaches"])
        self._draw_goal_on_reset = bool(state["draw_goal_on_reset"])
        self.update_target_site_pos()


def _make(**kwargs: Any) -> ContinuingPointMaze:
    return ContinuingPointMaze(**kwargs)


register_task(
    TaskSpec(
        name="ContinuingPointMaze",
        make=_make,
        reset_period=300,
        base_task="PointMaze_Open_Diverse_G-v3",
        paper_name="continuing PointMaze",
        reset_penalty=0.0,
    )
)
