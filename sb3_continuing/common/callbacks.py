"""Walking SB3 callbacks: the callbacks inside lists, ``CallbackList`` and the callbacks that
hold others (``EvalCallback``'s ``callback_on_new_best``...), and the ``release`` seam.

A callback that holds something for the length of a ``learn`` (a folder lock, signal handlers:
:class:`~sb3_continuing.runs.checkpoint.CheckpointCallback`) gives it back in a ``release()``
method. SB3 calls no callback when ``learn`` raises, so
:meth:`~sb3_continuing.sac.continuing_sac.ContinuingSAC.learn` calls :func:`release_callbacks`
whatever ends it; the algorithm needs to know nothing of what is released.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, CallbackList

__all__ = ["flat_callbacks", "release_callbacks"]


def flat_callbacks(callback: Any) -> list[BaseCallback]:
    """Every callback in ``callback`` (one, a list or a ``CallbackList``, nested ones included).

    >>> from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    >>> a, b = CheckpointCallback(10, "x"), CheckpointCallback(10, "y")
    >>> flat_callbacks([a, CallbackList([b])]) == [a, b]
    True
    """
    if isinstance(callback, list):
        return [c for child in callback for c in flat_callbacks(child)]
    if isinstance(callback, CallbackList):
        return [c for child in callback.callbacks for c in flat_callbacks(child)]
    if isinstance(callback, BaseCallback):
        nested = [callback]
        for attr in ("callback", "callback_on_new_best", "callback_after_eval"):
            child = getattr(callback, attr, None)
            if isinstance(child, BaseCallback):
                nested += flat_callbacks(child)
        return nested
    return []


def release_callbacks(callback: Any) -> None:
    """Call ``release()`` on every callback in ``callback`` that has one."""
    for cb in flat_callbacks(callback):
        release = getattr(cb, "release", None)
        if callable(release):
            release()
