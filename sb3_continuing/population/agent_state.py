"""One agent's part of the stack: its Adam moments and step counts copied out of the stacked
optimizers and back, its slices of stacked tensors in its modules' layouts, its generators as
text for a checkpoint's manifest, and :func:`renumber_states` (the checkpoint states of some
agents as a population of their own)."""

from __future__ import annotations

import base64
from collections.abc import Sequence
from typing import Any

import torch as th

from sb3_continuing.population.stacked_update import StackedAdam

__all__ = ["renumber_states"]


def _copy_adam_state(
    source: Any, params: list[th.Tensor], target: th.optim.Optimizer, i: int
) -> None:
    """Write agent ``i``'s slice of a stacked optimizer's moments into an agent's Adam."""
    target_params = [p for group in target.param_groups for p in group["params"]]
    for stacked, p in zip(params, target_params, strict=True):
        if isinstance(source, StackedAdam):
            j = next(n for n, q in enumerate(source.params) if q is stacked)
            step = float(source.steps[i])
            moments = source.exp_avg[j], source.exp_avg_sq[j]
        else:
            state = source.state.get(stacked)
            if not state:
                continue
            step = float(state["step"])
            moments = state["exp_avg"], state["exp_avg_sq"]
        if step == 0:
            continue
        exp_avg, exp_avg_sq = (_agent_slice(m, i, p.shape) for m in moments)
        target.state[p] = {
            "step": th.tensor(step, dtype=th.float32),
            "exp_avg": exp_avg,
            "exp_avg_sq": exp_avg_sq,
        }


def _load_adam_state(
    target: Any, params: list[th.Tensor], source: th.optim.Optimizer, i: int
) -> None:
    """Write an agent's Adam moments and step count into slice ``i`` of a stacked optimizer
    (the reverse of :func:`_copy_adam_state`)."""
    source_params = [p for group in source.param_groups for p in group["params"]]
    for stacked, p in zip(params, source_params, strict=True):
        state = source.state.get(p)
        if not state:
            continue  # no step taken yet
        step = float(state["step"])
        moments = state["exp_avg"], state["exp_avg_sq"]
        if isinstance(target, StackedAdam):
            j = next(n for n, q in enumerate(target.params) if q is stacked)
            target.steps[i] = step
            stacked_moments = target.exp_avg[j], target.exp_avg_sq[j]
        else:
            stacked_state = target.state[stacked]
            if not stacked_state:
                stacked_state.update(
                    step=th.tensor(step, dtype=th.float32, device=stacked.device),
                    exp_avg=th.zeros_like(stacked),
                    exp_avg_sq=th.zeros_like(stacked),
                )
            elif float(stacked_state["step"]) != step:
                others = float(stacked_state["step"])
                raise ValueError(f"agent {i}'s Adam took {step:g} steps, the others {others:g}")
            stacked_moments = stacked_state["exp_avg"], stacked_state["exp_avg_sq"]
        with th.no_grad():
            for into, value in zip(stacked_moments, moments, strict=True):
                into[i].copy_(_stacked_layout(value, into.shape[1:]))


def _stacked_layout(value: th.Tensor, shape: th.Size) -> th.Tensor:
    """A module's tensor in its stacked slice's layout (the reverse of :func:`_agent_slice`)."""
    value = value.detach()
    if value.dim() == 2:  # a Linear's weight [out, in] -> [in, out]
        return value.T
    return value.reshape(shape)


def _encode_state(state: th.Tensor) -> str:
    """A generator's state (a uint8 tensor) as text for a JSON manifest."""
    return base64.b64encode(state.cpu().numpy().tobytes()).decode("ascii")


def _decode_state(text: str) -> th.Tensor:
    return th.frombuffer(bytearray(base64.b64decode(text)), dtype=th.uint8).clone()


def _agent_slice(stacked: th.Tensor, i: int, shape: th.Size) -> th.Tensor:
    """Agent ``i``'s part of a stacked tensor in its module's layout."""
    part = stacked[i].detach()
    if part.dim() == 2 and part.shape[0] == 1:  # a bias, a LayerNorm's scale or shift [1, n]
        part = part[0]
    elif part.dim() == 2:  # a Linear's weight [in, out]
        part = part.T
    return part.reshape(shape).clone()


def renumber_states(states: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The :meth:`~ContinuingSACPopulation.checkpoint_state` of some agents of one population,
    renumbered as a population of their own, in the given order: what
    :meth:`~ContinuingSACPopulation.from_agents` needs to rebuild part of a population (as
    :meth:`~ContinuingSACPopulation.drop_agents` leaves it: the same agents, the smaller stack).

    :param states: the agents' states, each agent once.
    :raises ValueError: if they are not agents of one population at one step.
    """
    if not states:
        raise ValueError("no checkpoint states to renumber")
    first = states[0]
    indices = [int(state["index"]) for state in states]
    for state in states:
        same = {key: state[key] for key in ("seeds", "per_agent", "n_updates", "buffer_pos")}
        if same != {key: first[key] for key in same}:
            raise ValueError(f"agent {state['index']}'s checkpoint is of another population")
    if len(set(indices)) != len(indices) or not all(0 <= i < len(first["seeds"]) for i in indices):
        raise ValueError(f"agents {indices} are not distinct agents of the population")
    seeds = [first["seeds"][i] for i in indices]
    return [{**state, "index": new, "seeds": seeds} for new, state in enumerate(states)]
