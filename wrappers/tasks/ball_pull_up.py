r"""BallPullUp: a simulated stand-in for the paper's real-robot *ball pull-up* task (appendix A.5).

## Description
A screen shows a 2D ball that falls under gravity and a horizontal boundary line near the
bottom. A ring, the *cursor*, marks where the end effector of a 2-joint planar arm points: the
arm moves in a plane parallel to the screen and its end effector points perpendicular to that
plane, so the ray from the end effector meets the screen at the end effector's own ``(x, y)``
(the forward kinematics of the arm, clipped to the screen). Moving the cursor near the ball
pushes the ball in the direction of the cursor's movement. The task is to keep the ball above
the line for as long as possible: the cursor has to get under the ball and sweep up.

Everything is pure numpy (no MuJoCo, no rendering library), deterministic given the seed.

Screen coordinates are ``x`` (right) and ``y`` (up), both in [0, 1] (a square screen).

## Dynamics (one step of ``dt`` seconds)
1. The action ``a ∈ [-1, 1]²`` commands joint velocities ``a · max_joint_speed``; the joint
   velocities follow the command with a first-order lag of time constant ``joint_lag``
   (``q̇ ← q̇ + (1 − e^{−dt/joint_lag}) · (a · max_joint_speed − q̇)``), as a velocity-controlled
   arm with limited acceleration; ``q ← clip(q + q̇·dt, joint limits)`` (a joint that hits its
   limit stops).
2. Cursor: ``c = clip(base + l₁·(cos q₁, sin q₁) + l₂·(cos(q₁+q₂), sin(q₁+q₂)), 0, 1)``, its
   velocity ``ċ = (c_new − c_old) / dt``.
3. Ball acceleration ``p̈ = (0, −gravity) + push_gain · w · ċ − ball_drag · ṗ`` with the weight
   ``w = max(0, 1 − ‖p − c‖ / push_radius)``; semi-implicit Euler; the ball bounces off the
   screen's edges with restitution ``restitution`` and its speed is capped at ``max_ball_speed``.

## Action space
``Box(-1, 1, (2,), float32)``: joint velocity commands of the shoulder and the elbow, as a
fraction of ``max_joint_speed``.

## Observation space
``Dict``:

| key         | space                               | content                                  |
|-------------|-------------------------------------|------------------------------------------|
| ``image``   | ``Box(0, 255, (84, 84, 3), uint8)`` | RGB image of the screen, channel-last    |
| ``proprio`` | ``Box((4,), float32)``              | ``q₁, q₂`` (rad), ``q̇₁, q̇₂`` (rad/s)     |

The image shows the ball (white disk), the boundary line (red) and the cursor (green ring) on
a dark background; row 0 is the top of the screen. ``render()`` (``render_mode="rgb_array"``)
returns the same picture at ``render_size`` pixels.

## Rewards
``reward = +1`` while the ball's centre is above the line (``p_y > line_height``), else
``−10`` (``reward_above`` and ``reward_below``). ``info``: ``original_reward`` (the same reward:
this task is its own base task), ``ball_above_line`` (bool), ``ball_position``,
``cursor_position``.

## Starting state and resets
The ball is placed (uniformly with ``x ∈ [0.2, 0.8]``, ``y ∈ [0.55, 0.85]``, at rest) at the
first reset, at every ``reset(seed=...)`` (a seed restarts the whole task, so seeded resets are
reproducible) and on ``reset(options={"new_ball": True})``. Every reset puts the **arm** at the
fixed home pose ``home_pose`` (default ``(0.644, 1.966)`` rad: the cursor at the screen's centre)
at rest;
the ball stays where it is. The task never terminates; ``BallPullUp-reset`` truncates every 250
steps (a time-based arm reset), ``BallPullUp-noreset`` never.

## What differs from the real robot (UR5, ReLoD; appendix A.5)
* The arm is a 2-joint planar arm whose end-effector position *is* the cursor; the real UR5
  has 6 joints and the cursor is where the ray perpendicular to its end effector meets the
  monitor, so orientation matters there and the cursor–joint map is far more nonlinear.
* The image is a rendering of the whole screen from a fixed viewpoint; on the real robot the
  camera is mounted on the end effector, so the view moves with the arm and shows the monitor
  in perspective, with lighting, blur and the room around it.
* No latency, no sensor noise, no emergency stops, no safety limits beyond the joint limits;
  the control step is exact (``dt`` = 0.04 s, 25 Hz) where the real loop jitters.
* The ball's physics (gravity, push by the cursor's movement, bounces) are guessed from the
  paper's description; the real screen program's constants are not published.

## Arguments
| Parameter           | Default        | Description                                        |
|---------------------|----------------|----------------------------------------------------|
| ``image_size``      | 84             | side of the observed image (pixels)                |
| ``render_size``     | 256            | side of the ``render()`` image (pixels)            |
| ``dt``              | 0.04           | seconds per step                                   |
| ``gravity``         | 1.0            | screen heights / s²                                |
| ``line_height``     | 0.25           | height of the boundary line                        |
| ``ball_radius``     | 0.05           | ball radius                                        |
| ``push_radius``     | 0.15           | range of the cursor's push (centre to centre)      |
| ``push_gain``       | 15.0           | acceleration per unit of cursor speed, at contact  |
| ``ball_drag``       | 0.5            | viscous drag on the ball (1/s)                     |
| ``restitution``     | 0.5            | bounce coefficient at the screen's edges           |
| ``max_ball_speed``  | 3.0            | cap on the ball's speed                            |
| ``link_lengths``    | (0.7, 0.65)    | arm links (screen units)                           |
| ``arm_base``        | (0.5, −0.25)   | the arm's base, below the screen's bottom edge     |
| ``max_joint_speed`` | 1.5            | rad/s at ``|a| = 1``                               |
| ``joint_lag``       | 0.1            | time constant of the joint-velocity response (s)   |
| ``joint_limits``    | ((−1, π+1), (−3, 3)) | joint angle ranges (rad)                     |
| ``home_pose``       | (0.644, 1.966) | arm pose after every reset (rad)                   |
| ``reward_above``    | 1.0            | reward while the ball is above the line            |
| ``reward_below``    | −10.0          | reward otherwise                                   |
| ``render_mode``     | None           | ``None`` or ``"rgb_array"``                        |

## Task state (checkpoints)
``get_task_state()`` / ``set_task_state()`` hold the ball's position and velocity, the arm's
joint angles and velocities, the cursor and whether the next reset must place the ball (see
:mod:`wrappers.state`); the random generator is saved apart.

## Version history
* v0 (sb3-continuing 0.1.0): first version.

>>> from wrappers import make_env
>>> env = make_env("BallPullUp-noreset")
>>> obs, info = env.reset(seed=0)
>>> obs["image"].shape, obs["image"].dtype.name, obs["proprio"].shape
((84, 84, 3), 'uint8', (4,))
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> reward in (1.0, -10.0), terminated, truncated
(True, False, False)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wrappers.registry import TaskSpec, register_task

__all__ = ["BallPullUp"]

_BACKGROUND = np.array([25, 25, 30], dtype=np.float32)
_BALL_COLOUR = np.array([240, 240, 240], dtype=np.float32)
_LINE_COLOUR = np.array([220, 40, 40], dtype=np.float32)
_CURSOR_COLOUR = np.array([40, 220, 60], dtype=np.float32)
_CURSOR_RADIUS = 0.045  # ring radius (screen units)
_CURSOR_WIDTH = 0.012  # ring thickness
_LINE_WIDTH = 0.024


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


class BallPullUp(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """A ball on a screen, pushed by a cursor that a 2-joint planar arm points (see module doc).

    :param image_size: side of the observed square image in pixels.
    :param render_size: side of the ``render()`` image in pixels.
    :param dt: seconds per step.
    :param gravity: downward acceleration of the ball (screen heights / s²).
    :param line_height: height of the boundary line in [0, 1].
    :param ball_radius: radius of the ball (screen units).
    :param push_radius: centre-to-centre distance within which the cursor pushes the ball.
    :param push_gain: ball acceleration per unit of cursor velocity at zero distance.
    :param ball_drag: viscous drag coefficient of the ball (1/s).
    :param restitution: bounce coefficient at the screen's edges, in [0, 1].
    :param max_ball_speed: cap on the ball's speed.
    :param link_lengths: the arm's two link lengths (screen units).
    :param arm_base: screen position of the arm's base (it may lie off the screen).
    :param max_joint_speed: joint speed (rad/s) commanded by an action of magnitude 1.
    :param joint_lag: time constant (s) of the joint velocity's response to the command.
    :param joint_limits: ``((low₁, high₁), (low₂, high₂))`` joint angle ranges (rad).
    :param home_pose: joint angles after every reset (rad).
    :param reward_above: reward while the ball's centre is above the line.
    :param reward_below: reward otherwise.
    :param render_mode: ``None`` or ``"rgb_array"``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}  # noqa: RUF012 (Gymnasium's)

    def __init__(
        self,
        image_size: int = 84,
        render_size: int = 256,
        dt: float = 0.04,
        gravity: float = 1.0,
        line_height: float = 0.25,
        ball_radius: float = 0.05,
        push_radius: float = 0.15,
        push_gain: float = 15.0,
        ball_drag: float = 0.5,
        restitution: float = 0.5,
        max_ball_speed: float = 3.0,
        link_lengths: Sequence[float] = (0.7, 0.65),
        arm_base: Sequence[float] = (0.5, -0.25),
        max_joint_speed: float = 1.5,
        joint_lag: float = 0.1,
        joint_limits: Sequence[Sequence[float]] = ((-1.0, math.pi + 1.0), (-3.0, 3.0)),
        home_pose: Sequence[float] = (0.644, 1.966),
        reward_above: float = 1.0,
        reward_below: float = -10.0,
        render_mode: str | None = None,
    ) -> None:
        for name, size in (("image_size", image_size), ("render_size", render_size)):
            if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 8:
                raise ValueError(f"{name} must be an integer >= 8, got {size!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not 0.0 < float(line_height) < 1.0:
            raise ValueError(f"line_height must be in (0, 1), got {line_height!r}")
        if not 0.0 <= float(restitution) <= 1.0:
            raise ValueError(f"restitution must be in [0, 1], got {restitution!r}")
        if not float(ball_drag) >= 0.0:
            raise ValueError(f"ball_drag must be >= 0, got {ball_drag!r}")
        if not float(gravity) >= 0.0:
            raise ValueError(f"gravity must be >= 0, got {gravity!r}")
        self.image_size = int(image_size)
        self.render_size = int(render_size)
        self.dt = _positive("dt", dt)
        self.gravity = float(gravity)
        self.line_height = float(line_height)
        self.ball_radius = _positive("ball_radius", ball_radius)
        if self.ball_radius >= 0.25:
            raise ValueError(f"ball_radius must be < 0.25, got {ball_radius!r}")
        self.push_radius = _positive("push_radius", push_radius)
        self.push_gain = float(push_gain)
        self.ball_drag = float(ball_drag)
        self.restitution = float(restitution)
        self.max_ball_speed = _positive("max_ball_speed", max_ball_speed)
        links = np.asarray(link_lengths, dtype=np.float64)
        if links.shape != (2,) or not np.all(links > 0):
            raise ValueError(f"link_lengths must be two positive numbers, got {link_lengths!r}")
        self.link_lengths = links
        base = np.asarray(arm_base, dtype=np.float64)
        if base.shape != (2,) or not np.all(np.isfinite(base)):
            raise ValueError(f"arm_base must be two finite numbers, got {arm_base!r}")
        self.base = base
        self.max_joint_speed = _positive("max_joint_speed", max_joint_speed)
        self.joint_lag = _positive("joint_lag", joint_lag)
        limits = np.asarray(joint_limits, dtype=np.float64)
        if limits.shape != (2, 2) or not np.all(limits[:, 0] < limits[:, 1]):
            raise ValueError(
                f"joint_limits must be ((low1, high1), (low2, high2)) with low < high, "
                f"got {joint_limits!r}"
            )
        self.joint_low, self.joint_high = limits[:, 0].copy(), limits[:, 1].copy()
        home = np.asarray(home_pose, dtype=np.float64)
        if home.shape != (2,) or np.any(home < self.joint_low) or np.any(home > self.joint_high):
            raise ValueError(f"home_pose must be two angles within joint_limits, got {home_pose!r}")
        self.home_pose = home
        self.reward_above = float(reward_above)
        self.reward_below = float(reward_below)
        self.render_mode = render_mode

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        proprio_high = np.concatenate(
            [
                np.maximum(np.abs(self.joint_low), np.abs(self.joint_high)),
                np.full(2, self.max_joint_speed),
            ]
        ).astype(np.float32)
        self.observation_space = spaces.Dict(  # type: ignore[assignment]
            {
                "image": spaces.Box(
                    0, 255, shape=(self.image_size, self.image_size, 3), dtype=np.uint8
                ),
                "proprio": spaces.Box(-proprio_high, proprio_high, dtype=np.float32),
            }
        )
        self._grids: dict[int, tuple[np.ndarray, np.ndarray]] = {}

        # Simulator state.
        self.ball_pos = np.array([0.5, 0.7])
        self.ball_vel = np.zeros(2)
        self.qpos = self.home_pose.copy()
        self.qvel = np.zeros(2)
        self.cursor = self.cursor_of(self.qpos)
        self._place_ball_on_reset = True

    # ------------------------------------------------------------------ kinematics
    def cursor_of(self, qpos: np.ndarray) -> np.ndarray:
        """Screen position the arm points at in pose ``qpos`` (forward kinematics, clipped)."""
        l1, l2 = self.link_lengths
        q1, q2 = float(qpos[0]), float(qpos[1])
        tip = self.base + np.array(
            [l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l1 * math.sin(q1) + l2 * math.sin(q1 + q2)]
        )
        return np.clip(tip, 0.0, 1.0)

    def jacobian(self, qpos: np.ndarray) -> np.ndarray:
        """``∂ cursor / ∂ q`` (2×2) of the unclipped forward kinematics at ``qpos``."""
        l1, l2 = self.link_lengths
        q1, q12 = float(qpos[0]), float(qpos[0] + qpos[1])
        return np.array(
            [
                [-l1 * math.sin(q1) - l2 * math.sin(q12), -l2 * math.sin(q12)],
                [l1 * math.cos(q1) + l2 * math.cos(q12), l2 * math.cos(q12)],
            ]
        )

    # ------------------------------------------------------------------ gym API
    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {np.shape(action)}")
        a = np.clip(a, -1.0, 1.0)
        dt = self.dt

        # 1. Arm: lagged joint-velocity control, joint limits stop the joint.
        blend = 1.0 - math.exp(-dt / self.joint_lag)
        self.qvel = self.qvel + blend * (a * self.max_joint_speed - self.qvel)
        qpos = self.qpos + self.qvel * dt
        at_limit = (qpos < self.joint_low) | (qpos > self.joint_high)
        self.qpos = np.clip(qpos, self.joint_low, self.joint_high)
        self.qvel = np.where(at_limit, 0.0, self.qvel)

        # 2. Cursor and its velocity.
        cursor = self.cursor_of(self.qpos)
        cursor_vel = (cursor - self.cursor) / dt
        self.cursor = cursor

        # 3. Ball: gravity, push by the moving cursor, drag; semi-implicit Euler.
        distance = float(np.linalg.norm(self.ball_pos - cursor))
        weight = max(0.0, 1.0 - distance / self.push_radius)
        accel = (
            np.array([0.0, -self.gravity])
            + self.push_gain * weight * cursor_vel
            - self.ball_drag * self.ball_vel
        )
        vel = self.ball_vel + accel * dt
        speed = float(np.linalg.norm(vel))
        if speed > self.max_ball_speed:
            vel *= self.max_ball_speed / speed
        pos = self.ball_pos + vel * dt
        lo, hi = self.ball_radius, 1.0 - self.ball_radius
        for i in range(2):  # bounce off the screen's edges
            if pos[i] < lo:
                pos[i] = lo + self.restitution * (lo - pos[i])
                vel[i] = -self.restitution * vel[i]
            elif pos[i] > hi:
                pos[i] = hi - self.restitution * (pos[i] - hi)
                vel[i] = -self.restitution * vel[i]
        self.ball_pos = np.clip(pos, lo, hi)
        self.ball_vel = vel

        above = bool(self.ball_pos[1] > self.line_height)
        reward = self.reward_above if above else self.reward_below
        info = {
            "original_reward": reward,
            "ball_above_line": above,
            "ball_position": self.ball_pos.copy(),
            "cursor_position": self.cursor.copy(),
        }
        return self._get_obs(), reward, False, False, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        super().reset(seed=seed)
        new_ball = bool((options or {}).get("new_ball", False))
        if self._place_ball_on_reset or seed is not None or new_ball:
            self.ball_pos = np.array(
                [self.np_random.uniform(0.2, 0.8), self.np_random.uniform(0.55, 0.85)]
            )
            self.ball_vel = np.zeros(2)
            self._place_ball_on_reset = False
        # A reset moves the arm only: the ball stays where it is.
        self.qpos = self.home_pose.copy()
        self.qvel = np.zeros(2)
        self.cursor = self.cursor_of(self.qpos)
        info = {"ball_position": self.ball_pos.copy(), "cursor_position": self.cursor.copy()}
        return self._get_obs(), info

    def render(self) -> np.ndarray | None:
        """The screen as an RGB ``uint8`` array of ``render_size`` pixels (``rgb_array`` mode)."""
        if self.render_mode != "rgb_array":
            return None
        return self.draw(self.render_size)

    # ------------------------------------------------------------------ drawing
    def _grid(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        if size not in self._grids:
            centres = (np.arange(size, dtype=np.float32) + 0.5) / size
            x, y = np.meshgrid(centres, 1.0 - centres)  # row 0 is the top of the screen
            self._grids[size] = (x, y)
        return self._grids[size]

    def draw(self, size: int) -> np.ndarray:
        """Draw the current screen as a ``(size, size, 3)`` uint8 image (anti-aliased edges)."""
        x, y = self._grid(size)
        px = 1.0 / size
        img = np.broadcast_to(_BACKGROUND, (size, size, 3)).copy()

        def paint(coverage: np.ndarray, colour: np.ndarray) -> None:
            alpha = np.clip(coverage, 0.0, 1.0)[..., None]
            img[...] = img * (1.0 - alpha) + colour * alpha

        # Coverage of a shape ≈ signed distance to its edge in pixels, clipped to [0, 1].
        paint((0.5 * _LINE_WIDTH - np.abs(y - self.line_height)) / px + 0.5, _LINE_COLOUR)
        ball_d = np.hypot(x - self.ball_pos[0], y - self.ball_pos[1])
        paint((self.ball_radius - ball_d) / px + 0.5, _BALL_COLOUR)
        ring_d = np.abs(np.hypot(x - self.cursor[0], y - self.cursor[1]) - _CURSOR_RADIUS)
        paint((0.5 * _CURSOR_WIDTH - ring_d) / px + 0.5, _CURSOR_COLOUR)
        return np.rint(img).astype(np.uint8)

    def _get_obs(self) -> dict[str, np.ndarray]:
        proprio = np.concatenate([self.qpos, self.qvel]).astype(np.float32)
        return {"image": self.draw(self.image_size), "proprio": proprio}

    # ------------------------------------------------------------------ checkpoints
    def get_task_state(self) -> dict[str, Any]:
        """Ball, arm, cursor and the pending-placement flag (see :mod:`wrappers.state`)."""
        return {
            "ball_pos": self.ball_pos.copy(),
            "ball_vel": self.ball_vel.copy(),
            "qpos": self.qpos.copy(),
            "qvel": self.qvel.copy(),
            "cursor": self.cursor.copy(),
            "place_ball_on_reset": self._place_ball_on_reset,
        }

    def set_task_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_task_state` returned."""
        self.ball_pos = np.array(state["ball_pos"], dtype=np.float64)
        self.ball_vel = np.array(state["ball_vel"], dtype=np.float64)
        self.qpos = np.array(state["qpos"], dtype=np.float64)
        self.qvel = np.array(state["qvel"], dtype=np.float64)
        self.cursor = np.array(state["cursor"], dtype=np.float64)
        self._place_ball_on_reset = bool(state["place_ball_on_reset"])


def _make(**kwargs: Any) -> BallPullUp:
    return BallPullUp(**kwargs)


register_task(
    TaskSpec(
        name="BallPullUp",
        make=_make,
        reset_period=250,
        base_task="UR5 ball pull-up (simulated stand-in)",
        paper_name="ball pull-up",
        reset_penalty=0.0,
    )
)
