"""The small measurements behind benchmarks.md's "What stands in the way": matrix-product speed,
where one fast update's time goes by operation, Adam's Python overhead, and the cost of
collecting a step without training.

    python benchmarks/update_costs.py [--env ContinuingReacher-noreset] [--threads N]
        [--updates 20] [--collect-steps 1000]

Prints, for the torch thread count in use:

- ``matmul``: milliseconds and GFLOP/s of a float32 256×256 by 256×256 product and of a
  1024×1024 one (median of repeated calls);
- ``profile``: ``--updates`` calls of ``ContinuingSAC.train(1, 256)`` under ``torch.profiler``:
  wall ms per update, operations recorded per update, and the milliseconds per update spent in
  matrix products (``aten::mm``, ``aten::addmm``, self time) against everything else;
- ``adam``: microseconds of the critic optimizer's ``step()`` (fused Adam) against calling its
  kernel ``torch._fused_adam_`` directly on the same tensors;
- ``mode``: microseconds of one switch between training and evaluation mode (``True`` then
  ``False``, halved), SB3's ``SACPolicy.set_training_mode`` against ContinuingSACPolicy's on
  the same policy (three calls per step, two of them switches);
- ``collect``: milliseconds per environment step of SB3's ``SAC`` and of ContinuingSAC with
  training switched off (acting, ``env.step``, storing, logging);
- ``rnd``: milliseconds of RND's predictor step (``RND.train_step``: mask, loss, backward,
  Adam) on its Bernoulli(0.25) quarter of a 256-sample batch, as it trains, against the same
  step on all 256 samples (``update_proportion=1``: what the step cost before it skipped the
  masked-out samples); and of one
  ``ContinuingSAC.train(1, 256)`` with RND (``rnd_coef=1``) against the same update without.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch as th
from _common import build, parse_task_args, positive_int, task_parser
from stable_baselines3 import SAC
from stable_baselines3.sac.policies import SACPolicy
from torch.profiler import ProfilerActivity, profile

from sb3_continuing import ContinuingSAC, make_env

MATMUL_OPS = ("aten::mm", "aten::addmm")


def cpu_info() -> str:
    """Model name and the first ``cpu MHz`` of ``/proc/cpuinfo``."""
    name, mhz = "unknown", "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and name == "unknown":
                    name = value.strip()
                if key.strip() == "cpu MHz" and mhz == "?":
                    mhz = f"{float(value):.0f}"
    except OSError:
        pass
    return f"{name}, {mhz} MHz"


def median_seconds(fn: Callable[[], object], calls: int) -> float:
    for _ in range(max(3, calls // 10)):
        fn()
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def matmul(n: int, calls: int) -> tuple[float, float]:
    """Milliseconds and GFLOP/s of an n×n by n×n float32 product."""
    a, b = th.randn(n, n), th.randn(n, n)
    seconds = median_seconds(lambda: th.mm(a, b), calls)
    return 1e3 * seconds, 2 * n**3 / seconds / 1e9


def profile_updates(model: ContinuingSAC, updates: int) -> dict[str, float]:
    for _ in range(5):
        model.train(1, 256)
    start = time.perf_counter()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(updates):
            model.train(1, 256)
    wall = (time.perf_counter() - start) / updates
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    products = sum(e.self_cpu_time_total for e in events if e.key in MATMUL_OPS)
    return {
        "ms_per_update_profiled": 1e3 * wall,
        "ops_per_update": sum(e.count for e in events) / updates,
        "matmul_ms": products / 1e3 / updates,
        "other_ms": (total - products) / 1e3 / updates,
    }


def adam(model: ContinuingSAC, calls: int) -> tuple[float, float]:
    """Microseconds of the critic's fused ``Adam.step()`` and of its kernel alone."""
    opt = model.critic.optimizer
    group = opt.param_groups[0]
    params = [p for p in group["params"] if p.grad is not None]
    state = [opt.state[p] for p in params]
    lists: tuple[list[th.Tensor], ...] = (
        params,
        [p.grad for p in params],
        [s["exp_avg"] for s in state],
        [s["exp_avg_sq"] for s in state],
        [],
        [s["step"] for s in state],
    )
    beta1, beta2 = group["betas"]

    def kernel() -> None:
        th._foreach_add_(lists[5], 1)
        th._fused_adam_(
            *lists, lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0,
            eps=group["eps"], amsgrad=False, maximize=False,
        )  # fmt: skip

    return 1e6 * median_seconds(opt.step, calls), 1e6 * median_seconds(kernel, calls)


def mode_switch(model: ContinuingSAC, calls: int) -> tuple[float, float]:
    """Microseconds of one training-mode switch: SB3's ``SACPolicy.set_training_mode``, ours."""
    out = []
    for method in (SACPolicy.set_training_mode, type(model.policy).set_training_mode):

        def switch(method=method) -> None:
            method(model.policy, True)
            method(model.policy, False)

        out.append(1e6 * median_seconds(switch, calls) / 2)
    return out[0], out[1]


def collect_ms(env_id: str, steps: int) -> dict[str, float]:
    """Milliseconds per step of SAC and ContinuingSAC collecting with training off."""
    out = {}
    for cls in (SAC, ContinuingSAC):
        model = cls(
            "MlpPolicy",
            make_env(env_id),
            buffer_size=100_000,
            learning_starts=100,
            batch_size=256,
            policy_kwargs=dict(net_arch=[256, 256]),
            seed=0,
        )
        model.train = lambda gradient_steps, batch_size=64: None  # type: ignore[method-assign]
        model.learn(300)  # past learning_starts: actions come from the policy
        start = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        out[cls.__name__] = 1e3 * (time.perf_counter() - start) / steps
    return out


def rnd_costs(env_id: str, calls: int) -> dict[str, float]:
    """Milliseconds of RND's predictor step on its masked quarter and on the whole batch, and
    of one update with and without RND."""
    with_rnd = build(env_id, warm=True, rnd_coef=1.0)
    rnd = with_rnd.rnd
    assert rnd is not None
    obs = th.as_tensor(with_rnd.replay_buffer.sample(256).next_observations)  # type: ignore[union-attr]
    out = {"predictor_quarter_ms": 1e3 * median_seconds(lambda: rnd.train_step(obs), calls)}
    quarter = rnd.update_proportion
    rnd.update_proportion = 1.0  # every sample masked in: the whole batch
    try:
        out["predictor_whole_ms"] = 1e3 * median_seconds(lambda: rnd.train_step(obs), calls)
    finally:
        rnd.update_proportion = quarter  # the update timed next runs RND as configured
    plain = build(env_id, warm=True)
    out["update_rnd_ms"] = 1e3 * median_seconds(lambda: with_rnd.train(1, 256), calls)
    out["update_plain_ms"] = 1e3 * median_seconds(lambda: plain.train(1, 256), calls)
    return out


def main(argv: list[str] | None = None) -> dict[str, object]:
    parser = task_parser(__doc__)
    parser.add_argument("--updates", type=positive_int, default=20)
    parser.add_argument("--collect-steps", type=positive_int, default=1000)
    parser.add_argument("--matmul-calls", type=positive_int, default=200)
    args = parse_task_args(parser, argv)
    print(f"cpu={cpu_info()} | torch={th.__version__} | threads={th.get_num_threads()}")
    results: dict[str, object] = {}
    for n in (256, 1024):
        ms, gflops = matmul(n, args.matmul_calls if n == 256 else max(3, args.matmul_calls // 20))
        results[f"matmul{n}"] = (ms, gflops)
        print(f"matmul {n}x{n}x{n}: {ms:.3f} ms, {gflops:.1f} GFLOP/s")
    model = build(args.env, warm=True)
    prof = profile_updates(model, args.updates)
    results["profile"] = prof
    print(
        f"profile {args.env}: {prof['ms_per_update_profiled']:.2f} ms per update (profiled), "
        f"{prof['ops_per_update']:.0f} ops per update, matrix products {prof['matmul_ms']:.2f} ms, "
        f"everything else {prof['other_ms']:.2f} ms (self time)"
    )
    step_us, kernel_us = adam(model, args.matmul_calls)
    results["adam"] = (step_us, kernel_us)
    print(f"adam (critic): Optimizer.step {step_us:.0f} us, _fused_adam_ alone {kernel_us:.0f} us")
    sb3_us, ours_us = mode_switch(model, args.matmul_calls)
    results["mode"] = (sb3_us, ours_us)
    print(
        f"mode switch: SB3's set_training_mode {sb3_us:.0f} us, "
        f"ContinuingSACPolicy's {ours_us:.0f} us"
    )
    collect = collect_ms(args.env, args.collect_steps)
    results["collect"] = collect
    print(
        f"collect {args.env}: SAC {collect['SAC']:.3f} ms per step, "
        f"ContinuingSAC {collect['ContinuingSAC']:.3f} ms per step (training off)"
    )
    rnd = rnd_costs(args.env, args.updates)
    results["rnd"] = rnd
    print(
        f"rnd {args.env}: predictor step {rnd['predictor_quarter_ms']:.2f} ms on its masked "
        f"quarter, {rnd['predictor_whole_ms']:.2f} ms on the whole batch; update "
        f"{rnd['update_rnd_ms']:.2f} ms with RND, {rnd['update_plain_ms']:.2f} ms without"
    )
    return results


if __name__ == "__main__":
    main()
