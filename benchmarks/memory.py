"""Peak resident memory of a 1e6-transition Humanoid-shaped replay buffer: SB3's against ours.

    python benchmarks/memory.py [--size 1000000] [--obs-dim 348] [--action-dim 17]

Each buffer is filled in a fresh subprocess (so that one's pages do not count for the other)
with a continuing stream of float64 observations, as MuJoCo gives them, with a time-based reset
every 1000 steps (whose pre-reset observation the compact buffer keeps aside). The child reports
its peak resident set size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) after filling, and
the same before the buffer was made (interpreter, numpy, torch, SB3); the buffer's share is the
difference. Prints a table and, last, ``buffer_gb=<ours>`` (GB = 1e9 bytes).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from typing import Any

KINDS = ("sb3", "compact")


def peak_rss_bytes() -> int:
    """Peak resident set size of this process (Linux reports kilobytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)


def fill(kind: str, size: int, obs_dim: int, action_dim: int, reset_period: int) -> dict:
    """Make a buffer of ``kind`` and fill it with ``size`` transitions (run in the child)."""
    import numpy as np
    from gymnasium import spaces
    from stable_baselines3.common.buffers import ReplayBuffer

    from sb3_continuing.common.buffers import CompactReplayBuffer

    obs_space = spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float64)
    act_space = spaces.Box(-0.4, 0.4, shape=(action_dim,), dtype=np.float32)
    rng = np.random.default_rng(0)
    pool = rng.normal(size=(1024, 1, obs_dim))  # float64, cycled: obs_t = pool[t % 1024]
    actions = rng.uniform(-0.4, 0.4, size=(1024, 1, action_dim)).astype(np.float32)
    rewards = rng.normal(size=(1024, 1)).astype(np.float32)
    s_T = rng.normal(size=(1, obs_dim))
    done, infos = np.zeros(1, dtype=np.float32), [dict[str, Any]()]
    baseline = peak_rss_bytes()
    cls = ReplayBuffer if kind == "sb3" else CompactReplayBuffer
    buf = cls(size, obs_space, act_space, device="cpu")
    start = time.perf_counter()
    for t in range(size):
        i, j = t % 1024, (t + 1) % 1024
        next_obs = s_T if (t + 1) % reset_period == 0 else pool[j]
        buf.add(pool[i], next_obs, actions[i], rewards[i], done, infos)
    seconds = time.perf_counter() - start
    buf.sample(256)
    peak = peak_rss_bytes()
    return dict(kind=kind, baseline=baseline, peak=peak, buffer=peak - baseline, seconds=seconds)


def main(argv: list[str] | None = None) -> float:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=1_000_000, help="transitions")
    parser.add_argument("--obs-dim", type=int, default=348, help="Humanoid: 348")
    parser.add_argument("--action-dim", type=int, default=17, help="Humanoid: 17")
    parser.add_argument("--reset-period", type=int, default=1000, help="time-based resets")
    parser.add_argument("--child", choices=KINDS, help=argparse.SUPPRESS)
    parser.add_argument(
        "--in-process",
        action="store_true",
        help="no subprocesses (a quick check of the output only: the compact buffer is filled "
        "first, and SB3's peak then includes what the first left)",
    )
    args = parser.parse_args(argv)
    if args.size <= 0:
        parser.error(f"--size must be positive, got {args.size}")
    if args.child:
        print(
            json.dumps(
                fill(args.child, args.size, args.obs_dim, args.action_dim, args.reset_period)
            )
        )
        return 0.0
    rows = {}
    for kind in KINDS[::-1] if args.in_process else KINDS:
        if args.in_process:
            rows[kind] = fill(kind, args.size, args.obs_dim, args.action_dim, args.reset_period)
            continue
        cmd = [sys.executable, __file__, "--child", kind, "--size", str(args.size)]
        cmd += ["--obs-dim", str(args.obs_dim), "--action-dim", str(args.action_dim)]
        cmd += ["--reset-period", str(args.reset_period)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        rows[kind] = json.loads(out.strip().splitlines()[-1])
    print(
        f"{args.size} transitions, obs {args.obs_dim} float64 -> stored as SB3: float64 twice, "
        f"compact: float32 once; actions {args.action_dim}; a time-based reset every "
        f"{args.reset_period} steps"
    )
    print("| buffer | peak RSS GB | RSS before buffer GB | buffer GB | fill s |")
    print("| --- | ---: | ---: | ---: | ---: |")
    names = {"sb3": "SB3 ReplayBuffer", "compact": "CompactReplayBuffer"}
    for kind in KINDS:
        r = rows[kind]
        print(
            f"| {names[kind]} | {r['peak'] / 1e9:.3f} | {r['baseline'] / 1e9:.3f} "
            f"| {r['buffer'] / 1e9:.3f} | {r['seconds']:.1f} |"
        )
    buffer_gb = rows["compact"]["buffer"] / 1e9
    print(f"buffer_gb={buffer_gb:.3f}")
    return buffer_gb


if __name__ == "__main__":
    main()
