"""Random network distillation (RND) in continuing SAC, online (paper appendix A.1, algorithm 2).

A fixed random target network ``f̄: R^|S| → R^256`` (2 hidden layers of 256 ReLU units) and a
learned predictor ``f_ψ`` (4 hidden layers). For every sampled mini-batch:

1. the states are normalized with the running mean and standard deviation of every state of
   every mini-batch so far (per dimension);
2. the intrinsic reward ``r_int(sᵢ) = ½‖f_ψ(sᵢ) − f̄(sᵢ)‖²`` is normalized with the running mean
   and standard deviation of all intrinsic rewards so far, multiplied by ``c_int`` and added to
   the batch's rewards **inside the critic target only** (``J^rnd(φᵢ)``);
3. the predictor takes one Adam step (3e-4) on the masked loss
   ``J(ψ) = Σᵢ mᵢ·l(ψ, s′ᵢ) / max(Σᵢ mᵢ, 1)``, ``l(ψ, s′) = ‖f_ψ(s′) − f̄(s′)‖²/|S|``,
   ``mᵢ ~ Bernoulli(0.25)``, computed on the masked-in samples only (a quarter of the batch).

Two settings of the authors' code (``robot/sim/sac_continuous_action_rnd.py`` of
``homayoonfarrahi/embodiment-resets-study``, lines 572–584), ``rnd_kwargs`` keys, off by
default: ``reward_normalization="std"`` divides the intrinsic reward by the running standard
deviation only (no mean subtracted, as CleanRL's PPO-RND), and ``obs_warmup_steps=50`` spends
the first 50 gradient steps on the state statistics alone (no intrinsic reward, no predictor
step), as PPO-RND warms up its observation normalizer.

:class:`RND` is a ``torch.nn.Module``: networks, normalizers (buffers) and the predictor's
optimizer (``rnd.optimizer``) are saved with the model's state dicts.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn

RND_DEFAULTS: dict[str, Any] = dict(
    hidden_dim=256,
    output_dim=256,
    target_layers=2,
    predictor_layers=4,
    learning_rate=3e-4,
    update_proportion=0.25,
    reward_normalization="mean_std",
    obs_warmup_steps=0,
)
#: How the intrinsic reward is normalized: the paper's text (mean and standard deviation) or
#: the authors' code (standard deviation only).
REWARD_NORMALIZATIONS: tuple[str, ...] = ("mean_std", "std")


def rnd_settings(rnd_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """:data:`RND_DEFAULTS` updated with ``rnd_kwargs``; unknown keys or bad values raise."""
    rnd_kwargs = dict(rnd_kwargs or {})
    unknown = sorted(set(rnd_kwargs) - set(RND_DEFAULTS))
    if unknown:
        raise ValueError(
            f"unknown rnd_kwargs key(s) {', '.join(unknown)}; accepted: {', '.join(RND_DEFAULTS)}"
        )
    settings = {**RND_DEFAULTS, **rnd_kwargs}
    for key in ("hidden_dim", "output_dim", "target_layers", "predictor_layers"):
        value = settings[key]
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            raise ValueError(f"rnd_kwargs[{key!r}] must be a positive int, got {value!r}")
    if not float(settings["learning_rate"]) > 0:
        raise ValueError(
            f"rnd_kwargs['learning_rate'] must be positive, got {settings['learning_rate']!r}"
        )
    if settings["reward_normalization"] not in REWARD_NORMALIZATIONS:
        raise ValueError(
            f"rnd_kwargs['reward_normalization'] must be one of {', '.join(REWARD_NORMALIZATIONS)}"
            f", got {settings['reward_normalization']!r}"
        )
    warmup = settings["obs_warmup_steps"]
    if not isinstance(warmup, int) or isinstance(warmup, bool) or warmup < 0:
        raise ValueError(f"rnd_kwargs['obs_warmup_steps'] must be an int >= 0, got {warmup!r}")
    if not 0.0 < float(settings["update_proportion"]) <= 1.0:
        raise ValueError(
            "rnd_kwargs['update_proportion'] must be in (0, 1], "
            f"got {settings['update_proportion']!r}"
        )
    return settings


class RunningMeanStd(nn.Module):
    """Running mean and variance of a stream of batches (parallel Welford; buffers, saved).

    >>> stats = RunningMeanStd(shape=(1,))
    >>> stats.update(th.tensor([[1.0], [3.0]]))
    >>> round(float(stats.mean[0]), 3), round(float(stats.var[0]), 3)
    (2.0, 1.0)

    :param shape: shape of one sample.
    :param epsilon: initial pseudo-count (as SB3's ``RunningMeanStd``).
    """

    mean: th.Tensor
    var: th.Tensor
    count: th.Tensor

    def __init__(self, shape: tuple[int, ...] = (), epsilon: float = 1e-4) -> None:
        super().__init__()
        self.register_buffer("mean", th.zeros(shape, dtype=th.float64))
        self.register_buffer("var", th.ones(shape, dtype=th.float64))
        self.register_buffer("count", th.tensor(epsilon, dtype=th.float64))

    @th.no_grad()
    def update(self, x: th.Tensor) -> None:
        """Add a batch ``x`` of shape ``(n, *shape)``."""
        x = x.detach().to(th.float64)
        batch_mean = x.mean(dim=0)
        batch_var = x.var(dim=0, unbiased=False)
        batch_count = x.shape[0]
        delta = batch_mean - self.mean
        total = self.count + batch_count
        new_mean = self.mean + delta * batch_count / total
        m2 = self.var * self.count + batch_var * batch_count
        m2 = m2 + delta.square() * self.count * batch_count / total
        self.mean.copy_(new_mean)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def normalize(self, x: th.Tensor, eps: float = 1e-8) -> th.Tensor:
        """``(x − mean) / sqrt(var + eps)`` in ``x``'s dtype."""
        mean = self.mean.to(x.dtype)
        std = th.sqrt(self.var + eps).to(x.dtype)
        return (x - mean) / std

    def scale(self, x: th.Tensor, eps: float = 1e-8) -> th.Tensor:
        """``x / sqrt(var + eps)`` in ``x``'s dtype (no mean subtracted)."""
        return x / th.sqrt(self.var + eps).to(x.dtype)


class RND(nn.Module):
    """Target, predictor, normalizers and predictor optimizer of online RND.

    :param obs_dim: ``|S|``, the size of a (flattened) state.
    :param hidden_dim: units per hidden layer (paper: 256).
    :param output_dim: size of the embedding (paper: 256).
    :param target_layers: hidden layers of the fixed target (paper: 2).
    :param predictor_layers: hidden layers of the predictor (paper: 4).
    :param learning_rate: Adam step size of the predictor (paper: 3e-4).
    :param update_proportion: ``p^upd``, the Bernoulli mask probability (paper: 0.25).
    :param reward_normalization: ``"mean_std"`` (the paper's text) or ``"std"`` (the authors'
        code: divided by the running standard deviation only).
    :param obs_warmup_steps: gradient steps at the start that only update the state statistics
        (authors: 50).
    """

    warmup_done: th.Tensor

    def __init__(
        self,
        obs_dim: int,
        hidden_dim: int = 256,
        output_dim: int = 256,
        target_layers: int = 2,
        predictor_layers: int = 4,
        learning_rate: float = 3e-4,
        update_proportion: float = 0.25,
        reward_normalization: str = "mean_std",
        obs_warmup_steps: int = 0,
    ) -> None:
        super().__init__()
        self.obs_dim = obs_dim
        self.update_proportion = float(update_proportion)
        self.reward_normalization = reward_normalization
        self.obs_warmup_steps = int(obs_warmup_steps)
        self.register_buffer("warmup_done", th.tensor(0, dtype=th.int64))  # saved with the nets
        self.target = nn.Sequential(
            *create_mlp(obs_dim, output_dim, [hidden_dim] * target_layers, nn.ReLU)
        )
        self.predictor = nn.Sequential(
            *create_mlp(obs_dim, output_dim, [hidden_dim] * predictor_layers, nn.ReLU)
        )
        self.target.requires_grad_(False)  # f̄ stays fixed for the whole run
        self.obs_stats = RunningMeanStd((obs_dim,))
        self.reward_stats = RunningMeanStd(())
        self.optimizer = th.optim.Adam(self.predictor.parameters(), lr=learning_rate)
        # diagnostics of the last batch (not state: recomputed every batch)
        self.last_update_fraction = 0.0
        self.last_loss = 0.0

    def _load_from_state_dict(
        self, state_dict: Any, prefix: str, *args: Any, **kwargs: Any
    ) -> None:
        # a model saved before the warm-up counter existed had no warm-up: count it as done
        state_dict.setdefault(f"{prefix}warmup_done", th.tensor(self.obs_warmup_steps))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def raw_intrinsic_reward(self, obs: th.Tensor) -> th.Tensor:
        """``½‖f_ψ(s) − f̄(s)‖²`` of normalized states, shape ``(batch, 1)``, no gradient."""
        with th.no_grad():
            x = self.obs_stats.normalize(obs.reshape(obs.shape[0], -1).float())
            return 0.5 * (self.predictor(x) - self.target(x)).square().sum(dim=1, keepdim=True)

    def intrinsic_reward(self, obs: th.Tensor, update_stats: bool = True) -> th.Tensor:
        """Normalized intrinsic reward of a batch of states, shape ``(batch, 1)``.

        :param obs: the batch's states ``sᵢ``.
        :param update_stats: add the batch to the running statistics first (training does).
        """
        if update_stats:
            self.obs_stats.update(obs.reshape(obs.shape[0], -1))
        r_int = self.raw_intrinsic_reward(obs)
        if update_stats:
            self.reward_stats.update(r_int.reshape(-1))
        if self.reward_normalization == "std":
            return self.reward_stats.scale(r_int)
        return self.reward_stats.normalize(r_int)

    def warm_up(self, obs: th.Tensor) -> bool:
        """During the first ``obs_warmup_steps`` batches: add ``obs`` to the state statistics
        and return ``True`` (the batch gets no intrinsic reward and the predictor no step)."""
        if int(self.warmup_done) >= self.obs_warmup_steps:
            return False
        self.obs_stats.update(obs.reshape(obs.shape[0], -1))
        self.warmup_done += 1
        return True

    def predictor_loss(self, next_obs: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """``Σ mᵢ·‖f_ψ(s′ᵢ) − f̄(s′ᵢ)‖²/|S| / max(Σ mᵢ, 1)`` (appendix A.1, J(ψ)).

        The networks see only the samples with ``mᵢ ≠ 0`` (about ``p^upd`` of the batch): the
        others add nothing to the loss or its gradient, and skipping them saves three quarters
        of the predictor's forward and backward passes (the authors' code, after CleanRL's
        PPO-RND, runs the whole batch and multiplies by the mask: the same loss and gradient, up
        to the order of floating-point sums).
        """
        mask = mask.reshape(-1)
        weights = mask.to(th.float32)
        kept = mask != 0
        rows = next_obs.reshape(next_obs.shape[0], -1)[kept]
        x = self.obs_stats.normalize(rows.float())
        with th.no_grad():
            target = self.target(x)
        per_sample = (self.predictor(x) - target).square().sum(dim=1) / self.obs_dim
        return (weights[kept] * per_sample).sum() / weights.sum().clamp_min(1.0)

    def train_step(self, next_obs: th.Tensor) -> float:
        """One Adam step of the predictor on a Bernoulli(p^upd) mask of the batch; the loss."""
        mask = th.rand(next_obs.shape[0], device=next_obs.device) < self.update_proportion
        loss = self.predictor_loss(next_obs, mask)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.last_update_fraction = float(mask.float().mean())
        self.last_loss = float(loss.detach())
        return self.last_loss
