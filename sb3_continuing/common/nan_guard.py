"""Stop training at the first NaN or infinity, before it reaches a checkpoint.

A continuing run that diverges keeps running and keeps writing checkpoints of a broken model.
:func:`check_finite` turns a non-finite training quantity into a
:class:`NonFiniteTrainingError` whose one-line message names the quantity and the step;
:class:`~sb3_continuing.ContinuingSAC` checks every loss it logs, and
:class:`~sb3_continuing.runs.checkpoint.CheckpointCallback` checks the logged losses of any SB3
algorithm and refuses to write a checkpoint whose parameters or ``r_bar`` are not finite, so
the last checkpoint on disk is always a good one.

>>> check_finite("train/critic_loss", 0.5, step=10)
0.5
>>> check_finite("train/critic_loss", float("nan"), step=10)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
sb3_continuing.common.nan_guard.NonFiniteTrainingError: train/critic_loss is nan at step 10: ...
"""

from __future__ import annotations

import math


class NonFiniteTrainingError(FloatingPointError):
    """A loss, parameter or estimate became NaN or infinite.

    :param name: what became non-finite, e.g. ``"train/critic_loss"`` or ``"r_bar"``.
    :param value: its value (``nan``, ``inf`` or ``-inf``).
    :param step: the environment step (``num_timesteps``) at which it was seen.
    :param checkpoint: the last good checkpoint, if one is known.
    """

    def __init__(self, name: str, value: float, step: int, checkpoint: str | None = None) -> None:
        self.name = name
        self.value = value
        self.step = step
        self.checkpoint = checkpoint
        super().__init__(self._message())

    def _message(self) -> str:
        text = f"{self.name} is {self.value} at step {self.step}: training stopped"
        if self.checkpoint is not None:
            text += f"; the last good checkpoint is {self.checkpoint}"
        return text

    def with_checkpoint(self, checkpoint: str | None) -> NonFiniteTrainingError:
        """The same error, naming ``checkpoint`` as the last good one."""
        self.checkpoint = checkpoint
        self.args = (self._message(),)
        return self

    def __reduce__(self) -> tuple[type, tuple[str, float, int, str | None]]:
        return type(self), (self.name, self.value, self.step, self.checkpoint)


def check_finite(name: str, value: float, step: int) -> float:
    """Return ``value`` if it is finite, else raise :class:`NonFiniteTrainingError`.

    :param name: the quantity's name (a log key such as ``"train/actor_loss"``).
    :param value: its value.
    :param step: the current environment step.
    """
    value = float(value)
    if not math.isfinite(value):
        raise NonFiniteTrainingError(name, value, step)
    return value
