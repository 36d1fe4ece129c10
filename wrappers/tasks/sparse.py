r"""Sparse-reward tasks of the appendix: HalfCheetah, InvertedPendulum, InvertedDoublePendulum.

All three come from Gymnasium's MuJoCo v5 tasks, have **no state-based resets** (they never
return ``terminated=True``), and are registered as ``NAME-reset`` (a time-based reset every 1000
steps, reported as ``truncated``) and ``NAME-noreset``. A reset moves the robot only (there is
nothing else in these scenes). ``info["original_reward"]`` is the stock task's reward of the step.

# SparseHalfCheetah

## Description
HalfCheetah-v5 with a sparse reward for distance: ±``payment`` (100) for every ``distance``
(3 m) moved forward or backward since the last payment, and the body's pitch (the ``rooty``
hinge) limited to [−1.2, 1.2] rad in the shipped model ``sparse_half_cheetah.xml`` so that the
cheetah cannot flip onto its back.

## Spaces
Those of HalfCheetah-v5: actions ``Box(-1, 1, (6,), float32)`` (thigh, shin and foot torques of
the back and front legs), observations ``Box(-inf, inf, (17,), float64)`` (positions without x,
then velocities).

## Rewards
Two running trackers hold the minimum ``x_min`` and the maximum ``x_max`` of the forward
position ``x`` (the ``rootx`` joint) since the last payment. After each step, with ``x`` the new
position,

* ``x − x_min ≥ distance`` → reward ``+payment``, and both trackers restart at ``x``;
* else ``x_max − x ≥ distance`` → reward ``−payment``, and both trackers restart at ``x``;
* else reward 0.

So running 9 m forward pays +100 three times, and going 3 m back then 3 m forward again pays
−100 then +100: there is nothing to gain by oscillating. At most one payment is made per step
(a step moves the cheetah a few centimetres).

**Departure from the authors' code:** the authors keep the trackers across resets, so a reset
that carries the cheetah back 3 m or more pays −100. Here a reset is not movement: the trackers
**restart at the position after the reset**, so a reset never pays anything.

``info``: ``original_reward`` (HalfCheetah-v5's ``ẋ − 0.1·‖a‖²``), ``reward_forward``,
``reward_ctrl``, ``reward_sparse`` (the reward returned), ``x_position``, ``x_velocity``,
``x_min``, ``x_max`` (the trackers after the step) and ``payments`` (net count since the reset:
+1 per forward, −1 per backward payment).

## Starting state
HalfCheetah-v5's: positions uniform within ±0.1 and velocities Gaussian with scale 0.1 around
the initial pose (``reset_noise_scale``).

## Arguments
| Parameter         | Default | Description                                             |
|-------------------|---------|---------------------------------------------------------|
| ``distance``      | 3.0     | metres moved since the last payment that earn one       |
| ``payment``       | 100.0   | size of each payment                                    |
| ``xml_file``      | shipped | MuJoCo model (``sparse_half_cheetah.xml``, pitch ±1.2)  |
| other arguments   | —       | passed to Gymnasium's ``HalfCheetahEnv``                |

# SparseInvertedPendulum

## Description
InvertedPendulum-v5 where the pole swings freely (the ``hinge`` joint has no limit in the shipped
``sparse_inverted_pendulum.xml``; the stock model limits it to ±90°), so a fallen pole can be
swung back up, and where falling ends nothing.

## Spaces
Actions ``Box(-3, 3, (1,), float32)`` (force on the cart). Observations ``Box(-inf, inf, (4,),
float64)``: cart position, **pole angle wrapped to (−π, π]**, cart velocity, pole angular
velocity.

## Rewards
``reward = 1[|θ| ≤ max_angle]`` with θ the wrapped pole angle from vertical and ``max_angle``
0.2 rad. ``info["original_reward"]`` is InvertedPendulum-v5's ``1[|θ_raw| ≤ 0.2]`` on the raw
(unwrapped) angle, what the stock task would pay; ``info["pole_angle"]`` is θ.

## Starting state
InvertedPendulum-v5's: positions and velocities uniform within ±0.01 of upright at rest.

## Arguments
``max_angle`` (0.2), ``xml_file`` (shipped), and Gymnasium's ``InvertedPendulumEnv`` arguments.

# SparseInvertedDoublePendulum

## Description
InvertedDoublePendulum-v5 without its termination: the poles may fall and be swung back up (its
hinges have no limits in the stock model).

## Spaces
Those of InvertedDoublePendulum-v5: actions ``Box(-1, 1, (1,), float32)``, observations
``Box(-inf, inf, (9,), float64)``.

## Rewards
``reward = 1[y_tip ≥ min_tip_height]``, with ``y_tip`` the height of the ``tip`` site at the end of
the second pole and ``min_tip_height`` 1.0 (the stock task terminates when ``y_tip ≤ 1``).
``info["original_reward"]`` is InvertedDoublePendulum-v5's reward (alive bonus while
``y_tip > 1``, minus its distance and velocity penalties), ``info["tip_height"]`` is ``y_tip``.

## Starting state
InvertedDoublePendulum-v5's: positions uniform within ±0.1, velocities Gaussian with scale 0.1.

## Arguments
``min_tip_height`` (1.0) and Gymnasium's ``InvertedDoublePendulumEnv`` arguments.

## Version history
* v0 (sb3-continuing 0.1.0): first version of all three, from the Gymnasium v5 tasks.

>>> from wrappers import make_env
>>> env = make_env("SparseInvertedPendulum-noreset")
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> reward, terminated
(1.0, False)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv
from gymnasium.envs.mujoco.inverted_double_pendulum_v5 import InvertedDoublePendulumEnv
from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv

from wrappers.registry import TaskSpec, asset_path, register_task

__all__ = [
    "SparseHalfCheetah",
    "SparseInvertedDoublePendulum",
    "SparseInvertedPendulum",
    "wrap_angle",
]

StepResult = tuple[np.ndarray, float, bool, bool, dict[str, Any]]


def wrap_angle(theta: float) -> float:
    """Wrap an angle to (−π, π]: ``wrap_angle(π) == π``, ``wrap_angle(−π) == π``.

    >>> round(wrap_angle(2 * math.pi + 0.1), 12)
    0.1
    """
    return math.pi - (math.pi - float(theta)) % (2.0 * math.pi)


def _positive(name: str, value: float) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    if not value > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return float(value)


class SparseHalfCheetah(HalfCheetahEnv):
    """HalfCheetah-v5 paying ±100 per 3 m moved since the last payment, pitch limited to ±1.2 rad.

    The running minimum and maximum of the forward position restart at every reset (the
    authors' code keeps them, so a reset that carries the robot back pays −100; here it pays
    nothing).

    :param distance: metres moved forward (backward) since the last payment that earn
        ``+payment`` (``−payment``).
    :param payment: size of each payment.
    :param xml_file: MuJoCo model; defaults to the shipped ``sparse_half_cheetah.xml``.
    :param kwargs: passed to Gymnasium's ``HalfCheetahEnv``.
    """

    def __init__(
        self,
        distance: float = 3.0,
        payment: float = 100.0,
        xml_file: str | None = None,
        **kwargs: Any,
    ) -> None:
        self._distance = _positive("distance", distance)
        self._payment = float(payment)
        self.x_min = 0.0
        self.x_max = 0.0
        self.payments = 0
        super().__init__(
            xml_file=xml_file if xml_file is not None else asset_path("sparse_half_cheetah.xml"),
            **kwargs,
        )
        self._ezpickle_args = ()
        self._ezpickle_kwargs = {
            "distance": distance,
            "payment": payment,
            "xml_file": xml_file,
            **kwargs,
        }

    def step(self, action: np.ndarray) -> StepResult:  # type: ignore[override]
        x_before = float(self.data.qpos[0])
        self.do_simulation(action, self.frame_skip)
        x = float(self.data.qpos[0])
        x_velocity = (x - x_before) / self.dt
        observation = self._get_obs()
        original_reward, reward_info = self._get_rew(x_velocity, action)

        self.x_min = min(self.x_min, x)
        self.x_max = max(self.x_max, x)
        reward = 0.0
        if x - self.x_min >= self._distance:
            reward, self.payments = self._payment, self.payments + 1
        elif self.x_max - x >= self._distance:
            reward, self.payments = -self._payment, self.payments - 1
        if reward != 0.0:
            self.x_min = self.x_max = x

        info = {
            **reward_info,
            "original_reward": float(original_reward),
            "reward_sparse": reward,
            "x_position": x,
            "x_velocity": x_velocity,
            "x_min": self.x_min,
            "x_max": self.x_max,
            "payments": self.payments,
        }
        if self.render_mode == "human":
            self.render()
        return observation, reward, False, False, info

    def reset_model(self) -> np.ndarray:
        observation = super().reset_model()
        # A reset is not movement: the trackers restart at the position after the reset.
        self.x_min = self.x_max = float(self.data.qpos[0])
        self.payments = 0
        return observation

    def get_task_state(self) -> dict[str, Any]:
        """The two trackers and the payment count (see :mod:`wrappers.state`)."""
        return {"x_min": self.x_min, "x_max": self.x_max, "payments": self.payments}

    def set_task_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_task_state` returned."""
        self.x_min = float(state["x_min"])
        self.x_max = float(state["x_max"])
        self.payments = int(state["payments"])


class SparseInvertedPendulum(InvertedPendulumEnv):
    """InvertedPendulum-v5 paying 1 while the pole is within 0.2 rad of vertical; never ends.

    :param max_angle: largest ``|θ|`` (rad, θ wrapped to (−π, π]) that is paid.
    :param xml_file: MuJoCo model; defaults to the shipped ``sparse_inverted_pendulum.xml``
        (hinge without limits).
    :param kwargs: passed to Gymnasium's ``InvertedPendulumEnv``.
    """

    def __init__(self, max_angle: float = 0.2, xml_file: str | None = None, **kwargs: Any) -> None:
        self._max_angle = _positive("max_angle", max_angle)
        super().__init__(
            xml_file=xml_file
            if xml_file is not None
            else asset_path("sparse_inverted_pendulum.xml"),
            **kwargs,
        )
        self._ezpickle_args = ()
        self._ezpickle_kwargs = {"max_angle": max_angle, "xml_file": xml_file, **kwargs}

    def pole_angle(self) -> float:
        """The pole's angle from vertical, wrapped to (−π, π]."""
        return wrap_angle(self.data.qpos[1])

    def _get_obs(self) -> np.ndarray:
        obs = np.concatenate([self.data.qpos, self.data.qvel]).ravel()
        obs[1] = self.pole_angle()
        return obs

    def step(self, action: np.ndarray) -> StepResult:  # type: ignore[override]
        self.do_simulation(action, self.frame_skip)
        observation = self._get_obs()
        theta = self.pole_angle()
        reward = 1.0 if abs(theta) <= self._max_angle else 0.0
        raw = np.concatenate([self.data.qpos, self.data.qvel])
        stock_terminated = bool(not np.isfinite(raw).all() or abs(raw[1]) > 0.2)
        info = {
            "original_reward": float(not stock_terminated),
            "reward_sparse": reward,
            "pole_angle": theta,
        }
        if self.render_mode == "human":
            self.render()
        return observation, reward, False, False, info


class SparseInvertedDoublePendulum(InvertedDoublePendulumEnv):
    """InvertedDoublePendulum-v5 paying 1 while the tip is at least 1 high; never ends.

    :param min_tip_height: smallest height of the ``tip`` site that is paid.
    :param kwargs: passed to Gymnasium's ``InvertedDoublePendulumEnv``.
    """

    def __init__(self, min_tip_height: float = 1.0, **kwargs: Any) -> None:
        self._min_tip_height = float(min_tip_height)
        super().__init__(**kwargs)
        self._ezpickle_args = ()
        self._ezpickle_kwargs = {"min_tip_height": min_tip_height, **kwargs}

    def tip_height(self) -> float:
        """Height of the ``tip`` site at the end of the second pole."""
        return float(self.data.site_xpos[0][2])

    def step(self, action: np.ndarray) -> StepResult:  # type: ignore[override]
        self.do_simulation(action, self.frame_skip)
        x, _, y = self.data.site_xpos[0]
        observation = self._get_obs()
        original_reward, reward_info = self._get_rew(x, y, bool(y <= 1))
        reward = 1.0 if y >= self._min_tip_height else 0.0
        info = {
            **reward_info,
            "original_reward": float(original_reward),
            "reward_sparse": reward,
            "tip_height": float(y),
        }
        if self.render_mode == "human":
            self.render()
        return observation, reward, False, False, info


for _cls, _base, _paper in (
    (SparseHalfCheetah, "HalfCheetah-v5", "sparse HalfCheetah"),
    (SparseInvertedPendulum, "InvertedPendulum-v5", "sparse InvertedPendulum"),
    (SparseInvertedDoublePendulum, "InvertedDoublePendulum-v5", "sparse InvertedDoublePendulum"),
):
    register_task(
        TaskSpec(
            name=_cls.__name__,
            make=_cls,
            reset_period=1000,
            base_task=_base,
            paper_name=_paper,
            reset_penalty=0.0,
        )
    )
