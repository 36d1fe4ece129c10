"""SB3's ``Monitor`` with constant memory between resets.

SB3's :class:`~stable_baselines3.common.monitor.Monitor` keeps every reward since the last reset
in a list, only to take its ``sum`` and ``len`` when the episode ends. On a task without resets
that list grows for as long as the run lasts (and goes into every checkpoint).
:class:`ContinuingMonitor` keeps the running sum and count instead; ``sum(monitor.rewards)`` and
``len(monitor.rewards)`` give exactly what SB3's list would (the same additions in the same order).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from stable_baselines3.common.monitor import Monitor


class RewardSum:
    """A stand-in for a list of rewards that remembers only their sum and count.

    >>> rewards = RewardSum()
    >>> rewards.append(1.5); rewards.append(2.0)
    >>> sum(rewards), len(rewards)
    (3.5, 2)
    """

    __slots__ = ("count", "total")

    def __init__(self, rewards: Iterable[float] = ()) -> None:
        self.total = 0.0
        self.count = 0
        for r in rewards:
            self.append(r)

    def append(self, reward: float) -> None:
        self.total += float(reward)  # the same left-to-right additions as sum(list)
        self.count += 1

    def __iter__(self) -> Iterator[float]:
        # sum(self) == 0.0 + total == total, as sum(list) of the same rewards
        yield self.total

    def __len__(self) -> int:
        return self.count

    def __repr__(self) -> str:
        return f"RewardSum(total={self.total!r}, count={self.count})"


class ContinuingMonitor(Monitor):
    """:class:`~stable_baselines3.common.monitor.Monitor` whose ``rewards`` is a
    :class:`RewardSum`: the same episode statistics, constant memory between resets."""

    @property  # type: ignore[override]
    def rewards(self) -> RewardSum:
        return self._reward_sum

    @rewards.setter
    def rewards(self, value: Iterable[float]) -> None:
        self._reward_sum = value if isinstance(value, RewardSum) else RewardSum(value)
