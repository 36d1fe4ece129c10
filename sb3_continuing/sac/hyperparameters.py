"""A run's settings as data: ``hyperparameters.json`` in the run folder and TensorBoard's HPARAMS.

:func:`hyperparameters` gives every constructor setting of a
:class:`~sb3_continuing.sac.continuing_sac.ContinuingSAC` as JSON-friendly values
(:func:`_jsonable`: enums by value, schedules by name and end values);
:func:`record_hyperparameters` writes them (``ContinuingSAC`` does at the start of ``learn`` and
whenever an intervention is switched on during it).
"""

from __future__ import annotations

import inspect
import json
import os
from enum import Enum
from typing import Any

import numpy as np
from stable_baselines3.common.logger import HParam

__all__ = ["hyperparameters", "record_hyperparameters"]


def hyperparameters(model: Any) -> dict[str, Any]:
    """Every constructor setting of ``model`` as JSON-friendly values."""
    skip = {"policy", "env", "_init_setup_model", "tensorboard_log", "verbose", "device"}
    params: dict[str, Any] = {"algorithm": type(model).__name__}
    for name in inspect.signature(type(model).__init__).parameters:
        if name in skip or name == "self" or not hasattr(model, name):
            continue
        params[name] = _jsonable(getattr(model, name))
    params["policy_class"] = model.policy_class.__name__
    params["env"] = _env_id(model.env)
    params["seed"] = model.seed
    return params


def record_hyperparameters(model: Any, folder: str) -> None:
    """Write ``hyperparameters.json`` into the run folder and queue TensorBoard's HPARAMS;
    again whenever an intervention is switched on during ``learn`` (e.g. by a callback at
    training start), so that the record shows it."""
    params = model.hyperparameters()
    with open(os.path.join(folder, "hyperparameters.json"), "w") as f:
        json.dump(params, f, indent=2, sort_keys=True)
    hparams = {
        k: v if isinstance(v, (int, float, str, bool)) else json.dumps(v)
        for k, v in params.items()
        if v is not None
    }
    model.logger.record(
        "hparams",
        HParam(hparams, {"continuing/avg_reward": 0.0}),
        exclude=("stdout", "log", "json", "csv"),
    )


def _jsonable(value: Any) -> Any:
    """Data for ``hyperparameters.json``: enums by value, named tuples (``TrainFreq``) as
    mappings, schedules as their name and end values, never a Python repr such as
    ``<TrainFrequencyUnit.STEP: 'step'>``."""
    if isinstance(value, Enum):
        return _jsonable(value.value)
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, tuple) and hasattr(value, "_asdict"):
        return {str(k): _jsonable(v) for k, v in value._asdict().items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, type):
        return value.__name__
    if callable(value):  # a schedule of the remaining progress (1 at the start, 0 at the end)
        name = getattr(value, "__qualname__", type(value).__name__).split(".<locals>")[0]
        try:
            return {"schedule": name, "start": float(value(1.0)), "end": float(value(0.0))}
        except Exception:  # not a schedule
            return name
    return repr(value)


def _env_id(env: Any) -> str | None:
    try:
        spec = env.get_attr("spec", indices=0)[0]
        return spec.id if spec is not None else None
    except Exception:  # a custom VecEnv without specs
        return None
