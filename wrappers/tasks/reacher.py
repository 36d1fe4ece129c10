r"""ContinuingReacher: Gymnasium's Reacher-v5 made into a continuing task (paper section 4).

## Description
A two-jointed arm moves its fingertip to a goal in the plane, as in ``Reacher-v5``, with the
four changes of the paper's *continuing Reacher*:

1. the goal does not move when the arm is reset;
2. the goal moves only after a **successful reach**: fingertip–goal distance < ``reach_distance``
   (0.05) **and** fingertip speed < ``reach_speed`` (0.05);
3. the reward is a sparse ``reach_reward`` (100) once per successful reach, else 0;
4. the base joint ``joint0`` is limited to [−3, 3] rad by a joint range in the MuJoCo model (a real
   limit of the simulated robot, not a clip of the observation), as on a real arm. It is MuJoCo's
   soft limit with default settings, like the stock elbow joint's: under full torque the joint
   settles within 0.005 rad of ±3, and a full-speed impact overshoots by up to ~0.4 rad for a
   few steps (the constraint's time constant cannot be shorter than 2 × the 0.01 s timestep).

As in the authors' code, the "fingertip speed" is the norm of the linear part of MuJoCo's
``data.body("fingertip").cvel`` (a velocity about the subtree's centre of mass, not the
fingertip's own speed; a true-speed test gives 4–6× fewer reaches under the same actions).

## Action space
``Box(-1, 1, (2,), float32)``, as in Reacher-v5:

| Num | Action                         | Min | Max | Joint  | Unit        |
|-----|--------------------------------|-----|-----|--------|-------------|
| 0   | torque at the base hinge       | -1  | 1   | joint0 | torque (N m)|
| 1   | torque at the elbow hinge      | -1  | 1   | joint1 | torque (N m)|

## Observation space
``Box(-inf, inf, (10,), float64)``, as in Reacher-v5:

| Num | Observation                                  | Unit          |
|-----|----------------------------------------------|---------------|
| 0-1 | cos of joint0, joint1                        | unitless      |
| 2-3 | sin of joint0, joint1                        | unitless      |
| 4-5 | goal x, y                                    | position (m)  |
| 6-7 | angular velocity of joint0, joint1           | rad/s         |
| 8-9 | fingertip − goal, x and y                    | position (m)  |

On the step of a reach the observation already shows the **new** goal.

## Rewards
``reward = reach_reward · 1[‖p_fingertip − p_goal‖ < reach_distance ∧ ‖cvel_lin(fingertip)‖ <
reach_speed]``, tested after the physics step, against the goal in force during the step.

``info`` of every step: ``original_reward`` (the stock Reacher-v5 reward of the step,
``−‖p_fingertip − p_goal‖ − ‖a‖²`` with Reacher-v5's code defaults, against the same goal),
``reward_dist`` and ``reward_ctrl`` (its two parts), ``reward_reach`` (the reward returned),
``goal_reached`` (bool), ``distance`` and ``fingertip_speed`` (the two tested quantities) and
``reaches`` (count since the goal was last drawn by a reset).

## Starting state and resets
An arm reset (the first one, and every time-based reset of ``ContinuingReacher-reset``) draws the
joint angles uniformly in ±0.1 rad and the joint velocities uniformly in ±0.005 rad/s and moves
**only the arm**: the goal stays where it is. A goal is drawn (uniformly in the disk of radius
0.2) at the very first reset, at every ``reset(seed=...)`` (a seed restarts the whole task, so
seeded resets are reproducible) and on ``reset(options={"new_goal": True})``; otherwise a goal
moves only after a reach. The task never terminates; ``ContinuingReacher-reset`` truncates
every 50 steps (a time-based arm reset), ``ContinuingReacher-noreset`` never.

## Arguments
| Parameter               | Default | Description                                          |
|-------------------------|---------|------------------------------------------------------|
| ``reach_reward``        | 100.0   | reward of a successful reach                         |
| ``reach_distance``      | 0.05    | fingertip–goal distance below which a reach counts  |
| ``reach_speed``         | 0.05    | fingertip speed below which a reach counts           |
| ``goal_radius``         | 0.2     | radius of the disk in which goals are drawn          |
| ``xml_file``            | shipped | MuJoCo model (``continuing_reacher.xml``: joint0 in [−3, 3]) |
| other keyword arguments | —       | passed to ``ReacherEnv`` (``render_mode``, ``frame_skip``) |

## Task state (checkpoints)
``get_task_state()`` / ``set_task_state()`` hold the goal, the reach counter and whether the
next reset must draw a goal (see :mod:`wrappers.state`).

## Version history
* v0 (sb3-continuing 0.1.0): first version, from Gymnasium ``Reacher-v5``.

>>> from wrappers import make_env
>>> env = make_env("ContinuingReacher-noreset")
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> reward in (0.0, 100.0), terminated, truncated
(True, False, False)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.envs.mujoco.reacher_v5 import ReacherEnv

from wrappers.registry import TaskSpec, asset_path, register_task
from wrappers.state import GoalTaskState

__all__ = ["ContinuingReacher"]


class ContinuingReacher(GoalTaskState, ReacherEnv):
    """Reacher-v5 with a persistent goal, a sparse reach reward and a limited base joint.

    :param reach_reward: reward of a successful reach.
    :param reach_distance: a reach needs the fingertip–goal distance below this (m).
    :param reach_speed: a reach needs the fingertip speed (norm of the linear part of
        ``data.body("fingertip").cvel``) below this.
    :param goal_radius: goals are drawn uniformly in the disk of this radius.
    :param xml_file: MuJoCo model; defaults to the shipped ``continuing_reacher.xml``.
    :param kwargs: passed to Gymnasium's ``ReacherEnv`` (e.g. ``render_mode``).
    """

    def __init__(
        self,
        reach_reward: float = 100.0,
        reach_distance: float = 0.05,
        reach_speed: float = 0.05,
        goal_radius: float = 0.2,
        xml_file: str | None = None,
        **kwargs: Any,
    ) -> None:
        for name, value in (
            ("reach_distance", reach_distance),
            ("reach_speed", reach_speed),
            ("goal_radius", goal_radius),
        ):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self._reach_reward = float(reach_reward)
        self._reach_distance = float(reach_distance)
        self._reach_speed = float(reach_speed)
        self._goal_radius = float(goal_radius)
        self.goal = np.zeros(2)
        self.reaches = 0
        self._draw_goal_on_reset = True
        super().__init__(
            xml_file=xml_file if xml_file is not None else asset_path("continuing_reacher.xml"),
            **kwargs,
        )
        # ReacherEnv records its own arguments for pickling; record ours instead.
        self._ezpickle_args = ()
        self._ezpickle_kwargs = {
            "reach_reward": reach_reward,
            "reach_distance": reach_distance,
            "reach_speed": reach_speed,
            "goal_radius": goal_radius,
            "xml_file": xml_file,
            **kwargs,
        }

    # ------------------------------------------------------------------ reach rule
    def fingertip_distance(self) -> float:
        """Distance between the fingertip and the goal in the current simulator state."""
        vec = self.get_body_com("fingertip") - self.get_body_com("target")
        return float(np.linalg.norm(vec))

    def fingertip_speed(self) -> float:
        """Norm of the linear part of ``data.body("fingertip").cvel`` (the authors' test)."""
        return float(np.linalg.norm(self.data.body("fingertip").cvel[3:]))

    def _sample_goal(self) -> np.ndarray:
        # Uniform in the open disk, by rejection from the square (as Reacher-v5 does).
        r = self._goal_radius
        while True:
            goal = self.np_random.uniform(low=-r, high=r, size=2)
            if np.linalg.norm(goal) < r:
                return goal

    def _set_goal(self, goal: np.ndarray) -> None:
        self.goal = np.array(goal, dtype=np.float64)
        qpos = self.data.qpos.copy()
        qvel = self.data.qvel.copy()
        qpos[2:] = self.goal
        qvel[2:] = 0.0
        self.set_state(qpos, qvel)

    # ------------------------------------------------------------------ gym API
    def step(  # type: ignore[override]  # MujocoEnv's annotation is narrower than its envs' info
        self, action: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.do_simulation(action, self.frame_skip)
        original_reward, reward_info = self._get_rew(action)
        distance = self.fingertip_distance()
        speed = self.fingertip_speed()
        reached = distance < self._reach_distance and speed < self._reach_speed
        if reached:
            self.reaches += 1
            self._set_goal(self._sample_goal())
        reward = self._reach_reward if reached else 0.0
        observation = self._get_obs()
        info = {
            **reward_info,
            "original_reward": float(original_reward),
            "reward_reach": reward,
            "goal_reached": bool(reached),
            "distance": distance,
            "fingertip_speed": speed,
            "reaches": self.reaches,
        }
        if self.render_mode == "human":
            self.render()
        return observation, reward, False, False, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        new_goal = bool((options or {}).get("new_goal", False))
        self._draw_goal_on_reset = self._draw_goal_on_reset or seed is not None or new_goal
        return super().reset(seed=seed, options=options)

    def reset_model(self) -> np.ndarray:
        qpos = self.init_qpos.copy()
        qvel = self.init_qvel.copy()
        qpos[:2] += self.np_random.uniform(low=-0.1, high=0.1, size=2)
        qvel[:2] += self.np_random.uniform(low=-0.005, high=0.005, size=2)
        if self._draw_goal_on_reset:
            self.goal = self._sample_goal()
            self.reaches = 0
            self._draw_goal_on_reset = False
        qpos[2:] = self.goal
        qvel[2:] = 0.0
        self.set_state(qpos, qvel)
        return self._get_obs()

    def _get_reset_info(self) -> dict[str, Any]:
        return {"goal": self.goal.copy()}


def _make(**kwargs: Any) -> ContinuingReacher:
    return ContinuingReacher(**kwargs)


register_task(
    TaskSpec(
        name="ContinuingReacher",
        make=_make,
        reset_period=50,
        base_task="Reacher-v5",
        paper_name="continuing Reacher",
        reset_penalty=0.0,
    )
)
