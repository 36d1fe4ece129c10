"""The commands: ``python -m sb3_continuing.train|tune|sweep|evaluate|plot|demo`` (argument
parsing and ``main``; the work is done by :mod:`sb3_continuing.runs` and
:mod:`sb3_continuing.experiments`).

Before the package had rooms ``sb3_continuing.cli`` was the module of the commands' shared parts;
its names (``ArgumentParser``, ``run_main``...) are still read from here, from
:mod:`sb3_continuing.runs.command_line`.
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    return getattr(importlib.import_module("sb3_continuing.runs.command_line"), name)
