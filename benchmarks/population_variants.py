"""The population's update against two other ways of computing it, timed in one process.

    python benchmarks/population_variants.py [--env ContinuingReacher-noreset] [--agents 1 4 8]
        [--rounds 7] [--updates N] [--threads 2]

For each K of ``--agents``, two populations of the same seeds (filled as far as
``learning_starts`` + 50 steps) take their updates in turns, ``--rounds`` times ``--updates``
updates each (default ``max(8, 64 // K)``, after two untimed ones), as

- ``committed``: the update as it is: each product oriented by
  :func:`~sb3_continuing.population.stacked_update.stacked_linear` (a narrow result, at most 16
  columns and fewer than its rows, computed transposed as ``(Bᵀ·Aᵀ)ᵀ``: the heads' outputs and
  weight gradients, the action-gradient through the critics' first layers; an inner dimension of
  1, the heads' input gradients, as a broadcast product);
- ``one torch.baddbmm per layer``: the same population with every layer's forward one
  ``torch.baddbmm`` and its backward autograd's two ``torch.bmm`` (the update before; at
  K = 1 the same as committed, which keeps ``torch.baddbmm`` for a population of one);
- ``twin critics as one [2K] stack``: the other population, its two Q-networks of every agent
  one stacked network of 2K (input repeated, outputs split): half the critics' operations at
  twice their size.

It prints milliseconds per agent-update (the median and the best of the rounds) and each
variant's median ÷ the committed median (above 1: slower than committed), and last
``max_relative_difference=<the largest difference of the oriented products' values and
gradients from torch.baddbmm's, over the update's layer shapes, relative to the largest
value>`` (float32 rounding: the same function).
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import time
from collections.abc import Callable, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")

import torch as th
from _common import check_tasks, positive_int
from population import SETTINGS, cpu_model, matmul_gflops

from sb3_continuing import ContinuingSACPopulation, make_env
from sb3_continuing.population import stacked_update
from sb3_continuing.population.stacked_update import StackedNet, StackedSAC, make_optimizer

VARIANTS = ("committed", "one torch.baddbmm per layer", "twin critics as one [2K] stack")


def baddbmm_linear(x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
    """Every layer as one ``torch.baddbmm`` (the update before its products were oriented)."""
    return th.baddbmm(bias, x, weight)


def orientation_difference(k: int, batch: int, shapes: list[tuple[int, int]]) -> float:
    """The largest difference between
    :func:`~sb3_continuing.population.stacked_update.stacked_linear` and
    :func:`baddbmm_linear` (values and the three gradients, each relative to its largest value)
    on random ``[k, batch, in] @ [k, in, out]`` layers."""
    generator = th.Generator().manual_seed(0)
    worst = 0.0
    for n_in, n_out in shapes:
        x, w, b = (
            th.randn(shape, generator=generator).requires_grad_(True)
            for shape in ((k, batch, n_in), (k, n_in, n_out), (k, 1, n_out))
        )
        grad = th.randn((k, batch, n_out), generator=generator)
        outs = []
        for linear in (stacked_update.stacked_linear, baddbmm_linear):
            y = linear(x, w, b)
            outs.append([y.detach(), *th.autograd.grad(y, (x, w, b), grad)])
        pairs = zip(*outs, strict=True)
        worst = max(worst, *(((p - q).abs().max() / q.abs().max()).item() for p, q in pairs))
    return worst


def _merge(nets: list[StackedNet]) -> StackedNet:
    """Stacked networks of K agents each as one of ``len(nets)·K`` (net-major)."""
    layers = []
    for parts in zip(*(net.layers for net in nets), strict=True):
        kind, tensors, options = parts[0]
        merged = [th.cat([p[1][i].detach() for p in parts]) for i in range(len(tensors))]
        layers.append((kind, [t.contiguous() for t in merged], options))
    return StackedNet(layers)


def twin_stack(population: ContinuingSACPopulation) -> None:
    """Make the population's critics (and targets) one stacked network of 2K (for timing
    only: the population's other methods no longer apply)."""
    s: StackedSAC = population.stacked
    critics, targets = _merge(s.critics), _merge(s.critic_targets)
    for t in critics.parameters():
        t.requires_grad_(True)
    s.critics, s.critic_targets = [critics], [targets]
    s.critic_params, s.target_params = critics.parameters(), targets.parameters()
    rates = th.full((2 * s.n_agents,), float(population.agents[0].critic_lr_schedule(1)))
    s.critic_optimizer = make_optimizer(s.critic_params, rates, per_agent=False)

    def q_values(
        nets: Sequence[StackedNet], obs: th.Tensor, actions: th.Tensor, detached: bool
    ) -> list[th.Tensor]:
        x = th.cat([obs, actions], dim=-1)
        k, batch, width = x.shape
        out = nets[0](x.expand(2, k, batch, width).reshape(2 * k, batch, width), detached)
        return list(out.view(2, k, batch, -1).unbind(0))

    s.q_values = q_values  # type: ignore[method-assign,assignment]


def time_variants(args: argparse.Namespace, k: int) -> dict[str, list[float]]:
    """ms per agent-update of each variant, one value per round (the variants in turns)."""

    def make() -> ContinuingSACPopulation:
        population = ContinuingSACPopulation(
            "MlpPolicy", args.env, seeds=list(range(k)), log_interval_steps=10**9, **SETTINGS
        )
        population.learn(SETTINGS["learning_starts"] + 50)
        return population

    committed, twin = make(), make()
    twin_stack(twin)
    runs: dict[str, tuple[ContinuingSACPopulation, Callable[..., th.Tensor]]] = {
        VARIANTS[0]: (committed, stacked_update.stacked_linear),
        VARIANTS[1]: (committed, baddbmm_linear),
        VARIANTS[2]: (twin, stacked_update.stacked_linear),
    }
    updates = args.updates or max(8, 64 // k)
    times: dict[str, list[float]] = {name: [] for name in runs}
    original = stacked_update.stacked_linear
    try:
        for _ in range(args.rounds):
            for name, (population, linear) in runs.items():
                stacked_update.stacked_linear = linear
                for _ in range(2):
                    population._train_step()
                start = time.perf_counter()
                for _ in range(updates):
                    population._train_step()
                times[name].append((time.perf_counter() - start) / updates * 1000 / k)
    finally:
        stacked_update.stacked_linear = original
    return times


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="ContinuingReacher-noreset")
    parser.add_argument("--agents", type=positive_int, nargs="+", default=[1, 4, 8])
    parser.add_argument("--rounds", type=positive_int, default=7)
    parser.add_argument("--updates", type=positive_int, default=None)
    parser.add_argument("--threads", type=positive_int, default=2)
    args = parser.parse_args(argv)
    check_tasks(parser, [args.env])
    return args


def main(argv: list[str] | None = None) -> dict[int, dict[str, float]]:
    """Print the table; return each K's median ratios (variant ÷ committed)."""
    args = parse_args(argv)
    th.set_num_threads(args.threads)
    print(
        f"torch {th.__version__} | cpu: {cpu_model()} | cores {os.cpu_count()} | threads "
        f"{args.threads} | 256x256x256 float32 product {matmul_gflops(args.threads):.1f} GFLOP/s"
        f" | {args.env} | {args.rounds} rounds, the variants in turns"
    )
    print("| K | update | ms per agent-update (median) | best | ÷ committed |")
    print("| ---: | --- | ---: | ---: | ---: |")
    ratios: dict[int, dict[str, float]] = {}
    for k in args.agents:
        times = time_variants(args, k)
        base = statistics.median(times[VARIANTS[0]])
        ratios[k] = {}
        for name, values in times.items():
            ratios[k][name] = statistics.median(values) / base
            print(
                f"| {k} | {name} | {statistics.median(values):.2f} | {min(values):.2f} | "
                f"{ratios[k][name]:.3f} |",
                flush=True,
            )
    env = make_env(args.env)
    obs_dim = int(env.observation_space.shape[0])  # type: ignore[index]
    act_dim = int(env.action_space.shape[0])  # type: ignore[index]
    env.close()
    hidden = SETTINGS["policy_kwargs"]["net_arch"]
    shapes = [(obs_dim, hidden[0]), (obs_dim + act_dim, hidden[0]), (hidden[-1], 1)]
    shapes += [(hidden[-1], act_dim), *itertools.pairwise(hidden)]
    worst = orientation_difference(2, SETTINGS["batch_size"], shapes)
    print(f"max_relative_difference={worst:.2e}")
    return ratios


if __name__ == "__main__":
    main()
