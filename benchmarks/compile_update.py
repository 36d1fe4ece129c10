"""Experiment (dropped idea): SAC's whole update with its three losses compiled by
``torch.compile`` (inductor, CPU), against the same update run eagerly.

    python benchmarks/compile_update.py [--env ContinuingReacher-noreset] [--threads N]
        [--updates 60] [--repeats 3]

One gradient step of continuing SAC on a fixed batch, written with plain functions on the
networks' weights: the target ``y = r − R̄ + γ·(min_j Q̄_j(s′, a′) − α·log π(a′|s′))``, the
critics' loss ``½·Σ_j MSE(Q_j(s, a), y)`` and the actor's loss
``E[α·log π(a|s) − min_j Q_j(s, a)]`` (critic weights detached), with fused Adam steps, the
temperature step and the Polyak update between them. The script
times the eager step and the step whose three loss functions go through ``torch.compile``
(``dynamic=False``; the backward passes through AOTAutograd), in turns, and prints the
milliseconds per update of each, the compile time, and the largest parameter difference
between the two after one step from the same state (compiled kernels may sum in another order).
The result on the development machine is in ``benchmarks.md`` ("What was tried and dropped").
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch as th
import torch.nn.functional as F
from _common import build, parse_task_args, positive_int, task_parser
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN

from sb3_continuing import ContinuingSAC
from sb3_continuing.sac.fast_update import functional_actor, functional_critic

LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def mlp(x: th.Tensor, weights: list[th.Tensor]) -> th.Tensor:
    """``Linear, ReLU, …, Linear`` on ``weights = [W_1, b_1, …, W_n, b_n]``."""
    n = len(weights) // 2
    for i in range(n):
        x = F.linear(x, weights[2 * i], weights[2 * i + 1])
        if i < n - 1:
            x = th.relu(x)
    return x


def sample(obs: th.Tensor, actor_w: list[th.Tensor], noise: th.Tensor, epsilon: float):
    """SAC's squashed Gaussian: ``a = tanh(μ + σ·ε)`` and ``log π(a|s)``."""
    h = obs
    for i in range(len(actor_w) // 2 - 2):
        h = th.relu(F.linear(h, actor_w[2 * i], actor_w[2 * i + 1]))
    mean = F.linear(h, actor_w[-4], actor_w[-3])
    log_std = th.clamp(F.linear(h, actor_w[-2], actor_w[-1]), LOG_STD_MIN, LOG_STD_MAX)
    std = th.ones_like(mean) * log_std.exp()
    gaussian = mean + noise * std
    actions = th.tanh(gaussian)
    log_prob = (-((gaussian - mean) ** 2) / (2 * std**2) - std.log() - LOG_SQRT_2PI).sum(dim=1)
    return actions, log_prob - th.sum(th.log(1 - actions**2 + epsilon), dim=1)


def target_fn(next_obs, rewards, noise, actor_w, t1, t2, ent_coef, r_bar, gamma: float):
    actions, log_prob = sample(next_obs, actor_w, noise, 1e-6)
    x = th.cat([next_obs, actions], dim=1)
    q = th.min(mlp(x, t1), mlp(x, t2))
    return rewards - r_bar + gamma * (q - ent_coef * log_prob.reshape(-1, 1))


def critic_loss_fn(obs, actions, y, q1, q2):
    x = th.cat([obs, actions], dim=1)
    return 0.5 * (F.mse_loss(mlp(x, q1), y) + F.mse_loss(mlp(x, q2), y))


def actor_loss_fn(obs, noise, actor_w, q1, q2, ent_coef):
    actions, log_prob = sample(obs, actor_w, noise, 1e-6)
    x = th.cat([obs, actions], dim=1)
    q = th.min(mlp(x, [w.detach() for w in q1]), mlp(x, [w.detach() for w in q2]))
    return (ent_coef * log_prob.reshape(-1, 1) - q).mean(), log_prob


def _weights(layers: list[th.nn.Linear]) -> list[th.Tensor]:
    return [t for layer in layers for t in (layer.weight, layer.bias)]


class Update:
    """One gradient step of ``model`` on plain functions, eager or compiled."""

    def __init__(self, model: ContinuingSAC, compiled: bool) -> None:
        self.model = model
        actor_layers = functional_actor(model.actor)
        critic_nets = functional_critic(model.critic)
        target_nets = functional_critic(model.critic_target)
        assert actor_layers is not None
        assert critic_nets is not None
        assert target_nets is not None
        hidden, mu, log_std = actor_layers
        self.actor_w = _weights([*hidden, mu, log_std])
        self.q = [_weights(net) for net in critic_nets]
        self.t = [_weights(net) for net in target_nets]
        wrap: Callable[[Any], Any] = (
            (lambda f: th.compile(f, dynamic=False)) if compiled else (lambda f: f)
        )
        self.target, self.critic_loss, self.actor_loss = (
            wrap(target_fn),
            wrap(critic_loss_fn),
            wrap(actor_loss_fn),
        )

    def __call__(self, batch: Any) -> None:
        m = self.model
        assert m.log_ent_coef is not None
        assert m.ent_coef_optimizer is not None
        noise, noise_next = th.randn(batch.actions.shape), th.randn(batch.actions.shape)
        ent_coef = th.exp(m.log_ent_coef.detach())
        with th.no_grad():
            y = self.target(
                batch.next_observations, batch.rewards, noise_next, self.actor_w, *self.t,
                ent_coef, th.tensor(m.r_bar), m.gamma,
            )  # fmt: skip
        critic_loss = self.critic_loss(batch.observations, batch.actions, y, *self.q)
        m.critic.optimizer.zero_grad()
        critic_loss.backward()
        m.critic.optimizer.step()
        actor_loss, log_prob = self.actor_loss(
            batch.observations, noise, self.actor_w, *self.q, ent_coef
        )
        target_entropy = float(m.target_entropy)
        ent_loss = -(m.log_ent_coef * (log_prob.detach().reshape(-1, 1) + target_entropy)).mean()
        m.ent_coef_optimizer.zero_grad()
        ent_loss.backward()
        m.ent_coef_optimizer.step()
        m.actor.optimizer.zero_grad()
        actor_loss.backward()
        m.actor.optimizer.step()
        m._update_targets()


def ms_per_update(step: Callable[[], None], updates: int) -> float:
    for _ in range(3):
        step()
    start = time.perf_counter()
    for _ in range(updates):
        step()
    return 1e3 * (time.perf_counter() - start) / updates


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = task_parser(__doc__)
    parser.add_argument("--updates", type=positive_int, default=60)
    parser.add_argument("--repeats", type=positive_int, default=3)
    args = parse_task_args(parser, argv)
    eager_model, compiled_model = (
        build(args.env, warm=True),
        build(args.env, warm=True),
    )  # same seed, same state
    batch = eager_model.replay_buffer.sample(256)  # type: ignore[union-attr]
    eager, compiled = Update(eager_model, False), Update(compiled_model, True)
    th.manual_seed(1)
    eager(batch)
    th.manual_seed(1)
    start = time.perf_counter()
    compiled(batch)  # the first call compiles
    compile_s = time.perf_counter() - start
    a, b = eager_model.policy.state_dict(), compiled_model.policy.state_dict()
    diff = max(float((a[k] - b[k]).abs().max()) for k in a)
    runs: dict[str, list[float]] = {"eager": [], "torch.compile": []}
    for _ in range(args.repeats):
        runs["eager"].append(ms_per_update(lambda: eager(batch), args.updates))
        runs["torch.compile"].append(ms_per_update(lambda: compiled(batch), args.updates))
    medians = {k: float(np.median(v)) for k, v in runs.items()}
    print(
        f"env={args.env} torch={th.__version__} threads={th.get_num_threads()} "
        f"updates={args.updates} compile_s={compile_s:.1f}"
    )
    print("| update | ms per update (wall, median of turns) | turns |")
    print("| --- | ---: | --- |")
    for name, values in runs.items():
        print(f"| {name} | {medians[name]:.2f} | {', '.join(f'{v:.2f}' for v in values)} |")
    print(f"max_parameter_difference={diff:.3g}")
    return medians


if __name__ == "__main__":
    main()
