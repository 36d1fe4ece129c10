"""The ‖a‖²₂ reward penalty of the paper (section 5, "‖a‖²₂-penalty (R)"), Gymnasium only.

Every reward becomes ``r − τ·‖a‖²₂`` with ``a`` the action rescaled to ``[−1, 1]^|A|`` from the
action space's bounds (the squashed action ``a = tanh(x)`` of SAC); τ was tuned over
``1e-5 … 1``. :func:`action_penalty` is the one formula: the wrapper below and
``ContinuingSAC(reward_action_penalty=τ)`` both use it, so the two give the same rewards.

This module imports neither Stable-Baselines3 nor torch.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


def unit_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Rescale ``action`` from ``[low, high]`` to ``[−1, 1]`` (dimensions with an infinite
    bound are left as they are).

    >>> unit_action(np.array([0.2, 0.0]), np.array([-0.4, -1.0]), np.array([0.4, 1.0]))
    array([0.5, 0. ])
    """
    action = np.asarray(action, dtype=np.float64)
    low = np.asarray(low, dtype=np.float64)
    high = np.asarray(high, dtype=np.float64)
    finite = np.isfinite(low) & np.isfinite(high)
    scaled = np.where(
        finite, 2.0 * (action - low) / np.where(finite, high - low, 1.0) - 1.0, action
    )
    return scaled


def action_penalty(unit_actions: np.ndarray, tau: float) -> np.ndarray:
    """``−τ·‖a‖²₂`` of each action (last axis), ``a`` already in ``[−1, 1]^|A|``.

    >>> action_penalty(np.array([[0.5, -0.5], [1.0, 0.0]]), tau=0.1)
    array([-0.05, -0.1 ])
    """
    a = np.asarray(unit_actions, dtype=np.float64)
    return -float(tau) * np.square(a).sum(axis=-1)


class ObservationRange:
    """Running per-dimension minimum and maximum of the observations seen so far, and the state
    term of the authors' reward penalty (their ``ob_ac_norm``), plain numpy state.

    The penalty of a state ``s`` is ``−τ·‖s − c‖²₂`` with ``c = (min + max)/2`` of every
    observation so far, ``s`` included (``robot/sim/sac_continuous_action_original.py``,
    lines 476–481 of ``homayoonfarrahi/embodiment-resets-study``).

    >>> obs_range = ObservationRange(2)
    >>> obs_range.penalty(np.array([[0.0, 2.0]]), tau=0.5)  # c = s: nothing to pay
    array([-0.])
    >>> obs_range.penalty(np.array([[2.0, 2.0]]), tau=0.5)  # c = (1, 2): −0.5·1²
    array([-0.5])

    :param dim: the size of a (flattened) observation.
    """

    def __init__(self, dim: int) -> None:
        self.low = np.full(dim, np.inf)
        self.high = np.full(dim, -np.inf)

    def penalty(self, observations: np.ndarray, tau: float) -> np.ndarray:
        """Widen the range with ``observations`` (one row per environment), then return
        ``−τ·‖s − c‖²₂`` of each row."""
        obs = np.asarray(observations, dtype=np.float64).reshape(len(observations), -1)
        self.low = np.minimum(self.low, obs.min(axis=0))
        self.high = np.maximum(self.high, obs.max(axis=0))
        center = (self.high + self.low) / 2.0
        return -float(tau) * np.square(obs - center).sum(axis=-1)


def check_tau(tau: Any, name: str = "tau") -> float:
    """``tau`` as a float; ``ValueError`` unless it is a finite number ``>= 0``."""
    if isinstance(tau, bool) or not isinstance(tau, (int, float, np.floating)):
        raise TypeError(f"{name} must be a float >= 0, got {tau!r}")
    if not np.isfinite(tau) or tau < 0:
        raise ValueError(f"{name} must be a finite float >= 0, got {tau!r}")
    return float(tau)


class ActionPenaltyReward(
    gym.Wrapper[Any, np.ndarray, Any, np.ndarray], gym.utils.RecordConstructorArgs
):
    """Add ``−τ·‖a‖²₂`` to every reward (``a`` rescaled to ``[−1, 1]``).

    The penalty is reported in ``info["reward_action_penalty"]``; ``info["original_reward"]``
    (the stock task's reward) is left as the task set it, or set to the unpenalized reward.

    >>> from wrappers import make_env
    >>> env = ActionPenaltyReward(make_env("ContinuingReacher-noreset"), tau=0.01)
    >>> _ = env.reset(seed=0)
    >>> _, reward, _, _, info = env.step(np.array([1.0, -1.0], dtype=np.float32))
    >>> info["reward_action_penalty"]
    -0.02

    :param env: a task with a ``Box`` action space.
    :param tau: τ ≥ 0, the penalty's weight.
    """

    def __init__(self, env: gym.Env, tau: float) -> None:
        if not isinstance(env.action_space, gym.spaces.Box):
            kind = type(env.action_space).__name__
            raise TypeError(f"ActionPenaltyReward needs a Box action space, got {kind}")
        tau = check_tau(tau)
        gym.utils.RecordConstructorArgs.__init__(self, tau=tau)
        gym.Wrapper.__init__(self, env)
        self.tau = tau

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        box = self.env.action_space
        assert isinstance(box, gym.spaces.Box)
        penalty = float(action_penalty(unit_action(action, box.low, box.high), self.tau))
        info = dict(info)
        info.setdefault("original_reward", float(reward))
        info["reward_action_penalty"] = penalty
        return obs, float(reward) + penalty, terminated, truncated, info
