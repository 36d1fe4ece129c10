"""Save and restore a task's full state, so that a resumed run continues *exactly* (issue 7).

A continuing run never ends, so a checkpoint must hold the simulator as it is, not a fresh
reset: resuming must not be an embodiment reset in disguise. :func:`get_env_state` returns plain,
picklable data (dicts, lists, floats, ints, bools, ``None`` and numpy arrays); after
:func:`set_env_state` on a freshly made copy of the same task, the next ``step(a)`` returns
bit-for-bit what the original's would have.

>>> import numpy as np
>>> from wrappers import make_env
>>> from wrappers.state import get_env_state, set_env_state
>>> a, b = make_env("ContinuingReacher-reset"), make_env("ContinuingReacher-reset")
>>> _ = a.reset(seed=0)
>>> for _ in range(10):
...     _ = a.step(np.array([0.3, -0.2]))
>>> _ = b.reset(seed=123)  # any reset; the state replaces it
>>> set_env_state(b, get_env_state(a))
>>> ra, rb = a.step(np.array([0.5, 0.5])), b.step(np.array([0.5, 0.5]))
>>> bool(np.array_equal(ra[0], rb[0])) and ra[1:4] == rb[1:4]
True

What is captured
----------------
Walking the wrapper chain from the outermost layer through each ``.env`` to the base env:

* **the MuJoCo simulator** of the base env (found as ``env.unwrapped.model`` / ``.data``, both
  ``mujoco`` bindings objects), in two parts:

  - ``integration``: ``time``, ``qpos``, ``qvel``, ``act``, ``qacc_warmstart`` (the constraint
    solver starts from it, so it matters for bitwise equality: without it CorridorAnt's
    contacts diverge within a few steps), ``ctrl``, ``qfrc_applied``, ``xfrc_applied``,
    ``mocap_pos``, ``mocap_quat``, ``eq_active``, ``userdata`` and ``plugin_state``:
    MuJoCo's whole integration state (``mjSTATE_INTEGRATION``), by name;
  - ``derived``: every other array of ``MjData`` whose size the model fixes (``xpos``,
    ``xipos``, ``cvel``, ``cfrc_ext``, ``qfrc_constraint``, ``sensordata``, …). They are not
    state, but they are *stale*: after ``mj_step`` they describe the state at the start of the
    last substep, and Gymnasium's tasks read them before stepping (Ant's and Humanoid's
    forward reward take the position "before" from ``xpos`` / ``xipos``). Recomputing them
    with ``mj_forward`` would change that reward, so they are restored as saved. Arrays whose
    size changes with the contacts (``efc_*``, ``iefc_*``, ``efm_*``, ``island_*``, and the
    island degrees of freedom's ``iacc*``, ``ifrc_*``) and the plugin pointers are left to
    ``mj_forward``, which the next step recomputes anyway.

  Restoring sets the integration state, runs ``mj_forward`` and ``mj_rnePostConstraint``,
  then writes the derived arrays back;
* **the base env's random generator** ``np_random`` (bit generator state), which draws the
  reset noise and new goals;
* **the action and observation spaces' generators** (``space.sample()``), when seeded;
* **Gymnasium's bookkeeping wrappers**: ``TimeLimit._elapsed_steps`` (the steps toward the next
  time-based reset), ``OrderEnforcing._has_reset``;
* **every layer's task state** through the protocol below.

A base env that is not MuJoCo-based may instead define ``get_sim_state() -> dict`` and
``set_sim_state(state: dict) -> None``; these take precedence over the MuJoCo capture. A base env
with neither a MuJoCo simulator nor these methods must hold all of its state in the task-state
protocol below (``get_task_state`` on its class), or :func:`get_env_state` raises ``TypeError``.

The task-state protocol (for every task module)
-----------------------------------------------
A task keeps fields of its own beyond the simulator: a goal, reward trackers, counters, a
pending-goal flag. Any layer of the chain, a wrapper or the base env class, that has such
fields defines two methods::

    def get_task_state(self) -> dict[str, Any]:
        # plain data only: numbers, bools, strings, None, numpy arrays, lists/dicts of these;
        # return copies (arrays .copy()), never views into live buffers
        return {"goal": self.goal.copy(), "reaches": self.reaches}

    def set_task_state(self, state: dict[str, Any]) -> None:
        self.goal = np.array(state["goal"], dtype=np.float64)
        self.reaches = int(state["reaches"])

Rules: the methods are looked up on the layer's **class** (a wrapper does not lend its inner
env's methods); ``set_task_state`` is called *after* the simulator and the generators have been
restored, so it may read the simulator but must not step or reset it, and must not draw random
numbers; a layer without extra fields defines nothing. Examples:
:class:`wrappers.tasks.reacher.ContinuingReacher`,
:class:`wrappers.tasks.sparse.SparseHalfCheetah`.

The restored env must be built the same way as the saved one (same task, same wrappers in the
same order): :func:`set_env_state` checks the chain's class names and refuses a mismatch.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

__all__ = ["STATE_VERSION", "get_env_state", "set_env_state", "wrapper_chain"]

#: Version of the dictionary layout written by :func:`get_env_state`.
STATE_VERSION = 1

#: MuJoCo's integration state (mjSTATE_INTEGRATION), field by field (also the DMC tasks' list).
MJ_INTEGRATION_FIELDS = (
    "qpos",
    "qvel",
    "act",
    "qacc_warmstart",
    "ctrl",
    "qfrc_applied",
    "xfrc_applied",
    "mocap_pos",
    "mocap_quat",
    "eq_active",
    "userdata",
    "plugin_state",
)
# MjData arrays that are sized by the current constraints (not by the model) or hold pointers.
# ``iacc*`` and ``ifrc_*`` are sized by the constraint islands' degrees of freedom (``nidof``):
# 0 at a step without an active constraint, Reacher's 2 when a joint limit is hit.
_MJ_VARIABLE_PREFIXES = (
    "efc_",
    "iefc_",
    "efm_",
    "island_",
    "map_efc2iefc",
    "map_iefc2efc",
    "iacc",
    "ifrc_",
)
_MJ_POINTERS = ("plugin", "plugin_data")


def _mj_derived_names(data: mujoco.MjData) -> list[str]:
    names = []
    for name in dir(data):
        if name.startswith("_") or name in MJ_INTEGRATION_FIELDS or name in _MJ_POINTERS:
            continue
        if name.startswith(_MJ_VARIABLE_PREFIXES):
            continue
        if isinstance(getattr(data, name, None), np.ndarray):
            names.append(name)
    return names


def wrapper_chain(env: Any) -> list[Any]:
    """The layers of ``env`` from the outermost to the base env (following ``.env``)."""
    layers = [env]
    seen = {id(env)}
    while True:
        inner = getattr(layers[-1], "env", None)
        if inner is None or id(inner) in seen:
            return layers
        layers.append(inner)
        seen.add(id(inner))


def _class_method(layer: Any, name: str) -> Any:
    """A method defined on the layer's class (not forwarded from an inner env), or ``None``."""
    if getattr(type(layer), name, None) is None:
        return None
    return getattr(layer, name)


def _mujoco_of(base: Any) -> tuple[mujoco.MjModel, mujoco.MjData] | None:
    model, data = getattr(base, "model", None), getattr(base, "data", None)
    if isinstance(model, mujoco.MjModel) and isinstance(data, mujoco.MjData):
        return model, data
    return None


def _get_sim(base: Any) -> dict[str, Any]:
    getter = _class_method(base, "get_sim_state")
    if getter is not None:
        return {"kind": "custom", "state": copy.deepcopy(getter())}
    found = _mujoco_of(base)
    if found is None:
        if _class_method(base, "get_task_state") is not None:
            return {"kind": "none"}  # a pure-Python task: its task state is all there is
        raise TypeError(
            f"cannot capture the simulator of {type(base).__name__}: it has no MuJoCo "
            "model/data attributes and defines neither get_sim_state() nor get_task_state()"
        )
    _, data = found
    return {
        "kind": "mujoco",
        "time": float(data.time),
        "integration": {n: np.array(getattr(data, n), copy=True) for n in MJ_INTEGRATION_FIELDS},
        "derived": {n: np.array(getattr(data, n), copy=True) for n in _mj_derived_names(data)},
    }


def _write_arrays(data: mujoco.MjData, arrays: dict[str, Any], *, required: bool) -> None:
    for name, saved in arrays.items():
        target = getattr(data, name, None)
        if target is None and not required:
            continue  # an array that this MuJoCo version does not have
        if target is None:
            raise ValueError(f"this MuJoCo's MjData has no {name!r}, which the state needs")
        value = np.asarray(saved)
        if target.shape != value.shape:
            raise ValueError(
                f"saved MuJoCo {name} has shape {value.shape}, this model's is "
                f"{target.shape}: the state is from a different model"
            )
        target[...] = value


def _set_sim(base: Any, sim: dict[str, Any]) -> None:
    if sim["kind"] == "none":
        return
    if sim["kind"] == "custom":
        setter = _class_method(base, "set_sim_state")
        if setter is None:
            raise TypeError(
                f"the state holds a custom simulator state but {type(base).__name__} "
                "defines no set_sim_state()"
            )
        setter(copy.deepcopy(sim["state"]))
        return
    found = _mujoco_of(base)
    if found is None:
        raise TypeError(f"{type(base).__name__} has no MuJoCo model/data to restore into")
    model, data = found
    _write_arrays(data, sim["integration"], required=True)
    data.time = float(sim["time"])
    # Contacts and constraint rows from the state (qacc_warmstart is only read here), then the
    # stale derived arrays exactly as the saved run had them.
    mujoco.mj_forward(model, data)
    mujoco.mj_rnePostConstraint(model, data)
    # (a state saved before the island arrays were known to vary may still hold them)
    derived = {n: v for n, v in sim["derived"].items() if not n.startswith(_MJ_VARIABLE_PREFIXES)}
    _write_arrays(data, derived, required=False)


def _rng_state(rng: np.random.Generator | None) -> dict[str, Any] | None:
    if rng is None:
        return None
    return dict(copy.deepcopy(rng.bit_generator.state))


def _set_rng(state: dict[str, Any]) -> np.random.Generator:
    name = state["bit_generator"]
    bit_generator_cls = getattr(np.random, name, None)
    if bit_generator_cls is None:
        raise ValueError(f"unknown numpy bit generator {name!r} in the saved state")
    bit_generator = bit_generator_cls()
    bit_generator.state = copy.deepcopy(state)
    return np.random.Generator(bit_generator)


def _space_rng(space: gym.Space | None) -> dict[str, Any] | None:
    # Spaces create their generator lazily; an unseeded, unused one has nothing to save.
    if space is None or getattr(space, "_np_random", None) is None:
        return None
    return _rng_state(space.np_random)


def get_env_state(env: gym.Env) -> dict[str, Any]:
    """Everything needed to continue ``env`` exactly: simulator, generators, wrappers, task.

    :param env: a task from :func:`wrappers.make_env` (any wrapper chain over a MuJoCo-based
        env, or over an env defining ``get_sim_state``/``set_sim_state``).
    :return: a dictionary of plain, picklable data (see the module docstring).
    :raises TypeError: if the base env's simulator cannot be captured.
    """
    layers = wrapper_chain(env)
    base = layers[-1]
    layer_states: list[dict[str, Any]] = []
    for layer in layers:
        entry: dict[str, Any] = {"class": type(layer).__name__}
        if isinstance(layer, gym.wrappers.TimeLimit):
            entry["elapsed_steps"] = layer._elapsed_steps
        if isinstance(layer, gym.wrappers.OrderEnforcing):
            entry["has_reset"] = bool(layer._has_reset)
        getter = _class_method(layer, "get_task_state")
        if getter is not None:
            entry["task"] = copy.deepcopy(getter())
        layer_states.append(entry)
    return {
        "version": STATE_VERSION,
        "layers": layer_states,
        "sim": _get_sim(base),
        "np_random": _rng_state(getattr(base, "_np_random", None)),
        "np_random_seed": getattr(base, "_np_random_seed", None),
        "action_space_rng": _space_rng(getattr(env, "action_space", None)),
        "observation_space_rng": _space_rng(getattr(env, "observation_space", None)),
    }


def set_env_state(env: gym.Env, state: dict[str, Any]) -> None:
    """Put ``env`` into the state that :func:`get_env_state` returned.

    ``env`` must be built like the saved one (same task, same wrappers). It need not have been
    reset; after this call it counts as reset, and its next ``step`` continues the saved run.

    :param env: a freshly made (or any) env of the same task and wrapper chain.
    :param state: a dictionary from :func:`get_env_state`.
    :raises ValueError: if the state is of another version, chain of wrappers or model.
    :raises TypeError: if ``state`` is not a dictionary or the simulator cannot be restored.
    """
    if not isinstance(state, dict):
        raise TypeError(f"state must be a dict from get_env_state(), got {type(state).__name__}")
    if state.get("version") != STATE_VERSION:
        raise ValueError(
            f"env state version {state.get('version')!r} is not supported (expected "
            f"{STATE_VERSION})"
        )
    layers = wrapper_chain(env)
    saved = [entry["class"] for entry in state["layers"]]
    here = [type(layer).__name__ for layer in layers]
    if saved != here:
        raise ValueError(
            f"env wrapper chain {' > '.join(here)} differs from the saved "
            f"{' > '.join(saved)}; build the env the same way as the saved one"
        )
    base = layers[-1]
    _set_sim(base, state["sim"])
    if state["np_random"] is not None:
        # the private attribute: some envs (shimmy's) redefine the public setter
        base._np_random = _set_rng(state["np_random"])
        if hasattr(base, "_np_random_seed"):
            base._np_random_seed = state["np_random_seed"]
    for key, space in (
        ("action_space_rng", getattr(env, "action_space", None)),
        ("observation_space_rng", getattr(env, "observation_space", None)),
    ):
        if state.get(key) is not None and space is not None:
            space._np_random = _set_rng(state[key])
    for layer, entry in zip(layers, state["layers"], strict=True):
        if "elapsed_steps" in entry:
            layer._elapsed_steps = entry["elapsed_steps"]
        if "has_reset" in entry:
            layer._has_reset = entry["has_reset"]
        if "task" in entry:
            setter = _class_method(layer, "set_task_state")
            if setter is None:
                raise TypeError(
                    f"the state holds task fields for {entry['class']} but it defines no "
                    "set_task_state()"
                )
            setter(copy.deepcopy(entry["task"]))


class GoalTaskState:
    """The task-state protocol of a goal task that keeps ``goal`` (array), ``reaches`` (count)
    and ``_draw_goal_on_reset`` (whether the next reset draws a goal): ContinuingReacher and
    ContinuingFetchReach share it."""

    goal: np.ndarray
    reaches: int
    _draw_goal_on_reset: bool

    def get_task_state(self) -> dict[str, Any]:
        """The goal, the reach counter and the pending-goal flag."""
        return {
            "goal": self.goal.copy(),
            "reaches": self.reaches,
            "draw_goal_on_reset": self._draw_goal_on_reset,
        }

    def set_task_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_task_state` returned (the simulator state is set apart)."""
        self.goal = np.array(state["goal"], dtype=np.float64)
        self.reaches = int(state["reaches"])
        self._draw_goal_on_reset = bool(state["draw_goal_on_reset"])
