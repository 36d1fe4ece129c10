"""'Did you mean' for a misspelled name: one place for the hint that configs and classes give.

>>> did_you_mean("r_bar_stepsize", ["r_bar_step_size", "gamma"])
" (did you mean 'r_bar_step_size'?)"
"""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def did_you_mean(name: str, choices: Iterable[str], cutoff: float = 0.6) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``choices``, or ``""`` if none is close.

    :param name: the misspelled name.
    :param choices: the valid names.
    :param cutoff: :func:`difflib.get_close_matches`'s similarity cutoff.
    """
    close = difflib.get_close_matches(name, sorted(choices), n=1, cutoff=cutoff)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_keywords(func: Callable[..., Any], kwargs: Mapping[str, Any], owner: str) -> None:
    """Raise Python's ``TypeError`` for an unknown keyword of ``func`` a step early, with a hint.

    Nothing is checked if ``func`` takes ``**kwargs``.

    :param func: the function (e.g. a class's ``__init__``).
    :param kwargs: the keyword arguments of the call.
    :param owner: the name in the message (e.g. ``"ContinuingSAC"``).
    :raises TypeError: ``"ContinuingSAC got an unexpected keyword argument 'x' (did you mean
        'y'?)"``.
    """
    params = inspect.signature(func).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    names = [n for n, p in params.items() if n != "self" and p.kind is not p.VAR_POSITIONAL]
    for key in kwargs:
        if key not in params:
            raise TypeError(
                f"{owner} got an unexpected keyword argument {key!r}{did_you_mean(key, names)}"
            )
