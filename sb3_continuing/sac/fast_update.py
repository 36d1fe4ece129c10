"""The fast path of :meth:`ContinuingSAC.train`: the same update with less waste.

SB3's SAC update (``stable_baselines3.SAC.train``) spends a large part of its time on work whose
result is thrown away or that a fused kernel does in one pass. The pieces here remove that
waste and keep the function the same (``tests/sac/test_fast_update.py`` runs the fast and the plain
update from one state on one batch and compares every parameter):

- :func:`frozen_parameters`: the actor loss ``E[α·log π − min_j Q_j(s, π(s))]`` is
  back-propagated into the actor only. SB3 also computes the gradient of the critics' weights,
  which the next ``zero_grad`` of the critic optimizer throws away. Freezing the critics'
  weights (``requires_grad=False``) while the loss is built keeps the gradient that reaches the
  actor through ``a = π(s)`` and skips the weight gradients.
- :func:`set_fused_adam`: Adam in one fused kernel for all tensors (``fused=True``) instead of a
  Python loop over tensors (SB3's default on CPU).
- :func:`min_q`: the ``min_j Q_j(s, a)`` of the actor loss with a hand-written backward that
  goes to the actions only, and through the critic that attains the minimum only (the gradient
  of ``min`` is zero for the other one): per sample one critic's ``∂Q/∂a`` instead of both
  critics' weight and input gradients. Used for critics that are plain ``Linear``/``ReLU``
  stacks (SB3's, and ours without layer norm or pnorm); other critics take the autograd path.
- :func:`polyak_update_foreach`: the target update ``θ̄ ← (1 − τ)·θ̄ + τ·θ`` for all tensors in
  two ``torch._foreach_*`` calls, with the same arithmetic as SB3's
  :func:`~stable_baselines3.common.utils.polyak_update` (bit-identical results).
- :func:`action_log_prob` and :func:`q_values`: the actor's ``a ~ π(·|s)``, ``log π(a|s)`` and
  the critics' ``Q_j(s, a)`` as plain function calls on the modules' weights, for SB3's
  standard networks (:func:`functional_actor`, :func:`functional_critic`): the same operations
  and the same random draw as SB3's module calls (bit-identical values and gradients), without
  the module machinery and the three distribution objects per sample whose argument checks
  each wait for a tensor-to-Python copy. Other networks (layer norm, pnorm, CNN extractors,
  gSDE) take SB3's calls.

What was tried and is not used (measured in process CPU time, numbers in ``benchmarks.md``):
the twin critics as one batched network (``torch.baddbmm`` on stacked weights: a few percent
slower than two networks, forward and backward), one actor forward on ``[s; s′]`` (slower: the
backward then runs over 512 rows), and ``torch.compile`` of the Q-networks (slower, plus a
compile of seconds to minutes).

All are transparent to the hooks of ``train()``: an intervention that overrides
``_actor_loss`` still gets the actor gradient it asks for (only gradients of the critics'
weights are skipped, and those never reach an optimizer step; :func:`min_q` is used only by
the default ``_actor_loss``), and one that overrides ``_update_targets`` replaces the Polyak
update altogether.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN
from torch import nn

from sb3_continuing.common.sac_losses import squashed_gaussian

#: Optimizer classes whose ``fused=True`` implementation computes Adam's update.
FUSABLE_OPTIMIZERS: tuple[type[th.optim.Optimizer], ...] = (th.optim.Adam, th.optim.AdamW)


@contextmanager
def frozen_parameters(params: Iterable[th.nn.Parameter]) -> Iterator[None]:
    """Turn ``requires_grad`` off for ``params`` inside the block, and back on afterwards.

    A graph built inside the block holds no gradient path into these tensors, so a later
    ``backward()`` neither computes nor accumulates their gradients; gradients with respect
    to the inputs (e.g. the actions of the actor) still flow.

    >>> lin = th.nn.Linear(2, 1)
    >>> x = th.ones(1, 2, requires_grad=True)
    >>> with frozen_parameters(lin.parameters()):
    ...     y = lin(x).sum()
    >>> y.backward()
    >>> lin.weight.grad is None, x.grad is not None, lin.weight.requires_grad
    (True, True, True)

    :param params: tensors to freeze; those that already do not require a gradient are left
        alone and stay that way.
    """
    frozen = [p for p in params if p.requires_grad]
    for p in frozen:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in frozen:
            p.requires_grad_(True)


def critic_only_parameters(
    critic: th.nn.Module, actor_optimizer: th.optim.Optimizer
) -> list[th.nn.Parameter]:
    """The critic's parameters that the actor optimizer does not train.

    With ``share_features_extractor=True`` the features extractor is the actor's and learns from
    the actor loss: it must not be frozen.
    """
    actor_params = {id(p) for group in actor_optimizer.param_groups for p in group["params"]}
    return [p for p in critic.parameters() if id(p) not in actor_params]


def _fused_supported(optimizer: th.optim.Optimizer) -> bool:
    if type(optimizer) not in FUSABLE_OPTIMIZERS:
        return False
    for group in optimizer.param_groups:
        if group.get("differentiable", False):
            return False
        for p in group["params"]:
            if not p.is_floating_point() or p.device.type not in ("cpu", "cuda"):
                return False
    return True


def set_fused_adam(
    optimizers: Sequence[th.optim.Optimizer | None], enabled: bool = True
) -> list[th.optim.Optimizer]:
    """Switch each Adam/AdamW optimizer of ``optimizers`` to its fused implementation (or back
    to PyTorch's default, a loop over tensors on CPU, with ``enabled=False``).

    Other optimizers (and ``None``) are left unchanged. The state that an optimizer already
    holds is kept: step counters move to the parameter's device, as the fused kernel needs.
    Cheap when nothing changes, so it may run on every ``train()`` (a loaded checkpoint or a
    network reset can bring back an optimizer in the other mode).

    >>> p = th.nn.Parameter(th.zeros(2))
    >>> opt = th.optim.Adam([p])
    >>> set_fused_adam([opt, None]) == [opt], opt.param_groups[0]["fused"]
    (True, True)

    :param optimizers: the optimizers of the update (actor, critic, temperature).
    :param enabled: fused (``True``) or PyTorch's default implementation (``False``).
    :return: the optimizers that are now fused.
    """
    fused = []
    for optimizer in optimizers:
        if optimizer is None or not _fused_supported(optimizer):
            continue
        if enabled:
            fused.append(optimizer)
        if all(bool(group.get("fused")) == enabled for group in optimizer.param_groups):
            continue
        for group in optimizer.param_groups:
            group["fused"] = True if enabled else None
            group["foreach"] = False if enabled else None
            for p in group["params"]:
                step = optimizer.state.get(p, {}).get("step")
                if enabled and isinstance(step, th.Tensor):
                    optimizer.state[p]["step"] = step.to(device=p.device, dtype=th.float32)
    return fused


def polyak_update_foreach(
    params: Iterable[th.Tensor], target_params: Iterable[th.Tensor], tau: float
) -> None:
    """``θ̄ ← (1 − τ)·θ̄ + τ·θ`` for every pair, as SB3's ``polyak_update`` but in two calls.

    >>> p, t = [th.ones(2)], [th.zeros(2)]
    >>> polyak_update_foreach(p, t, 0.25)
    >>> t[0]
    tensor([0.2500, 0.2500])

    :param params: the online parameters θ.
    :param target_params: the target parameters θ̄ (changed in place).
    :param tau: the Polyak coefficient τ in [0, 1].
    """
    sources = [p.detach() for p in params]
    targets = [p.detach() for p in target_params]
    if len(sources) != len(targets):
        raise ValueError(
            f"params and target_params differ in length: {len(sources)} != {len(targets)}"
        )
    if not targets:
        return
    with th.no_grad():
        th._foreach_mul_(targets, 1 - tau)
        th._foreach_add_(targets, sources, alpha=tau)


# ---------------------------------------------------------------------- min-Q of the actor loss
def plain_mlp(module: nn.Module) -> list[nn.Linear] | None:
    """The linear layers of ``module`` if it is ``Linear, ReLU, …, Linear`` (SB3's
    ``create_mlp`` with ReLU), else ``None``."""
    if not isinstance(module, nn.Sequential):
        return None
    layers = list(module)
    if not layers or len(layers) % 2 != 1:
        return None
    linears = layers[0::2]
    if not all(type(m) is nn.Linear for m in linears):
        return None
    if not all(type(m) is nn.ReLU for m in layers[1::2]):
        return None
    return linears  # type: ignore[return-value]


def _critic_layers(critic: nn.Module) -> list[list[nn.Linear]] | None:
    q_networks = getattr(critic, "q_networks", None)
    if not q_networks or not hasattr(critic, "extract_features"):
        return None
    nets = [plain_mlp(q) for q in q_networks]
    if any(n is None for n in nets):
        return None
    return nets  # type: ignore[return-value]


def supports_fast_min_q(critic: nn.Module) -> bool:
    """Whether :func:`min_q` takes the hand-written path for ``critic`` (an SB3
    ``ContinuousCritic`` whose Q-networks are plain ``Linear``/``ReLU`` stacks)."""
    return _critic_layers(critic) is not None


class _MinQ(th.autograd.Function):
    """``min_j Q_j([f, a])`` with the gradient with respect to ``a`` only."""

    @staticmethod
    def forward(
        ctx: Any, actions: th.Tensor, features: th.Tensor, nets: list[list[nn.Linear]]
    ) -> th.Tensor:
        x = th.cat([features, actions], dim=1)
        q_values, hidden = [], []
        for linears in nets:
            h, net_hidden = x, []
            for layer in linears[:-1]:
                h = nn.functional.linear(h, layer.weight, layer.bias).relu_()
                net_hidden.append(h)
            q_values.append(nn.functional.linear(h, linears[-1].weight, linears[-1].bias))
            hidden.append(net_hidden)
        min_q, argmin = th.min(th.cat(q_values, dim=1), dim=1, keepdim=True)
        ctx.nets, ctx.hidden, ctx.argmin = nets, hidden, argmin.squeeze(1)
        ctx.n_features = features.shape[1]
        return min_q

    @staticmethod
    def backward(ctx: Any, grad_out: th.Tensor) -> tuple[th.Tensor | None, None, None]:
        nets, n_features = ctx.nets, ctx.n_features
        grad_actions = grad_out.new_zeros(grad_out.shape[0], nets[0][0].in_features - n_features)
        for j, linears in enumerate(nets):
            rows = (ctx.argmin == j).nonzero().squeeze(1)
            if rows.numel() == 0:
                continue
            delta = grad_out[rows]
            for k in range(len(linears) - 1, -1, -1):
                if k < len(linears) - 1:
                    # ReLU: ∂ passes where the activation is positive (ReLU's own backward kernel)
                    delta = th.ops.aten.threshold_backward(delta, ctx.hidden[j][k][rows], 0)
                weight = linears[k].weight
                # the first layer's input is [features, actions]: keep the actions' columns
                delta = delta @ (weight if k > 0 else weight[:, n_features:])
            grad_actions[rows] = delta
        return grad_actions, None, None


def min_q(critic: nn.Module, obs: th.Tensor, actions: th.Tensor, fast: bool = True) -> th.Tensor:
    """``min_j Q_j(s, a)`` (shape ``(batch, 1)``) for the actor loss: differentiable with
    respect to ``actions`` (not the critic's weights in the fast path).

    The fast path (``fast=True`` and :func:`supports_fast_min_q`) gives the same values as
    ``th.cat(critic(obs, actions), 1).min(1)`` and the same gradient with respect to
    ``actions``; other critics, or ``fast=False``, run exactly that expression.

    :param critic: an SB3 ``ContinuousCritic``.
    :param obs: the batch's observations.
    :param actions: ``a ~ π(·|s)``, a tensor that requires a gradient.
    :param fast: take the hand-written path where the critic allows it.
    """
    functional = functional_critic(critic) if fast else None  # cached per critic
    nets = functional if functional is not None else (_critic_layers(critic) if fast else None)
    if nets is None:
        q_values = th.cat(critic(obs, actions), dim=1)
        return th.min(q_values, dim=1, keepdim=True)[0]
    with th.no_grad():
        if functional is not None:
            features = _features(critic, obs)
        else:
            features = critic.extract_features(obs, critic.features_extractor)  # type: ignore[operator]
    return _MinQ.apply(actions, features, nets)


# ------------------------------------------------------- the forward passes as plain functions
# SB3's actor and critics are nn.Modules around the same few operations: each call goes through
# the module machinery, SB3's preprocessing and feature-extractor modules and, for the actor,
# three distribution objects whose argument checks cost a tensor-to-Python sync each. For the
# standard networks the same operations run below as plain function calls (same order, same
# random draw, so the same values and gradients bit for bit: tests/sac/test_fast_update.py).
_LAYERS: weakref.WeakKeyDictionary[nn.Module, Any] = weakref.WeakKeyDictionary()


def _flatten_features(module: nn.Module) -> bool:
    """Whether ``module`` (an SB3 actor or critic) extracts features by ``preprocess_obs`` and
    a parameter-free ``FlattenExtractor`` of a ``Box`` observation."""
    extractor = getattr(module, "features_extractor", None)
    return type(extractor) is FlattenExtractor and isinstance(
        getattr(module, "observation_space", None), spaces.Box
    )


def _hidden_linears(module: nn.Module | None) -> list[nn.Linear] | None:
    """The linear layers of ``Linear, ReLU, …, Linear, ReLU`` (SB3's ``latent_pi``), else
    ``None``."""
    if not isinstance(module, nn.Sequential):
        return None
    layers = list(module)
    if len(layers) % 2 or not all(type(m) is nn.Linear for m in layers[0::2]):
        return None
    if not all(type(m) is nn.ReLU for m in layers[1::2]):
        return None
    return layers[0::2]  # type: ignore[return-value]


def functional_actor(actor: nn.Module) -> tuple[list[nn.Linear], nn.Linear, nn.Linear] | None:
    """``(hidden layers, mu, log_std)`` of an SB3 SAC ``Actor`` that :func:`action_log_prob` can
    run as plain functions (squashed Gaussian without gSDE, MLP of ``Linear``/``ReLU``, flatten
    features), else ``None``. Cached per actor."""
    if actor in _LAYERS:
        return _LAYERS[actor]
    layers = None
    mu, log_std = getattr(actor, "mu", None), getattr(actor, "log_std", None)
    if (
        _flatten_features(actor)
        and not getattr(actor, "use_sde", True)
        and type(getattr(actor, "action_dist", None)) is SquashedDiagGaussianDistribution
        and isinstance(mu, nn.Linear)
        and isinstance(log_std, nn.Linear)
        and type(mu) is type(log_std) is nn.Linear
    ):
        hidden = _hidden_linears(getattr(actor, "latent_pi", None))
        if hidden is not None:
            layers = (hidden, mu, log_std)
    _LAYERS[actor] = layers
    return layers


def functional_critic(critic: nn.Module) -> list[list[nn.Linear]] | None:
    """The Q-networks' linear layers of an SB3 ``ContinuousCritic`` that :func:`q_values` can
    run as plain functions, else ``None``. Cached per critic."""
    if critic in _LAYERS:
        return _LAYERS[critic]
    nets = _critic_layers(critic) if _flatten_features(critic) else None
    _LAYERS[critic] = nets
    return nets


def _features(module: Any, obs: th.Tensor) -> th.Tensor:
    # SB3's extract_features with a FlattenExtractor: preprocess_obs, then nn.Flatten()
    features = preprocess_obs(obs, module.observation_space, module.normalize_images)
    assert isinstance(features, th.Tensor)  # a Box space
    return features.flatten(1)


def action_log_prob(actor: Any, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """``actor.action_log_prob(obs)``: ``a ~ π(·|s)`` and ``log π(a|s)``, with the same
    operations and the same draw from torch's generator, as plain functions where
    :func:`functional_actor` allows it (else SB3's call)."""
    layers = functional_actor(actor)
    if layers is None:
        return actor.action_log_prob(obs)
    hidden, mu, log_std_layer = layers
    h = _features(actor, obs)
    for layer in hidden:
        h = th.relu(nn.functional.linear(h, layer.weight, layer.bias))
    mean_actions = nn.functional.linear(h, mu.weight, mu.bias)
    log_std = nn.functional.linear(h, log_std_layer.weight, log_std_layer.bias)
    log_std = th.clamp(log_std, LOG_STD_MIN, LOG_STD_MAX)
    # DiagGaussianDistribution.proba_distribution, Normal.rsample, Normal.log_prob, tanh
    noise = th.empty(mean_actions.shape, dtype=mean_actions.dtype, device=mean_actions.device)
    return squashed_gaussian(mean_actions, log_std, noise.normal_(), actor.action_dist.epsilon)


def q_values(critic: Any, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
    """``critic(obs, actions)``, every ``Q_j(s, a)``, as plain functions where
    :func:`functional_critic` allows it (else SB3's call)."""
    nets = functional_critic(critic)
    if nets is None:
        return critic(obs, actions)
    x = th.cat([_features(critic, obs), actions], dim=1)
    out = []
    for linears in nets:
        h = x
        for layer in linears[:-1]:
            h = th.relu(nn.functional.linear(h, layer.weight, layer.bias))
        out.append(nn.functional.linear(h, linears[-1].weight, linears[-1].bias))
    return tuple(out)
