"""Features extractors for image + proprioception observations (e.g. ``BallPullUp``).

Two extractors for SB3's ``MultiInputPolicy`` on ``Dict`` observations. Each image key goes
through its own convolutional encoder (learned from scratch) and a linear layer; every other key
is flattened, the flattened parts are concatenated and go through a small MLP; the two are
concatenated into the features.

* :class:`SmallCNNExtractor`: a NatureCNN-like encoder with fewer channels (16-32-32), the
  default for CPU training.
* :class:`ResNet18Extractor`: a ResNet-18 (He et al. 2016) as in the paper's real-robot
  experiment (section 5: "a ResNet-18 model that is learned from scratch without
  pre-training"), built here in plain torch: no torchvision, no weight download.

>>> from stable_baselines3 import SAC
>>> from wrappers import make_env
>>> from sb3_continuing.common.extractors import SmallCNNExtractor
>>> model = SAC(
...     "MultiInputPolicy",
...     make_env("BallPullUp-noreset"),
...     policy_kwargs=dict(
...         features_extractor_class=SmallCNNExtractor,
...         features_extractor_kwargs=dict(image_features_dim=128),
...     ),
...     buffer_size=1000,
... )
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import gymnasium as gym
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = [
    "BasicBlock",
    "ImageProprioExtractor",
    "ResNet18",
    "ResNet18Extractor",
    "SmallCNN",
    "SmallCNNExtractor",
]

_NORMS = ("batch", "group", "none")


def _norm_layer(norm: str, channels: int) -> nn.Module:
    if norm == "batch":
        return nn.BatchNorm2d(channels)
    if norm == "group":
        return nn.GroupNorm(min(32, channels), channels)
    return nn.Identity()


class BasicBlock(nn.Module):
    """ResNet's basic residual block: two 3×3 convolutions and a (projected) shortcut.

    :param in_channels: input channels.
    :param out_channels: output channels.
    :param stride: stride of the first convolution (and of the shortcut's projection).
    :param norm: ``"batch"``, ``"group"`` or ``"none"``.
    """

    def __init__(self, in_channels: int, out_channels: int, stride: int = 1, norm: str = "batch"):
        super().__init__()
        bias = norm == "none"
        self.conv1 = nn.Conv2d(in_channels, out_channels, 3, stride, 1, bias=bias)
        self.norm1 = _norm_layer(norm, out_channels)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, 1, 1, bias=bias)
        self.norm2 = _norm_layer(norm, out_channels)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_channels, out_channels, 1, stride, bias=bias),
                _norm_layer(norm, out_channels),
            )

    def forward(self, x: th.Tensor) -> th.Tensor:
        out = self.relu(self.norm1(self.conv1(x)))
        out = self.norm2(self.conv2(out))
        return self.relu(out + self.shortcut(x))


class ResNet18(nn.Module):
    """ResNet-18 trunk (no classifier): stem, four stages of two basic blocks, global average pool.

    Randomly initialised (Kaiming normal for convolutions, as torchvision does, and the last
    normalisation of each block at zero so that every block starts as the identity).

    :param in_channels: image channels.
    :param width: channels of the first stage (64 in ResNet-18); stages use 1, 2, 4, 8 × width.
    :param norm: ``"batch"`` (ResNet's), ``"group"`` or ``"none"``.
    """

    def __init__(self, in_channels: int = 3, width: int = 64, norm: str = "batch"):
        super().__init__()
        if norm not in _NORMS:
            raise ValueError(f"norm must be one of {_NORMS}, got {norm!r}")
        if width < 1:
            raise ValueError(f"width must be a positive integer, got {width!r}")
        bias = norm == "none"
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, width, 7, 2, 3, bias=bias),
            _norm_layer(norm, width),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1),
        )
        stages: list[nn.Module] = []
        channels = width
        for i, mult in enumerate((1, 2, 4, 8)):
            out = width * mult
            stride = 1 if i == 0 else 2
            stages += [BasicBlock(channels, out, stride, norm), BasicBlock(out, out, 1, norm)]
            channels = out
        self.stages = nn.Sequential(*stages)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.out_channels = channels
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, (nn.BatchNorm2d, nn.GroupNorm)):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        for m in self.modules():
            if isinstance(m, BasicBlock) and isinstance(m.norm2, (nn.BatchNorm2d, nn.GroupNorm)):
                nn.init.zeros_(m.norm2.weight)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return th.flatten(self.pool(self.stages(self.stem(x))), 1)


class SmallCNN(nn.Module):
    """A NatureCNN-like encoder with fewer channels: 8×8/4, 4×4/2, 3×3/1 convolutions, ReLU.

    :param in_channels: image channels.
    :param channels: channels of the three convolutions.
    """

    def __init__(self, in_channels: int = 3, channels: Sequence[int] = (16, 32, 32)):
        super().__init__()
        if len(channels) != 3 or any(int(c) < 1 for c in channels):
            raise ValueError(f"channels must be three positive integers, got {channels!r}")
        c1, c2, c3 = (int(c) for c in channels)
        self.net = nn.Sequential(
            nn.Conv2d(in_channels, c1, 8, 4),
            nn.ReLU(),
            nn.Conv2d(c1, c2, 4, 2),
            nn.ReLU(),
            nn.Conv2d(c2, c3, 3, 1),
            nn.ReLU(),
            nn.Flatten(),
        )

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.net(x)


class ImageProprioExtractor(BaseFeaturesExtractor):
    """Image keys through a CNN each, the other keys through one MLP, concatenated.

    Images arrive as SB3 gives them: channel-first (SB3 transposes channel-last image spaces
    with ``VecTransposeImage``) and already divided by 255 (``normalize_images=True``, SB3's
    default); a channel-last image space is transposed here.

    :param observation_space: a ``Dict`` space with at least one image key.
    :param make_encoder: ``make_encoder(in_channels) -> nn.Module`` mapping a batch of images to
        flat features.
    :param image_features_dim: size of the linear layer (+ ReLU) after each encoder.
    :param proprio_net_arch: hidden sizes of the MLP of the non-image keys (ReLU after each);
        ``()`` passes them through unchanged.
    :param normalized_image: set to ``True`` when images are already in [0, 1] (float
        spaces): they are then recognised by shape rather than by dtype.
    """

    def __init__(
        self,
        observation_space: gym.Space,
        make_encoder: Callable[[int], nn.Module],
        image_features_dim: int = 256,
        proprio_net_arch: Sequence[int] = (64,),
        normalized_image: bool = False,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict):
            raise TypeError(
                f"{type(self).__name__} needs a Dict observation space (use MultiInputPolicy), "
                f"got {type(observation_space).__name__}"
            )
        if image_features_dim < 1:
            raise ValueError(f"image_features_dim must be >= 1, got {image_features_dim!r}")
        if any(int(h) < 1 for h in proprio_net_arch):
            raise ValueError(f"proprio_net_arch must hold positive sizes, got {proprio_net_arch!r}")
        image_keys, other_keys = [], []
        for key, sub in observation_space.spaces.items():
            if is_image_space(sub, check_channels=False, normalized_image=normalized_image):
                image_keys.append(key)
            else:
                other_keys.append(key)
        if not image_keys:
            raise ValueError(
                f"{type(self).__name__} found no image key in the observation space "
                f"(keys: {list(observation_space.spaces)}); use SB3's CombinedExtractor"
            )
        other_dim = sum(int(spaces.flatdim(observation_space[k])) for k in other_keys)
        proprio_dim = int(proprio_net_arch[-1]) if (other_keys and proprio_net_arch) else other_dim
        super().__init__(observation_space, len(image_keys) * image_features_dim + proprio_dim)

        self.image_keys = image_keys
        self.other_keys = other_keys
        self._channels_last: dict[str, bool] = {}
        self.encoders = nn.ModuleDict()
        for key in image_keys:
            sub = observation_space[key]
            assert sub.shape is not None
            first = is_image_space_channels_first(sub)  # type: ignore[arg-type]
            self._channels_last[key] = not first
            in_channels = sub.shape[0] if first else sub.shape[-1]
            encoder = make_encoder(in_channels)
            c, h, w = sub.shape if first else (sub.shape[2], sub.shape[0], sub.shape[1])
            encoder.eval()  # probe the output size without touching normalisation statistics
            with th.no_grad():
                n_flat = encoder(th.zeros(1, c, h, w)).shape[1]
            encoder.train()
            self.encoders[key] = nn.Sequential(
                encoder, nn.Linear(n_flat, image_features_dim), nn.ReLU()
            )
        layers: list[nn.Module] = []
        last = other_dim
        if other_keys:
            for hidden in proprio_net_arch:
                layers += [nn.Linear(last, int(hidden)), nn.ReLU()]
                last = int(hidden)
        self.proprio_net = nn.Sequential(*layers)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        parts = []
        for key in self.image_keys:
            image = observations[key].float()
            if self._channels_last[key]:
                image = image.permute(0, 3, 1, 2)
            parts.append(self.encoders[key](image))
        if self.other_keys:
            flat = [th.flatten(observations[k].float(), start_dim=1) for k in self.other_keys]
            parts.append(self.proprio_net(th.cat(flat, dim=1)))
        return th.cat(parts, dim=1)


class SmallCNNExtractor(ImageProprioExtractor):
    """:class:`ImageProprioExtractor` with :class:`SmallCNN` encoders (the CPU-friendly default).

    :param observation_space: a ``Dict`` space with at least one image key.
    :param image_features_dim: features per image after the encoder's linear layer.
    :param proprio_net_arch: hidden sizes of the MLP of the non-image keys.
    :param channels: channels of the three convolutions.
    :param normalized_image: images are already in [0, 1].
    """

    def __init__(
        self,
        observation_space: gym.Space,
        image_features_dim: int = 256,
        proprio_net_arch: Sequence[int] = (64,),
        channels: Sequence[int] = (16, 32, 32),
        normalized_image: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            make_encoder=lambda c: SmallCNN(c, channels),
            image_features_dim=image_features_dim,
            proprio_net_arch=proprio_net_arch,
            normalized_image=normalized_image,
        )


class ResNet18Extractor(ImageProprioExtractor):
    """:class:`ImageProprioExtractor` with :class:`ResNet18` encoders learned from scratch.

    :param observation_space: a ``Dict`` space with at least one image key.
    :param image_features_dim: features per image after the 512-channel pool's linear layer.
    :param proprio_net_arch: hidden sizes of the MLP of the non-image keys.
    :param width: channels of ResNet's first stage (64 is ResNet-18; smaller is faster).
    :param norm: ``"batch"`` (ResNet's; SB3's SAC copies its running statistics to the target
        critic), ``"group"`` or ``"none"``.
    :param normalized_image: images are already in [0, 1].
    """

    def __init__(
        self,
        observation_space: gym.Space,
        image_features_dim: int = 256,
        proprio_net_arch: Sequence[int] = (64,),
        width: int = 64,
        norm: str = "batch",
        normalized_image: bool = False,
    ) -> None:
        if norm not in _NORMS:
            raise ValueError(f"norm must be one of {_NORMS}, got {norm!r}")
        super().__init__(
            observation_space,
            make_encoder=lambda c: ResNet18(c, width, norm),
            image_features_dim=image_features_dim,
            proprio_net_arch=proprio_net_arch,
            normalized_image=normalized_image,
        )
