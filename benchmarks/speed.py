"""Steps per second of ContinuingSAC against SB3's SAC, with the same hyper-parameters.

    python benchmarks/speed.py [--steps 1000] [--repeats 3] [--device cpu|cuda] [--threads N]
        [--envs ContinuingReacher-noreset ContinuingHumanoid-noreset]

For each task both algorithms get the same settings (MlpPolicy 256×256, batch 256, one update
per environment step, ``learning_starts`` small, same seed); after a warm-up the two are timed
in turns, A B A B, ``--repeats`` times for ``--steps`` steps each, so that drifts of a shared
machine hit both alike. ContinuingSAC runs with its defaults (``fast_update=True``, the compact
replay buffer). Prints a table (median wall-clock steps/s of each, their ratio, the ratio of
each turn, the ratio of process CPU time, which other processes on a shared machine do not
inflate; threads, torch version, CPU) and, last, ``speedup_min=<the smaller wall-clock ratio
over the tasks>``.

With SBX (the JAX Stable-Baselines, ``pip install -e .[bench]``) installed, its SAC is timed
in the same turns with the same settings (A B C A B C) and added as a third column, with its
ratio to SB3's SAC: the peer a speed-minded user would pick instead. JAX runs on the CPU with
XLA's own threads (``--threads`` sets torch's only).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch as th
from _common import check_tasks
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_continuing import ContinuingSAC, make_env

DEFAULT_ENVS = ("ContinuingReacher-noreset", "ContinuingHumanoid-noreset")


def cpu_model() -> str:
    """The CPU's model name from ``/proc/cpuinfo`` (or the platform's processor string)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def hyperparameters(args: argparse.Namespace) -> dict[str, Any]:
    """The settings shared by both algorithms."""
    return dict(
        learning_rate=3e-4,
        buffer_size=args.buffer_size,
        learning_starts=args.learning_starts,
        batch_size=256,
        tau=0.005,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs=dict(net_arch=[256, 256]),
        device=args.device,
        seed=args.seed,
        verbose=0,
    )


def time_learn(model: BaseAlgorithm, steps: int) -> tuple[float, float]:
    """Wall-clock and process-CPU seconds of ``model.learn(steps)``, continuing where the last
    call stopped."""
    if model.device.type == "cuda":
        th.cuda.synchronize()
    start, start_cpu = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    if model.device.type == "cuda":
        th.cuda.synchronize()
    return time.perf_counter() - start, time.process_time() - start_cpu


def sbx_sac() -> type[BaseAlgorithm] | None:
    """SBX's SAC where SBX is installed (the ``bench`` extra), else None."""
    try:
        from sbx import SAC as SBXSAC
    except ImportError:
        return None
    return SBXSAC


def bench_env(env_id: str, args: argparse.Namespace) -> dict[str, Any]:
    """Steps per second of SAC, ContinuingSAC (and SBX's SAC) on ``env_id``, timed in turns."""
    kwargs = hyperparameters(args)
    models: dict[str, BaseAlgorithm] = {
        "SAC": SAC("MlpPolicy", make_env(env_id), **kwargs),
        "ContinuingSAC": ContinuingSAC("MlpPolicy", make_env(env_id), **kwargs),
    }
    sbx = None if args.no_sbx else sbx_sac()
    if sbx is not None:
        models["SBX"] = sbx("MlpPolicy", make_env(env_id), **{**kwargs, "device": "cpu"})
    for model in models.values():  # warm-up: collection, the first updates, allocations
        model.learn(args.learning_starts + args.warmup)
    rates: dict[str, list[float]] = {name: [] for name in models}
    cpu_rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.repeats):
        for name, model in models.items():
            wall, cpu = time_learn(model, args.steps)
            rates[name].append(args.steps / wall)
            cpu_rates[name].append(args.steps / cpu)
    sac, cont = (float(np.median(rates[n])) for n in ("SAC", "ContinuingSAC"))
    sac_cpu, cont_cpu = (float(np.median(cpu_rates[n])) for n in ("SAC", "ContinuingSAC"))
    pair_ratios = [c / s for s, c in zip(rates["SAC"], rates["ContinuingSAC"], strict=True)]
    sbx_rate = float(np.median(rates["SBX"])) if "SBX" in rates else None
    return dict(
        env=env_id,
        sac=sac,
        continuing=cont,
        ratio=cont / sac,
        cpu_ratio=cont_cpu / sac_cpu,
        pair_ratios=pair_ratios,
        rates=rates,
        sbx=sbx_rate,
        sbx_ratio=None if sbx_rate is None else sbx_rate / sac,
    )


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=1000, help="timed steps per repeat")
    parser.add_argument("--repeats", type=int, default=3, help="A B turns per task")
    parser.add_argument("--warmup", type=int, default=200, help="untimed steps after learning")
    parser.add_argument("--learning-starts", type=int, default=100)
    parser.add_argument("--buffer-size", type=int, default=1_000_000)
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch intra-op threads (default: torch's own: OMP_NUM_THREADS or all cores)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS))
    parser.add_argument("--no-sbx", action="store_true", help="leave SBX's SAC out")
    args = parser.parse_args(argv)
    check_tasks(parser, args.envs)
    for name in ("steps", "repeats", "threads"):
        if getattr(args, name) is not None and getattr(args, name) <= 0:
            parser.error(f"--{name} must be positive, got {getattr(args, name)}")
    if args.device == "cuda" and not th.cuda.is_available():
        parser.error("--device cuda: no CUDA device is available")
    return args


def main(argv: list[str] | None = None) -> float:
    args = parse_args(argv)
    if args.threads is not None:
        th.set_num_threads(args.threads)
    results = [bench_env(env_id, args) for env_id in args.envs]
    device = th.cuda.get_device_name() if args.device == "cuda" else cpu_model()
    turns = "A B C" if any(r["sbx"] is not None for r in results) else "A B"
    print(
        f"torch {th.__version__} | threads {th.get_num_threads()} | device {args.device} "
        f"({device}) | cores {os.cpu_count()} | {args.repeats}x{args.steps} timed steps, "
        f"{turns} alternated after {args.learning_starts}+{args.warmup} warm-up steps"
    )
    with_sbx = any(r["sbx"] is not None for r in results)
    sbx_head = " SBX SAC steps/s | SBX ratio |" if with_sbx else ""
    print(
        f"| {'task':28s} | SAC steps/s | ContinuingSAC steps/s | ratio | ratio per turn "
        f"| ratio of CPU time |{sbx_head}"
    )
    print(
        f"| {'-' * 28} | ---: | ---: | ---: | --- | ---: |" + (" ---: | ---: |" if with_sbx else "")
    )
    for r in results:
        turns = ", ".join(f"{x:.2f}" for x in r["pair_ratios"])
        sbx_cells = f" {r['sbx']:.1f} | {r['sbx_ratio']:.2f} |" if with_sbx else ""
        print(
            f"| {r['env']:28s} | {r['sac']:.1f} | {r['continuing']:.1f} | {r['ratio']:.2f} "
            f"| {turns} | {r['cpu_ratio']:.2f} |{sbx_cells}"
        )
    speedup_min = min(r["ratio"] for r in results)
    print(f"speedup_min={speedup_min:.3f}")
    return speedup_min


if __name__ == "__main__":
    main()
