r"""Continuing locomotion: Hopper, Walker2d, Ant and Humanoid without the healthy bonus (section 3).

## Description
Gymnasium's MuJoCo ``Hopper-v5``, ``Walker2d-v5``, ``Ant-v5`` and ``Humanoid-v5`` with the reward
change of the paper's section 3: the constant healthy (survive) reward is removed from every
step, and a **reset penalty** is subtracted on the step where the robot falls. The fall itself,
the stock health rule, is kept as a *state-based reset*: that step returns ``terminated=True``
and the learner resets the robot (continuing SAC stores the transition to the first state after
the reset with ``done=0``). ``ContinuingAnt`` uses the authors' health rule, torso height inside
(0.3, 2.0), instead of Ant-v5's (0.2, 1.0).

| task                 | from         | reset penalty | healthy range (stock rule) |
|----------------------|--------------|---------------|----------------------------|
| ``ContinuingHopper`` | Hopper-v5    | 500           | Hopper-v5's                |
| ``ContinuingWalker2d``| Walker2d-v5 | 100           | Walker2d-v5's              |
| ``ContinuingAnt``    | Ant-v5       | 50            | torso z in (0.3, 2.0)      |
| ``ContinuingHumanoid``| Humanoid-v5 | 50            | Humanoid-v5's              |

## Action and observation spaces
Those of the stock task, unchanged: Hopper ``Box(-1, 1, (3,))`` / ``Box(-inf, inf, (11,))``,
Walker2d ``(6,)`` / ``(17,)``, Ant ``(8,)`` / ``(105,)``, Humanoid ``Box(-0.4, 0.4, (17,))`` /
``(348,)`` (see Gymnasium's documentation of each task for the tables).

## Rewards
``reward = r_stock − r_healthy − reset_penalty · 1[fell]`` where ``r_stock`` is the stock task's
reward of the step and ``r_healthy`` its healthy term (``info["reward_survive"]``, which v5 pays
only while healthy, so it is 0 on the falling step). So, e.g. for Hopper,
``reward = forward_reward_weight · ẋ − ctrl_cost_weight · ‖a‖² − 500 · 1[fell]``.

``info`` of every step keeps the stock parts (``reward_forward``, ``reward_ctrl``,
``reward_contact`` for Ant/Humanoid, ``reward_survive``) and adds ``original_reward``
(``r_stock``), ``reward_healthy_removed`` (``−r_healthy``), ``reward_reset_penalty``
(``−reset_penalty`` on a fall, else 0) and ``fell`` (bool).

## Starting state and resets
The stock reset (a noisy standing pose). A reset moves the robot only; there is nothing else in
these tasks. ``NAME-reset`` also resets every 1000 steps (``truncated``), ``NAME-noreset`` never.

## Arguments
| Parameter               | Default            | Description                                    |
|-------------------------|--------------------|------------------------------------------------|
| ``reset_penalty``       | 500/100/50/50      | subtracted on the step that falls (≥ 0)        |
| other keyword arguments | —                  | passed to the stock environment class (see below) |

The stock classes take, among others, ``render_mode``, ``forward_reward_weight``,
``ctrl_cost_weight``, ``healthy_reward`` (the removed term), ``healthy_z_range`` and ``xml_file``.

``ContinuingLocomotion(env, reset_penalty)`` applies the same change to any Gymnasium MuJoCo v5
locomotion environment that reports ``info["reward_survive"]``.

## Version history
* v0 (sb3-continuing 0.1.0): first version, from the Gymnasium v5 tasks.

>>> from wrappers import make_env
>>> env = make_env("ContinuingHopper-noreset")
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> sorted(k for k in info if k.startswith("reward_"))[:3]
['reward_ctrl', 'reward_forward', 'reward_healthy_removed']
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
from gymnasium.envs.mujoco.ant_v5 import AntEnv
from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
from gymnasium.envs.mujoco.humanoid_v5 import HumanoidEnv
from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv

from wrappers.registry import TaskSpec, register_task

__all__ = [
    "ANT_HEALTHY_Z_RANGE",
    "ContinuingAnt",
    "ContinuingHopper",
    "ContinuingHumanoid",
    "ContinuingLocomotion",
    "ContinuingWalker2d",
]

#: Torso-height range inside which the (continuing and corridor) ant counts as healthy.
ANT_HEALTHY_Z_RANGE = (0.3, 2.0)


class ContinuingLocomotion(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Remove the healthy reward and add a reset penalty on the falling step.

    :param env: a Gymnasium MuJoCo v5 locomotion environment (not wrapped in ``TimeLimit``)
        that reports its healthy term as ``info["reward_survive"]``.
    :param reset_penalty: subtracted from the reward on a step that returns ``terminated``.

    >>> from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
    >>> env = ContinuingLocomotion(HopperEnv(), reset_penalty=500.0)
    >>> _ = env.reset(seed=0)
    >>> _, reward, _, _, info = env.step(env.action_space.sample())
    >>> abs(reward - (info["original_reward"] - info["reward_survive"])) < 1e-12
    True
    """

    def __init__(self, env: gym.Env, reset_penalty: float) -> None:
        if not isinstance(reset_penalty, (int, float)) or isinstance(reset_penalty, bool):
            raise TypeError(f"reset_penalty must be a number, got {type(reset_penalty).__name__}")
        if reset_penalty < 0:
            raise ValueError(f"reset_penalty must be >= 0, got {reset_penalty}")
        gym.utils.RecordConstructorArgs.__init__(self, reset_penalty=reset_penalty)
        gym.Wrapper.__init__(self, env)
        self.reset_penalty = float(reset_penalty)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, original_reward, terminated, truncated, info = self.env.step(action)
        if "reward_survive" not in info:
            raise KeyError(
                f"{type(self.env.unwrapped).__name__} reports no info['reward_survive']; "
                "ContinuingLocomotion needs a Gymnasium MuJoCo v5 locomotion task"
            )
        healthy = float(info["reward_survive"])
        penalty = self.reset_penalty if terminated else 0.0
        reward = float(original_reward) - healthy - penalty
        info["original_reward"] = float(original_reward)
        info["reward_healthy_removed"] = -healthy
        info["reward_reset_penalty"] = -penalty
        info["fell"] = bool(terminated)
        return obs, reward, terminated, truncated, info


class ContinuingHopper(ContinuingLocomotion):
    """Hopper-v5 without the healthy bonus and with a reset penalty of 500 on a fall.

    :param reset_penalty: subtracted on the step that falls.
    :param kwargs: passed to Gymnasium's ``HopperEnv``.
    """

    def __init__(self, reset_penalty: float = 500.0, **kwargs: Any) -> None:
        super().__init__(HopperEnv(**kwargs), reset_penalty=reset_penalty)


class ContinuingWalker2d(ContinuingLocomotion):
    """Walker2d-v5 without the healthy bonus and with a reset penalty of 100 on a fall.

    :param reset_penalty: subtracted on the step that falls.
    :param kwargs: passed to Gymnasium's ``Walker2dEnv``.
    """

    def __init__(self, reset_penalty: float = 100.0, **kwargs: Any) -> None:
        super().__init__(Walker2dEnv(**kwargs), reset_penalty=reset_penalty)


class ContinuingAnt(ContinuingLocomotion):
    """Ant-v5 without the healthy bonus, a fall when the torso leaves (0.3, 2.0), penalty 50.

    :param reset_penalty: subtracted on the step that falls.
    :param healthy_z_range: torso heights inside which the ant is healthy.
    :param kwargs: passed to Gymnasium's ``AntEnv`` (e.g. ``xml_file``).
    """

    def __init__(
        self,
        reset_penalty: float = 50.0,
        healthy_z_range: tuple[float, float] = ANT_HEALTHY_Z_RANGE,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            AntEnv(healthy_z_range=healthy_z_range, **kwargs), reset_penalty=reset_penalty
        )


class ContinuingHumanoid(ContinuingLocomotion):
    """Humanoid-v5 without the healthy bonus and with a reset penalty of 50 on a fall.

    :param reset_penalty: subtracted on the step that falls.
    :param kwargs: passed to Gymnasium's ``HumanoidEnv``.
    """

    def __init__(self, reset_penalty: float = 50.0, **kwargs: Any) -> None:
        super().__init__(HumanoidEnv(**kwargs), reset_penalty=reset_penalty)


for _cls, _base, _penalty, _paper in (
    (ContinuingHopper, "Hopper-v5", 500.0, "continuing Hopper"),
    (ContinuingWalker2d, "Walker2d-v5", 100.0, "continuing Walker2d"),
    (ContinuingAnt, "Ant-v5", 50.0, "continuing Ant"),
    (ContinuingHumanoid, "Humanoid-v5", 50.0, "continuing Humanoid"),
):
    register_task(
        TaskSpec(
            name=_cls.__name__,
            make=_cls,
            reset_period=1000,
            base_task=_base,
            paper_name=_paper,
            reset_penalty=_penalty,
        )
    )
