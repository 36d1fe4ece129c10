r"""ContinuingFetchReach: Gymnasium-Robotics' FetchReach-v4 made into a continuing task.

## Description
The 7-DoF Fetch arm moves its gripper to a goal in the air above a table, as in
``FetchReach-v4`` (Gymnasium-Robotics 1.4.2, MuJoCo bindings), with the changes of the paper's
*continuing FetchReach* (appendix, sparse-reward tasks):

1. the reward is ``reach_reward`` (100) on the step the goal is reached, else 0;
2. the goal moves only on a reach (a new goal is drawn as FetchReach draws one); a reset moves
   the robot only, the goal stays;
3. the gripper is kept inside an imaginary box the size of the table and on top of it ("to
   mimic the spatial boundary limitations when learning on real robots"): the mocap target
   that the gripper follows is clipped to the box at every step, so the gripper cannot leave
   it (the weld that pulls the gripper to its target is soft: pushed into a corner the
   gripper ends up at most about 4 mm outside).

Two tasks: ``ContinuingFetchReach`` (distance threshold 0.05, FetchReach's own) and
``ContinuingFetchReach01`` (the paper's *continuing FetchReach_0.1*: threshold 0.1; the name
has no dot so that it is safe in file names, globs and config keys).

## Action space
``Box(-1, 1, (4,), float32)`` as in FetchReach: the gripper's displacement in x, y, z (× 0.05 m
per step) and the (blocked) gripper opening.

## Observation space
``Dict`` as in FetchReach (work with SB3's ``MultiInputPolicy``):

| key               | shape | content                                                    |
|-------------------|-------|------------------------------------------------------------|
| ``observation``   | (10,) | gripper position, finger state, gripper velocity, fingers' velocity |
| ``achieved_goal`` | (3,)  | gripper position (m)                                       |
| ``desired_goal``  | (3,)  | goal position (m)                                          |

On the step of a reach ``desired_goal`` already shows the **new** goal.

## Rewards
``reward = reach_reward · 1[‖p_grip − g‖ < distance_threshold]`` after the step, against the
goal in force during the step; ``compute_reward(achieved, desired, info)`` computes the same
function (vectorized), so on a reach step ``compute_reward`` of the *returned* observation
(which holds the new goal) is not the step's reward.
``info``: ``original_reward`` (FetchReach's sparse reward ``−1[d > distance_threshold]``, with
the task's threshold: for ``ContinuingFetchReach`` exactly FetchReach-v4's), ``goal_reached``
(bool), ``distance`` (m), ``reaches`` (count since the goal was last drawn by a reset) and
FetchReach's ``is_success``.

## Starting state and resets
Every reset puts the robot in FetchReach's fixed start pose, gripper at about (1.34, 0.75, 0.53).
A goal is drawn (uniformly within ±0.15 m of that start, per axis) at the first reset, at every
``reset(seed=...)`` (a seed restarts the whole task) and on
``reset(options={"new_goal": True})``; otherwise it moves only on a reach. The task never
terminates; ``-reset`` truncates every 50 steps (a time-based robot reset), ``-noreset`` never.

## Arguments
| Parameter              | Default | Description                                             |
|------------------------|---------|---------------------------------------------------------|
| ``distance_threshold`` | 0.05    | gripper–goal distance (m) under which the goal is reached |
| ``reach_reward``       | 100.0   | reward of a reach                                       |
| ``keep_in_box``        | True    | clip the gripper's target to the box above the table    |
| ``box_height``         | None    | height of the box (m); ``None``: the table's own (0.4)  |
| ``render_mode``        | None    | ``None``, ``"rgb_array"``, ``"human"``, ``"depth_array"`` |
| other keyword arguments| —       | passed to ``MujocoFetchReachEnv`` (``width``, ``height``…) |

The box spans the table top (x ∈ [1.05, 1.55], y ∈ [0.4, 1.1]) and z ∈ [0.4, 0.4 + box_height],
read from the model's ``table0``.

## Task state (checkpoints)
``get_task_state()`` / ``set_task_state()`` hold the goal, the reach counter and whether the
next reset must draw a goal (see :mod:`wrappers.state`).

## Version history
* v0 (sb3-continuing 0.1.0): first version, from Gymnasium-Robotics ``FetchReach-v4``.

>>> from wrappers import make_env
>>> env = make_env("ContinuingFetchReach-noreset")
>>> obs, info = env.reset(seed=0)
>>> sorted(obs)
['achieved_goal', 'desired_goal', 'observation']
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> reward in (0.0, 100.0), info["original_reward"] in (0.0, -1.0), terminated, truncated
(True, True, False, False)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium_robotics.envs.fetch.reach import MujocoFetchReachEnv

from wrappers.registry import TaskSpec, register_task
from wrappers.state import GoalTaskState

__all__ = ["ContinuingFetchReach"]


class ContinuingFetchReach(GoalTaskState, MujocoFetchReachEnv):
    """FetchReach-v4 with a persistent goal, a sparse reach reward and a box for the gripper.

    :param distance_threshold: the goal is reached when the gripper is closer than this (m).
    :param reach_reward: reward of a reach.
    :param keep_in_box: keep the gripper inside the box on top of the table.
    :param box_height: height of that box (m); ``None`` uses the table's height.
    :param kwargs: passed to ``MujocoFetchReachEnv`` (e.g. ``render_mode``).
    """

    def __init__(
        self,
        distance_threshold: float = 0.05,
        reach_reward: float = 100.0,
        keep_in_box: bool = True,
        box_height: float | None = None,
        **kwargs: Any,
    ) -> None:
        if not float(distance_threshold) > 0:
            raise ValueError(f"distance_threshold must be > 0, got {distance_threshold!r}")
        if box_height is not None and not float(box_height) > 0:
            raise ValueError(f"box_height must be > 0 or None, got {box_height!r}")
        if "reward_type" in kwargs:
            raise TypeError("reward_type is fixed: the reward is the sparse reach reward")
        self._reach_reward = float(reach_reward)
        self._keep_in_box = bool(keep_in_box)
        self._keep_goal = False
        self._draw_goal_on_reset = True
        self.reaches = 0
        self.goal: np.ndarray = np.zeros(0)
        super().__init__(reward_type="sparse", **kwargs)
        self.distance_threshold = float(distance_threshold)
        table = self.model.body("table0")
        table_geom = self.model.geom(int(self.model.body_geomadr[table.id]))
        centre, half = self.data.xpos[table.id].copy(), table_geom.size.copy()
        top = centre[2] + half[2]
        height = 2 * half[2] if box_height is None else float(box_height)
        self.box_low = np.array([centre[0] - half[0], centre[1] - half[1], top])
        self.box_high = np.array([centre[0] + half[0], centre[1] + half[1], top + height])
        self._ezpickle_kwargs = {
            "distance_threshold": distance_threshold,
            "reach_reward": reach_reward,
            "keep_in_box": keep_in_box,
            "box_height": box_height,
            **kwargs,
        }

    # ------------------------------------------------------------------ rules
    def compute_reward(
        self, achieved_goal: np.ndarray, goal: np.ndarray, info: Any
    ) -> np.ndarray | float:
        """The continuing reward ``reach_reward · 1[d < distance_threshold]`` (vectorized)."""
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(goal), axis=-1)
        return (self._reach_reward * (d < self.distance_threshold)).astype(np.float64)

    def _set_action(self, action: np.ndarray) -> None:
        super()._set_action(action)  # mocap target = gripper link + displacement
        if self._keep_in_box:
            grip = self._utils.get_site_xpos(self.model, self.data, "robot0:grip")
            offset = grip - self._get_gripper_xpos()  # the grip site below the welded link
            self.data.mocap_pos[0] = np.clip(
                self.data.mocap_pos[0], self.box_low - offset, self.box_high - offset
            )

    def _render_callback(self) -> None:
        # Show the goal. FetchReach moves the target site and runs mj_forward, which refreshes
        # derived arrays (xpos) that the next step reads: recording a video would then change
        # the training trajectory. Here the site's world position is written directly (the
        # site hangs from the fixed floor body), and nothing else is touched.
        site_id = self._model_names.site_name2id["target0"]
        body_id = int(self.model.site_bodyid[site_id])
        self.model.site_pos[site_id] = self.goal - self.data.xpos[body_id]
        self.data.site_xpos[site_id] = self.goal

    def _sample_goal(self) -> np.ndarray:
        if self._keep_goal:
            return self.goal.copy()
        return super()._sample_goal()

    # ------------------------------------------------------------------ gym API
    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, _, _, _, info = super().step(action)
        distance = float(np.linalg.norm(obs["achieved_goal"] - self.goal))
        reached = distance < self.distance_threshold
        original_reward = -float(distance > self.distance_threshold)  # FetchReach's sparse reward
        if reached:
            self.reaches += 1
            self.goal = self._sample_goal()
            obs = self._get_obs()
        reward = self._reach_reward if reached else 0.0
        info.update(
            original_reward=original_reward,
            goal_reached=reached,
            distance=distance,
            reaches=self.reaches,
        )
        return obs, reward, False, False, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        new_goal = bool((options or {}).get("new_goal", False))
        draw = self._draw_goal_on_reset or seed is not None or new_goal
        self._keep_goal = not draw
        try:
            obs, info = super().reset(seed=seed, options=options)
        finally:
            self._keep_goal = False
        if draw:
            self.reaches = 0
            self._draw_goal_on_reset = False
        info["goal"] = self.goal.copy()
        return obs, info


def _make(**kwargs: Any) -> ContinuingFetchReach:
    return ContinuingFetchReach(**kwargs)


register_task(
    TaskSpec(
        name="ContinuingFetchReach",
        make=_make,
        reset_period=50,
        base_task="FetchReach-v4",
        paper_name="continuing FetchReach",
        reset_penalty=0.0,
        default_kwargs={"distance_threshold": 0.05},
    )
)
register_task(
    TaskSpec(
        name="ContinuingFetchReach01",
        make=_make,
        reset_period=50,
        base_task="FetchReach-v4",
        paper_name="continuing FetchReach_0.1",
        reset_penalty=0.0,
        default_kwargs={"distance_threshold": 0.1},
    )
)
