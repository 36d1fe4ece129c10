"""Many agents in one process:
:class:`~sb3_continuing.population.population.ContinuingSACPopulation` and its stacked networks
and Adam (:mod:`~sb3_continuing.population.stacked_update`).

Before the package had rooms this was one module; its names (``ContinuingSACPopulation``,
``renumber_states``...) are still read from here, from
:mod:`~sb3_continuing.population.population`.
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    return getattr(importlib.import_module("sb3_continuing.population.population"), name)
