"""The module names of the package before it had rooms (issue #33), still importable.

``sb3_continuing.checkpoint`` is ``sb3_continuing.runs.checkpoint`` (the same module object),
and so on for every module in :data:`MOVED`: the pickles of checkpoints and ``model.zip`` files
written before name the old modules (``sb3_continuing.policies.ContinuingSACPolicy``,
``sb3_continuing.buffers.CompactReplayBuffer``), user code imports them, and
``python -m sb3_continuing.train`` (``tune``, ``sweep``, ``evaluate``, ``plot``, ``demo``) runs the
command of :mod:`sb3_continuing.cli`. ``sb3_continuing.population``,
``sb3_continuing.interventions`` and ``sb3_continuing.cli`` are packages now, which read the old
modules' names from ``population.population``, ``interventions.hooks`` and
``runs.command_line``.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Sequence
from types import CodeType, ModuleType
from typing import Any

#: old module (under ``sb3_continuing.``) -> its place now
MOVED: dict[str, str] = {
    "buffers": "common.buffers",
    "step_metrics": "common.step_metrics",
    "monitor": "common.monitor",
    "nan_guard": "common.nan_guard",
    "extractors": "common.extractors",
    "suggest": "common.suggest",
    "sac_losses": "common.sac_losses",
    "alpha_toggle": "interventions.alpha_toggle",
    "adaptive_target_entropy": "interventions.adaptive_target_entropy",
    "q_scaling": "interventions.q_scaling",
    "rnd": "interventions.rnd",
    "network_reset": "interventions.network_reset",
    "diagnostics": "interventions.critic_modes",
    "policy_objective": "interventions.policy_objective",
    "continuing_sac": "sac.continuing_sac",
    "policies": "sac.policies",
    "average_reward": "sac.average_reward",
    "n_step": "sac.n_step",
    "her": "sac.her",
    "callbacks": "sac.callbacks",
    "fast_update": "sac.fast_update",
    "stacked_update": "population.stacked_update",
    "config": "runs.config",
    "checkpoint": "runs.checkpoint",
    "resume": "runs.resume",
    "evaluation": "runs.evaluation",
    "video": "runs.video",
    "trials": "experiments.trials",
    "population_sweep": "experiments.population_sweep",
    # the commands (their modules read the rest of the old module's names from the library)
    "train": "cli.train",
    "tune": "cli.tune",
    "sweep": "cli.sweep",
    "plot": "cli.plot",
    "evaluate": "cli.evaluate",
    "demo": "cli.demo",
}
PACKAGE = "sb3_continuing"


class MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``sb3_continuing.OLD`` and gives the module at its new place (imported once)."""

    def __init__(self) -> None:
        self._specs: dict[str, importlib.machinery.ModuleSpec | None] = {}

    @staticmethod
    def target(fullname: str) -> str | None:
        package, _, name = fullname.partition(".")
        if package != PACKAGE or name not in MOVED:
            return None
        return f"{PACKAGE}.{MOVED[name]}"

    def find_spec(
        self, fullname: str, path: Sequence[str] | None = None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        new = self.target(fullname)
        if new is None:
            return None
        real = importlib.util.find_spec(new)
        origin = real.origin if real is not None else None
        return importlib.machinery.ModuleSpec(fullname, self, origin=origin)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        new = self.target(spec.name)
        assert new is not None
        module = importlib.import_module(new)
        self._specs[spec.name] = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        # the import system set the old name's spec on the module: give it back its own
        spec = self._specs.pop(getattr(module.__spec__, "name", ""), None)
        if spec is not None:
            module.__spec__ = spec

    def get_code(self, fullname: str) -> CodeType | None:
        """The new module's code (``python -m sb3_continuing.train`` runs it as ``__main__``)."""
        new = self.target(fullname)
        assert new is not None
        real = importlib.util.find_spec(new)
        loader: Any = real.loader if real is not None else None
        return loader.get_code(new) if loader is not None else None


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(finder, MovedModules) for finder in sys.meta_path):
        sys.meta_path.insert(0, MovedModules())


install()
