"""Periodic network resets (paper appendix, "Periodic resetting of actor and critic networks").

Every ``interval`` steps (paper: 5000, 10000, 20000) the actor and the critics are
re-initialized, their optimizers start afresh (Adam's moments cleared) and the target critics
are copied from the new critics. The temperature α is kept, except in two variants:

============================ =================================================================
variant                      at every reset
============================ =================================================================
``"keep_alpha"`` (network    α kept, auto-tuned as usual
reset)
``"alpha"`` (network         α ~ U[0.01, 1], and α is never auto-tuned (it keeps its initial
reset-α)                     value until the first reset)
``"target_entropy"``         H̄ ~ U[−|A|, 0.675·|A|], α auto-tuned towards it
(network reset-H)
============================ =================================================================

``network_reset_scope`` says what else a reset renews. ``"networks"`` (the paper's text): the
above only. ``"agent"`` (the authors' code, ``robot/sim/sac_continuous_action_original.py``,
``initialize_agent`` at lines 255–301, called at line 552): their reset builds a new agent, and
R̄ lives on the actor object, so R̄ goes back to 0; for ``"keep_alpha"`` and
``"target_entropy"`` also ``log α = 0`` (α = 1) with a fresh temperature optimizer; and the
variants' α or H̄ are drawn at step 0 as well (the agent is built with its draw before the
first step).

Re-initialization is in place (``reset_parameters()`` of every layer, the same initializer
that built it; then, for a policy built with ``ortho_init=True``, orthogonal weights and zero
biases again), so every reference to the networks and optimizers stays valid.
:class:`NetworkReset` is plain Python state (the next reset step and its own random generator),
saved with the model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from torch import nn

from sb3_continuing.common.networks import initialize_weights_

NETWORK_RESET_VARIANTS: tuple[str, ...] = ("keep_alpha", "alpha", "target_entropy")
NETWORK_RESET_SCOPES: tuple[str, ...] = ("networks", "agent")
ALPHA_RANGE: tuple[float, float] = (0.01, 1.0)
TARGET_ENTROPY_RANGE: tuple[float, float] = (-1.0, 0.675)  # × |A|


def check_network_reset_args(interval: Any, variant: Any) -> None:
    """Raise ``ValueError`` unless ``interval`` is a positive int and ``variant`` is known."""
    if not isinstance(interval, (int, np.integer)) or isinstance(interval, bool) or interval <= 0:
        raise ValueError(f"network_reset_interval must be a positive int, got {interval!r}")
    if variant not in NETWORK_RESET_VARIANTS:
        raise ValueError(
            f"network_reset_variant must be one of {', '.join(NETWORK_RESET_VARIANTS)}, "
            f"got {variant!r}"
        )


def resettable_layers(module: nn.Module, name: str = "module") -> list[nn.Module]:
    """The layers of ``module`` that hold parameters, each with its ``reset_parameters``.

    :param name: what to call ``module`` in the error (``"actor"``, ``"critic"``).
    :raises TypeError: naming the first layer with parameters but no ``reset_parameters``.
    """
    layers = []
    for path, sub in module.named_modules():
        if not list(sub.parameters(recurse=False)):
            continue
        if not callable(getattr(sub, "reset_parameters", None)):
            where = f"{name}.{path}" if path else name
            raise TypeError(
                f"cannot re-initialize {where} ({type(sub).__name__}): it has parameters but "
                "no reset_parameters(); give it one, or run without network resets"
            )
        layers.append(sub)
    return layers


def reinitialize_(module: nn.Module, name: str = "module") -> int:
    """Re-draw every parameter of ``module`` with its layers' own initializers, in place;
    nothing changes when a layer cannot be re-initialized.

    :return: the number of layers re-initialized.
    :raises TypeError: if a layer with parameters has no ``reset_parameters``.
    """
    layers = resettable_layers(module, name)
    for layer in layers:
        layer.reset_parameters()  # type: ignore[operator]
    return len(layers)


def clear_optimizer_(optimizer: th.optim.Optimizer) -> None:
    """Forget the optimizer's per-parameter state (Adam's moments and step counts)."""
    optimizer.state.clear()


class NetworkReset:
    """Schedule and random draws of periodic network resets (plain Python state, picklable).

    >>> schedule = NetworkReset(interval=100, seed=0)
    >>> schedule.due(99), schedule.due(100)
    (False, True)

    :param interval: steps between two resets.
    :param variant: one of :data:`NETWORK_RESET_VARIANTS`.
    :param seed: seed of the generator that draws α or H̄.
    :param start_step: the step count from which the first interval runs.
    """

    def __init__(
        self,
        interval: int,
        variant: str = "keep_alpha",
        seed: int | None = None,
        start_step: int = 0,
    ) -> None:
        check_network_reset_args(interval, variant)
        self.interval = int(interval)
        self.variant = variant
        self.next_reset_step = int(start_step) + self.interval
        self.resets_done = 0
        self.rng = np.random.default_rng(seed)
        self.drawn_at_start = False  # scope "agent": the variant's draw of step 0 is done

    def due(self, num_timesteps: int) -> bool:
        """Whether a reset is due at step ``num_timesteps``."""
        return num_timesteps >= self.next_reset_step

    def advance(self, num_timesteps: int) -> None:
        """Schedule the next reset after one done at ``num_timesteps``."""
        self.resets_done += 1
        while self.next_reset_step <= num_timesteps:
            self.next_reset_step += self.interval

    def draw_alpha(self) -> float:
        """α ~ U[0.01, 1] (network reset-α)."""
        return float(self.rng.uniform(*ALPHA_RANGE))

    def draw_target_entropy(self, action_dim: int) -> float:
        """H̄ ~ U[−|A|, 0.675·|A|] (network reset-H)."""
        low, high = TARGET_ENTROPY_RANGE
        return float(self.rng.uniform(low * action_dim, high * action_dim))

    def configure(self, interval: int, variant: str, num_timesteps: int) -> None:
        """Change the settings, keep the counters; a new interval counts from ``num_timesteps``."""
        check_network_reset_args(interval, variant)
        if int(interval) != self.interval:
            self.next_reset_step = int(num_timesteps) + int(interval)
        self.interval, self.variant = int(interval), variant


def reset_networks(model: Any, schedule: NetworkReset, scope: str = "networks") -> dict[str, float]:
    """Re-initialize ``model``'s actor and critics (SB3 ``SAC`` attributes) as ``schedule`` says.

    Actor and critics get new parameters and cleared optimizers, the target critics a copy of
    the new critics; with ``scope="agent"`` R̄ is set to 0 and, unless α is drawn, α to 1 with
    a cleared temperature optimizer; then α or H̄ is re-drawn for the ``"alpha"`` /
    ``"target_entropy"`` variants.

    :param model: a :class:`~stable_baselines3.SAC` (or subclass) instance (``r_bar`` is set
        with ``scope="agent"``).
    :param schedule: the reset schedule (its generator draws α or H̄).
    :param scope: one of :data:`NETWORK_RESET_SCOPES`.
    :return: what was drawn (``{"alpha": ...}``, ``{"target_entropy": ...}`` or ``{}``).
    """
    if scope not in NETWORK_RESET_SCOPES:
        raise ValueError(
            f"network_reset_scope must be one of {', '.join(NETWORK_RESET_SCOPES)}, got {scope!r}"
        )
    resettable_layers(model.critic, "critic")  # both checked before either changes
    reinitialize_(model.actor, "actor")
    reinitialize_(model.critic, "critic")
    initialize_weights_(model.policy)  # ortho_init: the authors' initializer again
    model.critic_target.load_state_dict(model.critic.state_dict())
    clear_optimizer_(model.actor.optimizer)
    clear_optimizer_(model.critic.optimizer)
    if scope == "agent":
        model.r_bar = 0.0  # the authors' R̄ is an attribute of the re-created actor
        if schedule.variant != "alpha" and model.log_ent_coef is not None:
            set_alpha_(model, 1.0)  # log α = 0
            clear_optimizer_(model.ent_coef_optimizer)
    return draw_variant_(model, schedule)


def draw_variant_(model: Any, schedule: NetworkReset) -> dict[str, float]:
    """Draw α (``"alpha"``) or H̄ (``"target_entropy"``) into ``model``; nothing for
    ``"keep_alpha"``.

    :return: what was drawn (``{"alpha": ...}``, ``{"target_entropy": ...}`` or ``{}``).
    """
    drawn: dict[str, float] = {}
    if schedule.variant == "alpha":
        alpha = schedule.draw_alpha()
        set_alpha_(model, alpha)
        drawn["alpha"] = alpha
    elif schedule.variant == "target_entropy":
        action_dim = int(np.prod(model.action_space.shape))
        model.target_entropy = schedule.draw_target_entropy(action_dim)
        drawn["target_entropy"] = model.target_entropy
    return drawn


def set_alpha_(model: Any, alpha: float) -> None:
    """Set a SAC model's temperature α in place (``log_ent_coef`` or ``ent_coef_tensor``)."""
    if model.log_ent_coef is not None:
        with th.no_grad():
            model.log_ent_coef.fill_(float(np.log(alpha)))
    else:
        model.ent_coef_tensor = th.tensor(float(alpha), device=model.device)
