"""Network layers and initializations shared by the single agent, the interventions and the
population: the two hidden-layer normalizations of the paper's section 5 and the authors'
initialization (see :mod:`sb3_continuing.sac.policies` for how ``policy_kwargs`` selects them).

- ``net_norm="layer"``: layer norm (Ba et al. 2016) on every hidden pre-activation,
  ``h ← LayerNorm(W·x + b)`` then the activation.
- ``net_norm="pnorm"``: pnorm (Bjorck et al. 2022) divides the last hidden layer's output (after its
  activation) by its per-sample l2 norm, ``h ← h / ‖h‖₂``.
- :class:`SquashedLogStd`: the authors' tanh-squashed log-std; :func:`orthogonal_init_`: their
  orthogonal initialization.
"""

from __future__ import annotations

from typing import Any

import torch as th
from torch import nn

NET_NORMS: tuple[str, ...] = ("layer", "pnorm")
#: The bounds of the authors' tanh-squashed log-std (their ``LOG_STD_MIN``, ``LOG_STD_MAX``).
SQUASHED_LOG_STD_RANGE: tuple[float, float] = (-5.0, 2.0)


def orthogonal_init_(module: nn.Module) -> None:
    """Orthogonal weights (gain 1) and zero biases for every ``nn.Linear`` of ``module``.

    >>> layer = nn.Linear(3, 2)
    >>> orthogonal_init_(layer)
    >>> th.allclose(layer.weight @ layer.weight.T, th.eye(2), atol=1e-6), layer.bias.tolist()
    (True, [0.0, 0.0])
    """
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.orthogonal_(m.weight)
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def initialize_weights_(policy: Any) -> None:
    """The authors' initialization of a policy built with ``ortho_init=True`` (nothing
    otherwise): :func:`orthogonal_init_` of actor and critics, the targets a copy."""
    if not getattr(policy, "ortho_init", False):
        return
    orthogonal_init_(policy.actor)
    orthogonal_init_(policy.critic)
    policy.critic_target.load_state_dict(policy.critic.state_dict())


class SquashedLogStd(nn.Module):
    """``low + ½·(high − low)·(tanh(x) + 1)``: any pre-activation into ``[low, high]``.

    >>> SquashedLogStd()(th.tensor([-1e9, 0.0, 1e9]))
    tensor([-5.0000, -1.5000,  2.0000])

    :param low: the lower bound (authors: −5).
    :param high: the upper bound (authors: 2).
    """

    def __init__(
        self, low: float = SQUASHED_LOG_STD_RANGE[0], high: float = SQUASHED_LOG_STD_RANGE[1]
    ) -> None:
        super().__init__()
        self.low, self.high = float(low), float(high)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.low + 0.5 * (self.high - self.low) * (th.tanh(x) + 1.0)

    def extra_repr(self) -> str:
        return f"low={self.low}, high={self.high}"


class PNorm(nn.Module):
    """Divide each sample's vector by its l2 norm: ``h / max(‖h‖₂, eps)`` (Bjorck et al. 2022).

    >>> PNorm()(th.tensor([[3.0, 4.0]]))
    tensor([[0.6000, 0.8000]])

    :param eps: floor of the norm, so that an all-zero vector stays zero.
    """

    def __init__(self, eps: float = 1e-8) -> None:
        super().__init__()
        self.eps = eps

    def forward(self, x: th.Tensor) -> th.Tensor:
        return x / x.norm(dim=-1, keepdim=True).clamp_min(self.eps)

    def extra_repr(self) -> str:
        return f"eps={self.eps}"


def check_net_norm(net_norm: str | None) -> None:
    """Raise ``ValueError`` unless ``net_norm`` is ``None`` or one of :data:`NET_NORMS`."""
    if net_norm is not None and net_norm not in NET_NORMS:
        raise ValueError(
            f"net_norm must be None or one of {', '.join(NET_NORMS)}, got {net_norm!r}"
        )


def normalize_mlp(
    mlp: nn.Sequential, net_norm: str | None, has_output_layer: bool, affine: bool = True
) -> nn.Sequential:
    """Insert the normalization layers of ``net_norm`` into an SB3 ``create_mlp`` network.

    :param mlp: ``Linear, act, Linear, act, ...`` (and a final ``Linear`` output layer when
        ``has_output_layer``).
    :param net_norm: ``None`` (returned unchanged), ``"layer"`` or ``"pnorm"``.
    :param has_output_layer: whether the last ``Linear`` is an output layer (not normalized).
    :param affine: layer norm with learnable scale and shift (PyTorch's
        ``elementwise_affine``).
    :return: a new ``Sequential`` sharing ``mlp``'s linear layers.
    """
    check_net_norm(net_norm)
    if net_norm is None:
        return mlp
    modules = list(mlp)
    linear_idx = [i for i, m in enumerate(modules) if isinstance(m, nn.Linear)]
    hidden_idx = linear_idx[:-1] if has_output_layer else linear_idx
    if not hidden_idx:
        raise ValueError(f"net_norm={net_norm!r} needs at least one hidden layer in net_arch")
    out: list[nn.Module] = []
    for i, module in enumerate(modules):
        out.append(module)
        if net_norm == "layer" and i in hidden_idx and isinstance(module, nn.Linear):
            out.append(nn.LayerNorm(module.out_features, elementwise_affine=affine))
    if net_norm == "pnorm":
        # after the activation of the last hidden layer
        last_hidden_act = hidden_idx[-1] + 1
        pos = last_hidden_act + 1 if last_hidden_act < len(modules) else len(modules)
        out.insert(pos, PNorm())
    return nn.Sequential(*out)
