"""The paper's interventions and diagnostics: the α̃-toggle, the adaptive target entropy, the
Q-scaled objective, RND, network resets, the critic modes of section 4, the normalized policy
objective, and :mod:`~sb3_continuing.interventions.hooks` (how ``ContinuingSAC.train`` calls
them).

Before the package had rooms this was one module; its names (``InterventionsMixin``,
``PAPER_SETTINGS``, ``paper_setting``...) are still read from here, from
:mod:`~sb3_continuing.interventions.hooks`.
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    return getattr(importlib.import_module("sb3_continuing.interventions.hooks"), name)
