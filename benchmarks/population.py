"""Agent-steps per second of a ContinuingSACPopulation against SB3's SAC, on one machine.

    python benchmarks/population.py [--env ContinuingReacher-noreset] [--agents 1 2 4 8 16]
        [--steps 200] [--sb3-steps 600] [--threads 2] [--turns 1] [--device cpu|cuda]

All runs use the same settings (MlpPolicy 256×256, batch 256, one update per step, buffer
1e5, ``learning_starts`` 100, then ``--warmup`` untimed steps). In the same run it measures

- SB3's SAC as one process on ``--threads`` threads, and as ``--threads`` one-thread
  processes side by side (their steps per second added up); the better of the two is the
  **baseline** (what a sweep of single runs gets from the machine);
- the population for each K of ``--agents`` (one process, ``--threads`` threads): agent-steps
  per second (K × population steps per second, collection and update), and the update alone
  (agent-updates per second);
- the machine's float32 256×256×256 matrix product on ``--threads`` threads (GFLOP/s), the
  FLOPs of one agent's update, and ``floor_fraction``: agent-updates per second at K = 8
  divided by what that product speed allows for the update's FLOPs.

With ``--threads`` above 1 on the CPU it also runs ``--threads`` one-thread populations of
K = 8 side by side (a sweep's ``--n-jobs 2 --agents-per-process 8``), their agent-steps per
second added up. The last line is ``aggregate_speedup=<agent-steps/s at K=8 per process, the
better of the two arrangements, ÷ baseline>``, as the baseline is the better SB3 arrangement.
On a shared machine whose speed drifts within minutes, ``--turns N`` then times the better SB3
arrangement and the better population arrangement again, one after the other, N times, and
``aggregate_speedup`` is the median of the N ratios (each turn prints its own). With
``--device cuda`` the population, SB3's SAC and the matrix product run on the GPU (named in
the first line; the update timings wait for the GPU), e.g. ``--agents 1 8 16 32 64``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import itertools

import numpy as np
import torch as th
from _common import check_tasks, positive_int

from sb3_continuing import ContinuingSACPopulation, make_env

SETTINGS: dict[str, Any] = dict(
    learning_rate=3e-4,
    buffer_size=100_000,
    learning_starts=100,
    batch_size=256,
    tau=0.005,
    gamma=0.99,
    policy_kwargs=dict(net_arch=[256, 256]),
    device="cpu",
    verbose=0,
)


def cpu_model() -> str:
    """The CPU's model name from ``/proc/cpuinfo``."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def device_name(device: str) -> str:
    """The CPU's model name, or the GPU's for ``cuda``."""
    return th.cuda.get_device_name() if device == "cuda" else cpu_model()


def _sync(device: str) -> None:
    if device == "cuda":
        th.cuda.synchronize()


def matmul_gflops(threads: int, repeats: int = 300, device: str = "cpu") -> float:
    """GFLOP/s of a float32 256×256×256 product on ``threads`` threads or the GPU (best of 3)."""
    before = th.get_num_threads()
    th.set_num_threads(threads)
    a, b = th.randn(256, 256, device=device), th.randn(256, 256, device=device)
    best = float("inf")
    for _ in range(3):
        for _ in range(20):
            a @ b
        _sync(device)
        start = time.perf_counter()
        for _ in range(repeats):
            a @ b
        _sync(device)
        best = min(best, (time.perf_counter() - start) / repeats)
    th.set_num_threads(before)
    return 2 * 256**3 / best / 1e9


def update_flops(obs_dim: int, action_dim: int, hidden: list[int], batch: int) -> float:
    """Multiply-add FLOPs of one SAC update (fast path): the actor forward on s and s′ and its
    backward (weights and inputs, 2×), the twin critics' target forward, their forward and
    backward on (s, a) (2×), and the actor loss's critic forward and input backward (1×)."""

    def forward(sizes: list[int]) -> float:
        return sum(2.0 * batch * i * o for i, o in itertools.pairwise(sizes))

    actor = forward([obs_dim, *hidden, 2 * action_dim])
    critic = 2 * forward([obs_dim + action_dim, *hidden, 1])
    return actor * (1 + 1 + 2) + critic * (1 + 1 + 2 + 1 + 1)


def sb3_worker(env_id: str, steps: int, warmup: int, threads: int, seed: int) -> float:
    """Steps per second of SB3's SAC in this process (``threads`` torch threads)."""
    from stable_baselines3 import SAC

    th.set_num_threads(threads)
    model = SAC("MlpPolicy", make_env(env_id), seed=seed, **SETTINGS)
    model.learn(SETTINGS["learning_starts"] + warmup)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def side_by_side(
    args: argparse.Namespace, worker: list[str], budget: list[str], n: int, threads: int, key: str
) -> float:
    """Run ``n`` copies of this script as ``worker`` (``--sb3-worker T`` or
    ``--population-worker K``) side by side on ``threads`` threads each, seeds 0..n-1; the sum
    of what each printed under ``key``."""
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    command = [sys.executable, os.path.abspath(__file__), "--env", args.env, *budget]
    command += ["--warmup", str(args.warmup), "--learning-starts", str(args.learning_starts)]
    command += ["--device", args.device, *worker]
    workers = [
        subprocess.Popen(
            [*command, "--seed", str(seed)], env=env, stdout=subprocess.PIPE, text=True
        )
        for seed in range(n)
    ]
    rates = []
    for process in workers:
        out, _ = process.communicate()
        if process.returncode != 0:
            raise RuntimeError(f"{worker[0]} process failed with exit code {process.returncode}")
        rates.append(float(json.loads(out.strip().splitlines()[-1])[key]))
    return float(sum(rates))


def sb3_processes(args: argparse.Namespace, n: int, threads: int) -> float:
    """Steps per second of ``n`` SB3 SAC processes run side by side, added up."""
    worker, budget = ["--sb3-worker", str(threads)], ["--sb3-steps", str(args.sb3_steps)]
    return side_by_side(args, worker, budget, n, threads, "steps_per_s")


def population_processes(args: argparse.Namespace, k: int, n: int) -> float:
    """Agent-steps per second of ``n`` one-thread populations of ``k`` side by side, added up
    (a sweep's ``--n-jobs n --agents-per-process k``)."""
    worker, budget = ["--population-worker", str(k)], ["--steps", str(args.steps)]
    return side_by_side(args, worker, budget, n, 1, "agent_steps")


def bench_population(args: argparse.Namespace, k: int, seed: int = 0) -> dict[str, float]:
    """Agent-steps per second (collection and update) and agent-updates per second (update
    alone) of a population of ``k``."""
    seeds = list(range(seed * k, (seed + 1) * k))
    population = ContinuingSACPopulation(
        "MlpPolicy", args.env, seeds=seeds, log_interval_steps=10**9, **SETTINGS
    )
    population.learn(SETTINGS["learning_starts"] + args.warmup)
    start = time.perf_counter()
    population.learn(args.steps, reset_num_timesteps=False)
    steps_s = args.steps / (time.perf_counter() - start)
    updates = max(args.steps // 2, 1)
    _sync(args.device)
    start = time.perf_counter()
    for _ in range(updates):
        population._train_step()
    _sync(args.device)
    update_s = updates / (time.perf_counter() - start)
    return dict(agent_steps=k * steps_s, agent_updates=k * update_s, ms=1000 / update_s)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="ContinuingReacher-noreset")
    parser.add_argument("--agents", type=positive_int, nargs="+", default=[1, 2, 4, 8, 16])
    parser.add_argument("--steps", type=positive_int, default=200, help="timed population steps")
    parser.add_argument("--sb3-steps", type=positive_int, default=600, help="timed SB3 steps")
    parser.add_argument("--warmup", type=positive_int, default=50, help="untimed updates")
    parser.add_argument("--learning-starts", type=positive_int, default=100)
    parser.add_argument("--threads", type=positive_int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--turns",
        type=positive_int,
        default=1,
        help="after the table, time the better SB3 and population arrangements again in N "
        "turns; aggregate_speedup is then the median of their ratios",
    )
    parser.add_argument(
        "--device", default="cpu", choices=["cpu", "cuda"], help="where the networks train"
    )
    parser.add_argument("--sb3-worker", type=positive_int, default=None, help=argparse.SUPPRESS)
    parser.add_argument(
        "--population-worker", type=positive_int, default=None, help=argparse.SUPPRESS
    )
    args = parser.parse_args(argv)
    check_tasks(parser, [args.env])
    if args.device == "cuda" and not th.cuda.is_available():
        parser.error("--device cuda: no CUDA device here (torch.cuda.is_available() is False)")
    SETTINGS["learning_starts"] = args.learning_starts
    SETTINGS["device"] = args.device
    return args


def main(argv: list[str] | None = None) -> float:
    args = parse_args(argv)
    if args.sb3_worker is not None:
        rate = sb3_worker(args.env, args.sb3_steps, args.warmup, args.sb3_worker, args.seed)
        print(json.dumps({"steps_per_s": rate}))
        return rate
    if args.population_worker is not None:
        th.set_num_threads(1)
        result = bench_population(args, args.population_worker, seed=args.seed)
        print(json.dumps(result))
        return result["agent_steps"]
    gflops = matmul_gflops(args.threads, device=args.device)
    env = make_env(args.env)
    obs_dim = int(np.prod(env.observation_space.shape))  # type: ignore[arg-type]
    action_dim = int(np.prod(env.action_space.shape))  # type: ignore[arg-type]
    flops = update_flops(obs_dim, action_dim, [256, 256], SETTINGS["batch_size"])
    floor = gflops * 1e9 / flops
    print(
        f"torch {th.__version__} | {args.device}: {device_name(args.device)} | cores "
        f"{os.cpu_count()} | threads {args.threads} | 256x256x256 float32 product "
        f"{gflops:.1f} GFLOP/s | {args.env} | "
        f"update {flops / 1e9:.3f} GFLOP, floor {floor:.0f} agent-updates/s",
        flush=True,
    )
    # rows are printed as they are measured (a long run shows its progress); ratios at the end
    print("| run | agent-steps/s | agent-updates/s (update alone) | ms per update |", flush=True)
    print("| --- | ---: | ---: | ---: |")
    threads = f"{args.threads} thread" + ("s" if args.threads > 1 else "")
    one_process = sb3_processes(args, 1, args.threads)
    print(f"| SB3 SAC, 1 process x {threads} | {one_process:.1f} | | |", flush=True)
    side_by_side = None  # with one thread the two arrangements are the same run
    if args.threads > 1:
        side_by_side = sb3_processes(args, args.threads, 1)
        print(
            f"| SB3 SAC, {args.threads} processes x 1 thread | {side_by_side:.1f} | | |", flush=True
        )
    baseline = max(one_process, side_by_side or 0.0)
    sb3_best = (1, args.threads) if one_process >= (side_by_side or 0.0) else (args.threads, 1)
    th.set_num_threads(args.threads)
    results = {}
    for k in args.agents:
        r = results[k] = bench_population(args, k)
        print(
            f"| population K={k} | {r['agent_steps']:.1f} | {r['agent_updates']:.1f} | "
            f"{r['ms']:.1f} |",
            flush=True,
        )
    reference = 8 if 8 in results else max(results)
    best = results[reference]["agent_steps"]
    spread_best = False
    if args.threads > 1 and args.device == "cpu":  # as for SB3: the better arrangement counts
        spread = population_processes(args, reference, args.threads)
        print(
            f"| population K={reference}, {args.threads} processes x 1 thread "
            f"({args.threads * reference} agents) | {spread:.1f} | | |",
            flush=True,
        )
        spread_best = spread > best
        best = max(best, spread)
    print(f"baseline={baseline:.1f} agent-steps/s (the better SB3 arrangement)")
    print(
        "agent-steps/s ÷ baseline: "
        + ", ".join(f"K={k} {r['agent_steps'] / baseline:.2f}" for k, r in results.items())
    )
    print(f"floor_fraction={results[reference]['agent_updates'] / floor:.3f}")
    speedup = best / baseline
    if args.turns > 1:  # the two better arrangements again, in turns: a drift hits both
        ratios = []
        for _ in range(args.turns):
            sb3_rate = sb3_processes(args, *sb3_best)
            th.set_num_threads(args.threads)
            if spread_best:
                rate = population_processes(args, reference, args.threads)
            else:
                rate = bench_population(args, reference)["agent_steps"]
            ratios.append(rate / sb3_rate)
            print(f"turn {len(ratios)}: {rate:.1f} ÷ {sb3_rate:.1f} = {ratios[-1]:.3f}", flush=True)
        speedup = statistics.median(ratios)
        print(f"aggregate_speedup per turn: {', '.join(f'{r:.3f}' for r in ratios)} (median)")
    print(f"aggregate_speedup={speedup:.3f}")
    return speedup


if __name__ == "__main__":
    main()
