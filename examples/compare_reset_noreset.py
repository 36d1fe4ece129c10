"""Compare learning with and without time-based embodiment resets; plot both in the paper's style.

    python examples/compare_reset_noreset.py --steps 50000 --seeds 0 1 2
    python examples/compare_reset_noreset.py --task ContinuingHopper --steps 200000 --out figures

For each seed the script trains continuing SAC on ``TASK-reset`` (the embodiment is put back
every ``reset_period`` steps) and on ``TASK-noreset`` (never), with the same hyper-parameters,
into run folders ``LOG_DIR/TASK-reset/seed_S_1`` and ``LOG_DIR/TASK-noreset/seed_S_1``, then
plots the average reward of each 1000-step window (``continuing/avg_reward`` of each run's
``progress.csv``) with :mod:`sb3_continuing.experiments.plot`: per setting the runs sorted by their
whole-run average, the median run thick, the first and last thin. It prints each setting's online
performance (mean reward over the whole run). The paper's section 4 finding is that on continuing
Reacher many no-reset runs learn much slower or fail. The same figure from the command line:
``python -m sb3_continuing.plot LOG_DIR/*/seed_* --out figures``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch as th

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.experiments.plot import load_run, plot_curves

METRIC = "continuing/avg_reward"


def train(env_name: str, steps: int, seed: int, log_dir: str) -> tuple[Path, float]:
    """Train one run; return its folder and its online average reward."""
    model = ContinuingSAC(
        "MlpPolicy",
        make_env(env_name),
        learning_starts=min(5000, steps // 4),
        critic_learning_rate=1e-3,
        ent_coef_learning_rate=1e-3,
        log_interval_steps=min(1000, steps),
        tensorboard_log=f"{log_dir}/{env_name}",  # the plot groups runs by this folder's name
        seed=seed,
    )
    model.learn(steps, tb_log_name=f"seed_{seed}")
    return Path(model.logger.get_dir() or log_dir), model.online_average_reward


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="ContinuingReacher", help="base name, without -reset")
    parser.add_argument("--steps", type=int, default=50_000, help="environment steps per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--log-dir", default="runs/compare")
    parser.add_argument("--out", default=".", help="folder of the figure")
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error(f"--steps must be positive, got {args.steps}")
    th.set_num_threads(1)

    runs = []
    for suffix in ("-reset", "-noreset"):
        env_name = args.task + suffix
        online = []
        for seed in args.seeds:
            folder, avg = train(env_name, args.steps, seed, args.log_dir)
            runs.append(load_run(folder))
            online.append(avg)
        print(
            f"{env_name}: online average reward {np.mean(online):.4f} "
            f"over {len(online)} run(s) (per run: {', '.join(f'{v:.4f}' for v in online)})"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figure = plot_curves(
        runs,
        METRIC,
        out / f"compare_reset_noreset_{args.task}.png",
        title=f"continuing SAC on {args.task}: resets vs no resets",
    )
    print(f"figure: {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
