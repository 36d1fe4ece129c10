"""Compare learning with and without time-based embodiment resets, and plot both curves.

    python examples/compare_reset_noreset.py --steps 50000 --seeds 0 1 2
    python examples/compare_reset_noreset.py --task ContinuingHopper --steps 200000

For each seed the script trains continuing SAC on ``TASK-reset`` (the embodiment is put back
every ``reset_period`` steps) and on ``TASK-noreset`` (never), with the same hyper-parameters,
then plots the average reward of each 1000-step window (``continuing/avg_reward`` in each run's
``progress.csv``) against steps: one thin line per run, the mean thick, and prints each
setting's online performance (mean reward over the whole run). The paper's section 4 finding is
that on continuing Reacher many no-reset runs learn much slower or fail.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch as th

from sb3_continuing import ContinuingSAC, make_env

X_KEY = "time/total_timesteps"
Y_KEY = "continuing/avg_reward"


def read_curve(progress_csv: str) -> tuple[np.ndarray, np.ndarray]:
    """Steps and window averages from a run's ``progress.csv`` (rows without a value skipped)."""
    xs, ys = [], []
    with open(progress_csv, newline="") as f:
        for row in csv.DictReader(f):
            if row.get(Y_KEY) not in (None, ""):
                xs.append(float(row[X_KEY]))
                ys.append(float(row[Y_KEY]))
    return np.asarray(xs), np.asarray(ys)


def train(env_name: str, steps: int, seed: int, log_dir: str) -> tuple[str, float]:
    """Train one run; return its ``progress.csv`` path and its online average reward."""
    model = ContinuingSAC(
        "MlpPolicy",
        make_env(env_name),
        learning_starts=min(5000, steps // 4),
        critic_learning_rate=1e-3,
        ent_coef_learning_rate=1e-3,
        log_interval_steps=min(1000, steps),
        tensorboard_log=log_dir,
        seed=seed,
    )
    model.learn(steps, tb_log_name=f"{env_name}_seed{seed}")
    run_dir = model.logger.get_dir() or log_dir
    return os.path.join(run_dir, "progress.csv"), model.online_average_reward


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="ContinuingReacher", help="base name, without -reset")
    parser.add_argument("--steps", type=int, default=50_000, help="environment steps per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--log-dir", default="runs/compare")
    parser.add_argument("--out", default="compare_reset_noreset.png", help="figure file")
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error(f"--steps must be positive, got {args.steps}")
    th.set_num_threads(1)

    fig, ax = plt.subplots(figsize=(6, 4))
    for suffix, color in (("-reset", "tab:blue"), ("-noreset", "tab:red")):
        env_name = args.task + suffix
        curves, online = [], []
        for seed in args.seeds:
            path, avg = train(env_name, args.steps, seed, args.log_dir)
            x, y = read_curve(path)
            ax.plot(x, y, color=color, linewidth=0.7, alpha=0.5)
            curves.append((x, y))
            online.append(avg)
        n = min(len(y) for _, y in curves)
        mean = np.mean([y[:n] for _, y in curves], axis=0)
        ax.plot(curves[0][0][:n], mean, color=color, linewidth=2.5, label=env_name)
        print(
            f"{env_name}: online average reward {np.mean(online):.4f} "
            f"over {len(online)} run(s) (per run: {', '.join(f'{v:.4f}' for v in online)})"
        )
    ax.set_xlabel("steps")
    ax.set_ylabel("average reward per 1000-step window")
    ax.set_title(f"continuing SAC on {args.task}: resets vs no resets")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
