"""SAC policies with optional network normalization (paper section 5).

Two normalizations of the hidden layers, chosen through ``policy_kwargs`` (SB3 style: ``net_arch``
and ``activation_fn`` keep their meaning):

- ``net_norm="layer"``: layer norm (Ba et al. 2016) on every hidden pre-activation,
  ``h ← LayerNorm(W·x + b)`` then the activation: each sample's hidden vector gets zero mean and
  unit variance before LayerNorm's affine part.
- ``net_norm="pnorm"``: pnorm (Bjorck et al. 2022) divides the last hidden layer's output (after its
  activation) by its per-sample l2 norm, ``h ← h / ‖h‖₂``.

The critic (and its target) is normalized; with ``norm_actor=True`` the actor too.

Two settings of the authors' code (``robot/sim/sac_continuous_action_original.py`` of
``homayoonfarrahi/embodiment-resets-study``), also ``policy_kwargs``, off by default:

- ``layer_norm_affine=False``: layer norm without learnable scale and shift (their
  ``ln_elementwise_affine`` is False by default, lines 104, 152–153, 186–188).
- ``squash_log_std=True``: the actor's log-std is ``−5 + ½·(2 − (−5))·(tanh(x) + 1)``, in
  [−5, 2] (lines 172–173, 211–213), where SB3 clamps ``x`` to [−20, 2].
- ``ortho_init=True``: every ``Linear`` layer of the actor and the critics starts with
  orthogonal weights (gain 1) and zero biases (their ``weight_init``, lines 249–253 and
  263–265), where SB3 keeps PyTorch's default; network resets re-draw the same way.

>>> from sb3_continuing import ContinuingSAC, make_env
>>> model = ContinuingSAC(
...     "MlpPolicy",
...     make_env("ContinuingReacher-noreset"),
...     policy_kwargs=dict(net_arch=[64, 64], net_norm="layer", norm_actor=True),
... )
>>> [type(layer).__name__ for layer in model.critic.qf0]
['Linear', 'LayerNorm', 'ReLU', 'Linear', 'LayerNorm', 'ReLU', 'Linear']

Without ``net_norm`` the networks are exactly SB3's (same modules, same initialization for a seed):
the normalization layers are inserted into SB3's own ``Sequential`` after it is built, and
neither ``LayerNorm`` nor ``PNorm`` draws random numbers, so the linear layers of a normalized
network are initialized as in the plain one.
"""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
)
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn

from sb3_continuing.common.networks import (  # re-exported: the policies' layers
    NET_NORMS,
    SQUASHED_LOG_STD_RANGE,
    PNorm,
    SquashedLogStd,
    check_net_norm,
    initialize_weights_,
    normalize_mlp,
    orthogonal_init_,
)


class ContinuingSACPolicy(SACPolicy):
    """SB3's :class:`~stable_baselines3.sac.policies.SACPolicy` plus optional layer norm or pnorm.

    Every argument of ``SACPolicy`` keeps its meaning (pass them through ``policy_kwargs``).

    :param net_norm: ``None`` (SB3's networks), ``"layer"`` (LayerNorm on every hidden
        pre-activation) or ``"pnorm"`` (last hidden layer's output divided by its l2 norm).
    :param norm_actor: normalize the actor too (default: only the critics and their targets).
    :param layer_norm_affine: layer norm with learnable scale and shift (default, PyTorch's);
        ``False``: without, as in the authors' code.
    :param squash_log_std: the actor's log-std squashed by tanh into [−5, 2] (the authors'
        code) instead of SB3's clamp to [−20, 2].
    :param ortho_init: orthogonal weights (gain 1) and zero biases in every ``Linear`` layer of
        actor and critics (the authors' code) instead of PyTorch's default initialization.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        use_sde: bool = False,
        log_std_init: float = -3,
        use_expln: bool = False,
        clip_mean: float = 2.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        net_norm: str | None = None,
        norm_actor: bool = False,
        layer_norm_affine: bool = True,
        squash_log_std: bool = False,
        ortho_init: bool = False,
    ) -> None:
        check_net_norm(net_norm)
        for name, flag in (
            ("norm_actor", norm_actor),
            ("layer_norm_affine", layer_norm_affine),
            ("squash_log_std", squash_log_std),
            ("ortho_init", ortho_init),
        ):
            if not isinstance(flag, bool):
                raise TypeError(f"{name} must be a bool, got {flag!r}")
        if squash_log_std and use_sde:
            raise ValueError("squash_log_std=True needs use_sde=False (gSDE has no log-std layer)")
        self.net_norm = net_norm
        self.norm_actor = norm_actor
        self.layer_norm_affine = layer_norm_affine
        self.squash_log_std = squash_log_std
        self.ortho_init = ortho_init
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            use_sde=use_sde,
            log_std_init=log_std_init,
            use_expln=use_expln,
            clip_mean=clip_mean,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            n_critics=n_critics,
            share_features_extractor=share_features_extractor,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        initialize_weights_(self)  # in place: the optimizers keep their parameters

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        actor = super().make_actor(features_extractor)
        if self.norm_actor and self.net_norm is not None:
            latent_pi = normalize_mlp(
                actor.latent_pi, self.net_norm, False, affine=self.layer_norm_affine
            )
            actor.latent_pi = latent_pi.to(self.device)
        if self.squash_log_std:
            # log σ = −5 + ½·7·(tanh(x) + 1); SB3's clamp to [−20, 2] after it changes nothing
            assert isinstance(actor.log_std, nn.Module)  # use_sde=False: a Linear layer
            actor.log_std = nn.Sequential(actor.log_std, SquashedLogStd())
        return actor

    def make_critic(
        self, features_extractor: BaseFeaturesExtractor | None = None
    ) -> ContinuousCritic:
        critic = super().make_critic(features_extractor)
        if self.net_norm is not None:
            q_networks: list[nn.Module] = []
            for idx, q_net in enumerate(critic.q_networks):
                assert isinstance(q_net, nn.Sequential)
                new_q_net = normalize_mlp(q_net, self.net_norm, True, affine=self.layer_norm_affine)
                critic.add_module(f"qf{idx}", new_q_net.to(self.device))
                q_networks.append(new_q_net)
            critic.q_networks = q_networks
        return critic

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_norm=self.net_norm,
            norm_actor=self.norm_actor,
            layer_norm_affine=self.layer_norm_affine,
            squash_log_std=self.squash_log_std,
            ortho_init=self.ortho_init,
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        """Put the actor and the critics in training (``True``) or evaluation mode, as SB3 does.

        The same modules end in the same mode as with SB3's ``actor.train(mode)`` and
        ``critic.train(mode)``, but only the flags that change are written. SB3 switches
        three times per step (twice when collecting, once in ``train``); its
        ``nn.Module.train`` walk takes 0.15–0.17 ms each for 256×256 networks, against 0.03 ms
        here (``benchmarks/update_costs.py``), ≈ 2 % of a step. A module that overrides
        ``train`` gets its own ``train(mode)`` call for its whole subtree (it may keep parts
        frozen).

        :param mode: ``True`` for training mode, ``False`` for evaluation mode.
        :raises ValueError: if ``mode`` is not a bool (as ``nn.Module.train``).
        """
        if not isinstance(mode, bool):
            raise ValueError(f"training mode is expected to be boolean, got {mode!r}")
        _set_mode(self.actor, mode)
        _set_mode(self.critic, mode)
        self.training = mode


def _set_mode(module: nn.Module, mode: bool) -> None:
    """``module.train(mode)`` that writes only the ``training`` flags that differ."""
    if type(module).train is not nn.Module.train:
        module.train(mode)
        return
    if module.training != mode:
        object.__setattr__(module, "training", mode)  # nn.Module.__setattr__: ~3 µs of checks
    for child in module._modules.values():
        if child is not None:
            _set_mode(child, mode)


MlpPolicy = ContinuingSACPolicy


class ContinuingCnnPolicy(ContinuingSACPolicy):
    """:class:`ContinuingSACPolicy` with SB3's ``NatureCNN`` features extractor (image input)."""

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        use_sde: bool = False,
        log_std_init: float = -3,
        use_expln: bool = False,
        clip_mean: float = 2.0,
        features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        net_norm: str | None = None,
        norm_actor: bool = False,
        layer_norm_affine: bool = True,
        squash_log_std: bool = False,
        ortho_init: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            use_sde,
            log_std_init,
            use_expln,
            clip_mean,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
            n_critics,
            share_features_extractor,
            net_norm,
            norm_actor,
            layer_norm_affine,
            squash_log_std,
            ortho_init,
        )


class ContinuingMultiInputPolicy(ContinuingSACPolicy):
    """:class:`ContinuingSACPolicy` for ``Dict`` observations (SB3's ``CombinedExtractor``)."""

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        use_sde: bool = False,
        log_std_init: float = -3,
        use_expln: bool = False,
        clip_mean: float = 2.0,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        net_norm: str | None = None,
        norm_actor: bool = False,
        layer_norm_affine: bool = True,
        squash_log_std: bool = False,
        ortho_init: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            use_sde,
            log_std_init,
            use_expln,
            clip_mean,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
            n_critics,
            share_features_extractor,
            net_norm,
            norm_actor,
            layer_norm_affine,
            squash_log_std,
            ortho_init,
        )


CnnPolicy = ContinuingCnnPolicy
MultiInputPolicy = ContinuingMultiInputPolicy

__all__ = [
    "NET_NORMS",
    "SQUASHED_LOG_STD_RANGE",
    "CnnPolicy",
    "ContinuingCnnPolicy",
    "ContinuingMultiInputPolicy",
    "ContinuingSACPolicy",
    "MlpPolicy",
    "MultiInputPolicy",
    "PNorm",
    "SquashedLogStd",
    "check_net_norm",
    "initialize_weights_",
    "normalize_mlp",
    "orthogonal_init_",
]
