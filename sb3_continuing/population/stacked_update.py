"""K agents' SAC networks stacked, and one update of all of them in the same operations.

:class:`~sb3_continuing.population.population.ContinuingSACPopulation` keeps the networks of its K
agents as stacked tensors: a linear layer of every agent is one weight ``[K, in, out]`` and one bias
``[K, 1, out]`` (contiguous; the products are batched products, :func:`stacked_linear`),
per-agent values are ``(K, 1, 1)`` tensors. :class:`StackedSAC` runs ContinuingSAC's fast update
(:meth:`~sb3_continuing.ContinuingSAC.train` with ``fast_update=True``) on all K agents at
once, in the same order, with the same rules: the functions of
:mod:`sb3_continuing.common.sac_losses`
and :func:`~sb3_continuing.interventions.policy_objective.policy_loss`, which reduce over the batch
only. Each loss is one value per agent; their sum is back-propagated once, which gives every agent
exactly its own gradient (no parameter is shared). The pieces of the fast path carry over:

- Adam is elementwise, so one fused Adam over the stacked tensors is K agents' Adams (their
  step counts are equal: every agent updates on every step). Per-agent learning rates take
  :class:`StackedAdam` (a ``(K, 1, 1)`` step size), as does the temperature, whose updates
  pause per agent (the α̃-toggle).
- The actor loss's ``min_j Q_j(s, π(s))`` goes through the critics' weights detached: the
  gradient reaches the actions only (none into the critics' weights).
- The Polyak update is :func:`~sb3_continuing.sac.fast_update.polyak_update_foreach` on the stacked
  tensors.

The random draws (batch indices, the reparameterisation noise) come in from the caller, drawn
from per-agent generators, so an agent's update does not depend on its neighbours'.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import torch as th
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN
from torch import nn

from sb3_continuing.common.networks import PNorm, SquashedLogStd
from sb3_continuing.common.sac_losses import (
    critic_loss,
    differential_td_target,
    entropy_coef_loss,
    soft_state_value,
    squashed_gaussian,
)
from sb3_continuing.common.step_order import (
    ACTOR_LOSS,
    CRITIC_LOSS,
    ENT_COEF_LOSS,
    ETA_Q,
    NEG_LOG_PI,
    Q_STD,
    gradient_step,
    policy_temperature,
    temperature_loss_weight,
)
from sb3_continuing.interventions.policy_objective import policy_loss
from sb3_continuing.sac.fast_update import polyak_update_foreach


class StackedNet:
    """The same layer sequence of K agents with stacked parameters: a ``Linear`` is a weight
    ``[K, in, out]`` and a bias ``[K, 1, out]`` (:func:`stacked_linear`), a ``LayerNorm``'s scale
    and shift are ``[K, 1, n]``; ``ReLU``, :class:`~sb3_continuing.common.networks.PNorm` and
    :class:`~sb3_continuing.common.networks.SquashedLogStd` have no parameters.

    >>> net = StackedNet.from_modules([[nn.Linear(3, 4), nn.ReLU(), nn.Linear(4, 1)]] * 2)
    >>> net.parameters()[0].shape, net(th.zeros(2, 5, 3)).shape
    (torch.Size([2, 3, 4]), torch.Size([2, 5, 1]))

    :param layers: ``(kind, tensors, options)`` per layer, ``kind`` one of :data:`KINDS`.
    """

    #: The module types a stacked network can hold.
    KINDS: tuple[str, ...] = ("linear", "relu", "layer_norm", "pnorm", "squash")

    def __init__(self, layers: list[tuple[str, list[th.Tensor], dict[str, float]]]) -> None:
        self.layers = layers

    @staticmethod
    def supports(modules: Sequence[nn.Module]) -> bool:
        """Whether every module is one :meth:`from_modules` can stack."""
        return all(_kind(m) is not None for m in modules)

    @classmethod
    def from_modules(cls, per_agent: Sequence[Sequence[nn.Module]]) -> StackedNet:
        """Stack the same layers of K agents (``per_agent[k]`` is agent k's module list)."""
        layers = []
        for i, first in enumerate(per_agent[0]):
            module: Any = first
            kind = _kind(module)
            if kind is None:
                raise ValueError(f"a stacked network cannot hold {type(module).__name__}")
            modules: list[Any] = [agent[i] for agent in per_agent]
            tensors: list[th.Tensor] = []
            options: dict[str, float] = {}
            if kind == "linear":
                tensors = [
                    th.stack([m.weight.detach().T for m in modules]).contiguous(),
                    th.stack([m.bias.detach() for m in modules]).unsqueeze(1).contiguous(),
                ]
            elif kind == "layer_norm":
                options["eps"] = float(module.eps)
                if module.weight is not None:
                    tensors = [
                        th.stack([m.weight.detach() for m in modules]).unsqueeze(1).contiguous(),
                        th.stack([m.bias.detach() for m in modules]).unsqueeze(1).contiguous(),
                    ]
            elif kind == "pnorm":
                options["eps"] = float(module.eps)
            elif kind == "squash":
                options.update(low=float(module.low), high=float(module.high))
            layers.append((kind, [t.requires_grad_(True) for t in tensors], options))
        return cls(layers)

    def parameters(self) -> list[th.Tensor]:
        """Every stacked tensor, in the order of the modules' ``parameters()``."""
        return [t for _, tensors, _ in self.layers for t in tensors]

    def clone(self) -> StackedNet:
        """An independent copy (the target networks), not requiring gradients."""
        return StackedNet(
            [(kind, [t.detach().clone() for t in ts], dict(o)) for kind, ts, o in self.layers]
        )

    def __call__(self, x: th.Tensor, detached: bool = False) -> th.Tensor:
        """``x`` of shape ``[K, batch, in]`` through every agent's own layers.

        :param detached: use the parameters without their gradient path (the actor loss's
            critic: the gradient reaches ``x`` only).
        """
        after_product = False
        for kind, tensors, options in self.layers:
            if detached:
                tensors = [t.detach() for t in tensors]
            if kind == "linear":
                x = stacked_linear(x, tensors[0], tensors[1])
            elif kind == "relu":
                # in place right after a product: its backward does not need its output
                x = x.relu_() if after_product else th.relu(x)
            elif kind == "layer_norm":
                x = nn.functional.layer_norm(x, x.shape[-1:], eps=options["eps"])
                if tensors:
                    x = th.addcmul(tensors[1], x, tensors[0])  # LayerNorm's affine part
            elif kind == "pnorm":
                x = x / x.norm(dim=-1, keepdim=True).clamp_min(options["eps"])
            else:  # squash: low + ½·(high − low)·(tanh(x) + 1)
                low, high = options["low"], options["high"]
                x = low + 0.5 * (high - low) * (th.tanh(x) + 1.0)
            after_product = kind == "linear"
        return x

    def load_from_modules(self, k: int, modules: Sequence[nn.Module]) -> None:
        """Write ordinary modules' parameters (the same layer list) into agent ``k``'s slice."""
        with th.no_grad():
            layer: Any
            for (kind, tensors, _), layer in zip(self.layers, modules, strict=True):
                if kind == "linear":
                    tensors[0][k].copy_(layer.weight.T)
                    tensors[1][k, 0].copy_(layer.bias)
                elif kind == "layer_norm" and tensors:
                    tensors[0][k, 0].copy_(layer.weight)
                    tensors[1][k, 0].copy_(layer.bias)

    def copy_to_modules(self, k: int, modules: Sequence[nn.Module]) -> None:
        """Write agent ``k``'s parameters into ordinary modules (the same layer list)."""
        with th.no_grad():
            layer: Any
            for (kind, tensors, _), layer in zip(self.layers, modules, strict=True):
                if kind == "linear":
                    layer.weight.copy_(tensors[0][k].T)
                    layer.bias.copy_(tensors[1][k, 0])
                elif kind == "layer_norm" and tensors:
                    layer.weight.copy_(tensors[0][k, 0])
                    layer.bias.copy_(tensors[1][k, 0])


#: Columns up to which a product's result counts as narrow (computed transposed).
NARROW = 16


def _product(a: th.Tensor, b: th.Tensor) -> th.Tensor:
    """``a @ b`` of stacked matrices (``[K, m, n] @ [K, n, p]``). A narrow result (``p`` at most
    :data:`NARROW` and below ``m``) is computed as ``(bᵀ·aᵀ)ᵀ``, a product over ``n = 1`` as a
    broadcast product: MKL's batched products of those shapes are the slower orientation."""
    if a.shape[-1] == 1:
        return a * b
    if b.shape[-1] <= NARROW and b.shape[-1] < a.shape[-2]:
        return th.bmm(b.mT, a.mT).mT
    return th.bmm(a, b)


class _StackedLinear(th.autograd.Function):
    """``x @ weight + bias`` with each of its products, forward and backward, through
    :func:`_product` (a wide forward is one ``torch.baddbmm``)."""

    @staticmethod
    def forward(ctx: Any, x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
        ctx.save_for_backward(x, weight)
        if weight.shape[-1] <= NARROW and weight.shape[-1] < x.shape[-2]:
            return _product(x, weight) + bias  # a new tensor, not a view: ReLU may go in place
        return th.baddbmm(bias, x, weight)

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor | None, ...]:
        x, weight = ctx.saved_tensors
        needs = ctx.needs_input_grad
        return (
            _product(grad, weight.mT) if needs[0] else None,
            _product(x.mT, grad) if needs[1] else None,
            grad.sum(dim=1, keepdim=True) if needs[2] else None,
        )


def stacked_linear(x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
    """``x @ weight + bias`` of every agent (``[K, batch, in]`` → ``[K, batch, out]``), the
    products of its forward and backward oriented for speed: the heads' outputs and weight
    gradients and the action-gradient through the critics' first layers are narrow
    (``benchmarks/population_variants.py`` times it against one ``torch.baddbmm`` per layer).
    A population of one keeps ``torch.baddbmm``: a single product of those shapes is fast, and
    the autograd function's Python calls would cost more than they save.

    >>> x, w, b = th.ones(2, 5, 3), th.ones(2, 3, 1), th.zeros(2, 1, 1)
    >>> stacked_linear(x, w, b).shape, float(stacked_linear(x, w, b)[0, 0, 0])
    (torch.Size([2, 5, 1]), 3.0)
    """
    if x.shape[0] == 1:
        return th.baddbmm(bias, x, weight)
    out: th.Tensor = _StackedLinear.apply(x, weight, bias)
    return out


def _kind(module: nn.Module) -> str | None:
    kinds: dict[type, str] = {
        nn.Linear: "linear",
        nn.ReLU: "relu",
        nn.LayerNorm: "layer_norm",
        PNorm: "pnorm",
        SquashedLogStd: "squash",
    }
    kind = kinds.get(type(module))
    if kind == "linear" and module.bias is None:
        return None
    if kind == "layer_norm" and (module.weight is None) != (module.bias is None):
        return None
    return kind


def modules_of(module: nn.Module) -> list[nn.Module]:
    """The layer list of a ``Sequential`` (or a lone layer)."""
    return list(module) if isinstance(module, nn.Sequential) else [module]


class StackedAdam:
    """Adam on stacked tensors with a step size per agent (PyTorch's Adam arithmetic).

    Each agent's slice follows exactly ``torch.optim.Adam`` with its own step size and step
    count; ``step(mask)`` skips the agents where ``mask`` is ``False`` (their parameters,
    moments and step counts stay as they are: a paused temperature).

    :param params: tensors with a leading agent dimension ``K``.
    :param lr: the step sizes, shape ``(K,)``.
    """

    def __init__(
        self,
        params: list[th.Tensor],
        lr: th.Tensor,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        self.params = params
        self.lr = lr.to(th.float64)
        self.betas = betas
        self.eps = eps
        self.steps = th.zeros(lr.shape[0], dtype=th.float64, device=lr.device)
        self.exp_avg = [th.zeros_like(p) for p in params]
        self.exp_avg_sq = [th.zeros_like(p) for p in params]

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @th.no_grad()
    def reset_agent(self, k: int) -> None:
        """Forget agent ``k``'s moments and step count (a cleared optimizer)."""
        self.steps[k] = 0
        for m, v in zip(self.exp_avg, self.exp_avg_sq, strict=True):
            m[k].zero_()
            v[k].zero_()

    @th.no_grad()
    def step(self, mask: th.Tensor | None = None) -> None:
        beta1, beta2 = self.betas
        moving = None if mask is None else mask.to(th.float64)
        self.steps += 1 if moving is None else moving
        steps = self.steps.clamp(min=1)
        step_size = self.lr / (1 - beta1**steps)  # lr / (1 − β₁ᵗ)
        bias_correction2_sqrt = (1 - beta2**steps).sqrt()
        for p, m, v in zip(self.params, self.exp_avg, self.exp_avg_sq, strict=True):
            if p.grad is None:
                continue
            shape = (-1,) + (1,) * (p.dim() - 1)
            g = p.grad
            new_m = m.lerp(g, 1 - beta1)
            new_v = (v * beta2).addcmul_(g, g, value=1 - beta2)
            denom = (new_v.sqrt() / bias_correction2_sqrt.to(p.dtype).view(shape)).add_(self.eps)
            new_p = p - step_size.to(p.dtype).view(shape) * new_m / denom
            if mask is None:
                m.copy_(new_m)
                v.copy_(new_v)
                p.copy_(new_p)
            else:
                keep = mask.view(shape)
                m.copy_(th.where(keep, new_m, m))
                v.copy_(th.where(keep, new_v, v))
                p.copy_(th.where(keep, new_p, p))


def make_optimizer(
    params: list[th.Tensor], lr: th.Tensor, per_agent: bool
) -> th.optim.Optimizer | StackedAdam:
    """One fused ``torch.optim.Adam`` for a shared step size (each agent's slice then gets
    exactly its own Adam update), a :class:`StackedAdam` for per-agent step sizes.

    The choice follows the configuration, not the values: changing one agent's step size
    never changes the arithmetic of the others.
    """
    if not per_agent:
        fused = params[0].device.type in ("cpu", "cuda")
        return th.optim.Adam(params, lr=float(lr[0]), fused=fused)
    return StackedAdam(params, lr)


@dataclass
class UpdateSettings:
    """What an update of the population needs besides the networks (per-agent: ``(K, 1, 1)``).

    :param gamma: γ (shared).
    :param tau: the Polyak coefficient (shared).
    :param target_entropy: H̄ per agent.
    :param policy_action_penalty: λ per agent.
    :param alpha_tilde: α̃ per agent (used where the α̃-toggle is on).
    :param policy_objective: ``"sac"``, ``"no_entropy"`` or ``"entropy_only"`` (shared).
    :param action_dim: ``|A|``.
    :param epsilon: the squashed Gaussian's ``ε`` (SB3's ``action_dist.epsilon``).
    :param temperature_loss: ``"log_alpha"`` (SB3) or ``"alpha"`` (the authors' code).
    """

    gamma: float
    tau: float
    target_entropy: th.Tensor
    policy_action_penalty: th.Tensor
    alpha_tilde: th.Tensor
    policy_objective: str
    action_dim: int
    epsilon: float = 1e-6
    temperature_loss: str = "log_alpha"


class StackedSAC:
    """The networks, optimizers and temperatures of K SAC agents, and their joint update.

    :param latent: the actors' hidden layers (SB3's ``latent_pi``).
    :param mu: the actors' mean layers.
    :param log_std: the actors' log-std layers (a ``Linear``, or with the authors' tanh
        squashing a ``Linear`` and a ``SquashedLogStd``).
    :param critics: the twin Q-networks.
    :param critic_targets: their targets.
    :param log_ent_coef: log α per agent, ``(K, 1, 1)``.
    :param actor_lr: step sizes ``(K,)``.
    :param critic_lr: step sizes ``(K,)``.
    :param ent_coef_lr: step sizes ``(K,)``; ``None``: a fixed temperature.
    :param per_agent_rates: whether the actor's and the critics' step sizes are per agent
        (:class:`StackedAdam`) or shared (fused Adam).
    """

    def __init__(
        self,
        latent: StackedNet,
        mu: StackedNet,
        log_std: StackedNet,
        critics: Sequence[StackedNet],
        critic_targets: Sequence[StackedNet],
        log_ent_coef: th.Tensor,
        actor_lr: th.Tensor,
        critic_lr: th.Tensor,
        ent_coef_lr: th.Tensor | None,
        per_agent_rates: tuple[bool, bool] = (False, False),
    ) -> None:
        self.latent, self.mu, self.log_std = latent, mu, log_std
        self.critics = list(critics)
        self.critic_targets = list(critic_targets)
        self.log_ent_coef = log_ent_coef.requires_grad_(ent_coef_lr is not None)
        self.actor_params = latent.parameters() + mu.parameters() + log_std.parameters()
        self.critic_params = [p for q in self.critics for p in q.parameters()]
        self.target_params = [p for q in self.critic_targets for p in q.parameters()]
        self.actor_optimizer = make_optimizer(self.actor_params, actor_lr, per_agent_rates[0])
        self.critic_optimizer = make_optimizer(self.critic_params, critic_lr, per_agent_rates[1])
        self.ent_coef_optimizer = (
            None if ent_coef_lr is None else StackedAdam([self.log_ent_coef], ent_coef_lr)
        )

    @property
    def n_agents(self) -> int:
        return int(self.log_ent_coef.shape[0])

    def action_log_prob(
        self, obs: th.Tensor, noise: th.Tensor, epsilon: float = 1e-6
    ) -> tuple[th.Tensor, th.Tensor]:
        """``a ~ π(·|s)`` and ``log π(a|s)`` (shape ``[K, batch]``) of every agent, for the
        standard normal draws ``noise`` (``[K, batch, |A|]``)."""
        h = self.latent(obs)
        log_std = th.clamp(self.log_std(h), LOG_STD_MIN, LOG_STD_MAX)  # SB3's clamp
        return squashed_gaussian(self.mu(h), log_std, noise, epsilon)

    def q_values(
        self, critics: Sequence[StackedNet], obs: th.Tensor, actions: th.Tensor, detached: bool
    ) -> list[th.Tensor]:
        x = th.cat([obs, actions], dim=-1)
        return [q(x, detached) for q in critics]

    def update(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        rewards: th.Tensor,
        next_obs: th.Tensor,
        noise: th.Tensor,
        r_bar: th.Tensor,
        settings: UpdateSettings,
        toggle_on: th.Tensor | None = None,
        q_scale: Callable[[th.Tensor], th.Tensor] | None = None,
        temperature_paused: th.Tensor | None = None,
        actor_updates: int = 1,
    ) -> dict[str, th.Tensor]:
        """One gradient step of every agent, in the order of ``ContinuingSAC.train``.

        :param obs: ``[K, batch, obs_dim]`` (and likewise ``actions``, ``next_obs``;
            ``rewards`` ``[K, batch, 1]``): each agent's own batch.
        :param noise: standard normal draws ``[n, K, batch, |A|]`` in the single agent's order
            (:func:`noise_draws` gives ``n``): for ``π(·|s)``, for ``π(·|s′)``, then one for each
            further actor update; with ``actor_updates=0`` the one for ``π(·|s′)`` only.
        :param r_bar: R̄ per agent, ``(K, 1, 1)``.
        :param settings: γ, τ and the per-agent values.
        :param toggle_on: ``(K,)`` bools: where the α̃-toggle is on (α̂ = α̃, temperature
            paused); ``None``: off everywhere.
        :param q_scale: the Q-scaled objective: a function that moves η_Q by the batch's
            ``min_j Q_j(s, π(s))`` (``[K, batch, 1]``) and returns the new η_Q ``(K,)``;
            ``None``: the plain objective.
        :param temperature_paused: ``(K,)`` bools: agents whose temperature takes no step
            (the α̃-toggle on, network reset-α); ``None``: ``toggle_on``.
        :param actor_updates: the temperature and actor steps after the critic's: 1, or with
            TD3's delayed policy update (``policy_delay=d``) ``d`` on every d-th step and 0 on
            the others (the authors' code).
        :return: per-agent statistics (``(K,)`` tensors, detached) under SB3's log keys (the
            actor's and the temperature's only on a step that updates them).
        """
        if noise.shape[0] != noise_draws(actor_updates):
            raise ValueError(
                f"{noise_draws(actor_updates)} noise draws for {actor_updates} actor updates, "
                f"got {noise.shape[0]}"
            )
        step = _StackedStep(
            self, obs, actions, rewards, next_obs, noise, r_bar, settings, actor_updates
        )
        step.toggle_on, step.q_scale = toggle_on, q_scale
        step.paused = toggle_on if temperature_paused is None else temperature_paused
        gradient_step(step, actor_updates)
        stats = step.stats
        # the mean over this step's actor updates, as ContinuingSAC.train logs them
        return {
            key: values[0] if len(values) == 1 else th.stack(values).mean(dim=0)
            for key, values in stats.items()
        }

    def _temperature_step(
        self,
        log_prob: th.Tensor,
        settings: UpdateSettings,
        paused: th.Tensor | None,
        stats: dict[str, list[th.Tensor]],
    ) -> th.Tensor:
        """α of every agent for this step (detached), after a step of J(α) =
        E[−log α·(log π + H̄)] (or the authors' E[−α·(log π + H̄)]) where it is learned and
        not paused."""
        ent_coef = th.exp(self.log_ent_coef.detach())
        if self.ent_coef_optimizer is not None:
            weight = temperature_loss_weight(self.log_ent_coef, settings.temperature_loss)
            ent_coef_loss = entropy_coef_loss(weight, log_prob, settings.target_entropy)
            stats[ENT_COEF_LOSS].append(ent_coef_loss.detach())
            # a step with every agent paused leaves all as they are: no test of the mask here,
            # which would wait for a GPU (no synchronisation inside the update)
            moving = None if paused is None else ~paused
            self.ent_coef_optimizer.zero_grad()
            ent_coef_loss.sum().backward()
            self.ent_coef_optimizer.step(moving)
        return ent_coef

    def _actor_step(
        self,
        obs: th.Tensor,
        actions_pi: th.Tensor,
        log_prob: th.Tensor,
        ent_coef: th.Tensor,
        settings: UpdateSettings,
        toggle_on: th.Tensor | None,
        q_scale: Callable[[th.Tensor], th.Tensor] | None,
        stats: dict[str, list[th.Tensor]],
    ) -> None:
        """One step of every actor; the gradient through min_j Q_j(s, π(s)) reaches the
        actions only."""
        q_pi = self.q_values(self.critics, obs, actions_pi, detached=True)
        min_q = q_pi[0]
        for q in q_pi[1:]:
            min_q = th.minimum(min_q, q)
        stats[Q_STD].append(min_q.detach().std(dim=(-2, -1)))
        stats[NEG_LOG_PI].append(-log_prob.detach().mean(dim=(-2, -1)))
        eta_q = None
        if q_scale is not None:
            eta_q = q_scale(min_q.detach())  # η_Q ← 0.99·η_Q + 0.01·max(P95 − P5, 1)
            stats[ETA_Q].append(eta_q)
        loss_pi = policy_loss(
            min_q,
            log_prob,
            actions_pi,
            policy_temperature(ent_coef, toggle_on, settings.alpha_tilde),
            objective=settings.policy_objective,
            eta_q=1.0 if eta_q is None else eta_q.to(min_q.dtype).view(-1, 1, 1),
            action_dim=settings.action_dim,
            q_scaled=eta_q is not None,
            target_entropy=settings.target_entropy,
            action_penalty=settings.policy_action_penalty,
        )
        stats[ACTOR_LOSS].append(loss_pi.detach())
        self.actor_optimizer.zero_grad()
        loss_pi.sum().backward()
        self.actor_optimizer.step()


class _StackedStep:
    """:class:`~sb3_continuing.common.step_order.GradientStep` of K agents on stacked weights:
    the noise draws in the single agent's order (``π(·|s)``, ``π(·|s′)``, then one for each
    further actor step), the statistics one ``(K,)`` tensor per step taken."""

    def __init__(
        self,
        sac: StackedSAC,
        obs: th.Tensor,
        actions: th.Tensor,
        rewards: th.Tensor,
        next_obs: th.Tensor,
        noise: th.Tensor,
        r_bar: th.Tensor,
        settings: UpdateSettings,
        actor_updates: int,
    ) -> None:
        self.sac, self.settings, self.actor_updates = sac, settings, actor_updates
        self.obs, self.actions, self.rewards, self.next_obs = obs, actions, rewards, next_obs
        self.noise, self.r_bar = noise, r_bar
        self.toggle_on: th.Tensor | None = None
        self.paused: th.Tensor | None = None
        self.q_scale: Callable[[th.Tensor], th.Tensor] | None = None
        self.stats: dict[str, list[th.Tensor]] = defaultdict(list)

    def sample_policy(self, repeat: int) -> tuple[th.Tensor, th.Tensor]:
        draw = self.noise[0 if repeat == 0 else 1 + repeat]
        actions, log_prob = self.sac.action_log_prob(self.obs, draw, self.settings.epsilon)
        return actions, log_prob.unsqueeze(-1)

    def temperature_step(self, log_prob: th.Tensor) -> th.Tensor:
        return self.sac._temperature_step(log_prob, self.settings, self.paused, self.stats)

    def current_temperature(self) -> th.Tensor:
        return th.exp(self.sac.log_ent_coef.detach())

    def log(self, key: str, value: th.Tensor) -> None:
        self.stats[key].append(value.detach().reshape(-1))

    def critic_step(self, ent_coef: th.Tensor) -> None:
        sac, settings = self.sac, self.settings
        # y = r − R̄ + γ·(min_j Q̄_j(s′, a′) − α·log π(a′|s′))
        with th.no_grad():
            next_noise = self.noise[1] if self.actor_updates else self.noise[0]
            next_actions, next_log_prob = sac.action_log_prob(
                self.next_obs, next_noise, settings.epsilon
            )
            q_next = sac.q_values(sac.critic_targets, self.next_obs, next_actions, detached=True)
            next_q = th.minimum(q_next[0], q_next[1]) if len(q_next) == 2 else q_next[0]
            for q in q_next[2:]:
                next_q = th.minimum(next_q, q)
            next_value = soft_state_value(next_q, ent_coef, next_log_prob.unsqueeze(-1))
            target_q = differential_td_target(self.rewards, self.r_bar, settings.gamma, next_value)
        current_q = sac.q_values(sac.critics, self.obs, self.actions, detached=False)
        loss_q = critic_loss(current_q, target_q)
        self.stats[CRITIC_LOSS].append(loss_q.detach())
        sac.critic_optimizer.zero_grad()
        loss_q.sum().backward()
        sac.critic_optimizer.step()

    def actor_step(self, actions: th.Tensor, log_prob: th.Tensor, ent_coef: th.Tensor) -> None:
        self.sac._actor_step(
            self.obs,
            actions,
            log_prob,
            ent_coef,
            self.settings,
            self.toggle_on,
            self.q_scale,
            self.stats,
        )

    def update_targets(self) -> None:
        polyak_update_foreach(self.sac.critic_params, self.sac.target_params, self.settings.tau)


def noise_draws(actor_updates: int) -> int:
    """How many ``[K, batch, |A|]`` standard normal draws an update with ``actor_updates``
    actor steps takes: one for ``π(·|s′)`` and one for each actor step.

    >>> noise_draws(1), noise_draws(0), noise_draws(2)
    (2, 1, 3)
    """
    return 1 + actor_updates
