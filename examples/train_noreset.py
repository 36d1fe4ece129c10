"""Train continuing SAC on a task without time-based embodiment resets, from Python.

    python examples/train_noreset.py --steps 20000
    python examples/train_noreset.py --env CorridorAnt-noreset --steps 100000 --log-dir runs

The robot is never put back by a timer: the run is one uninterrupted stream of experience.
State-based resets (a fall) remain where the task has them and count in
``continuing/state_resets``. The script prints the run's online performance (the mean reward of
every step so far), the last 1000-step window, R̄, and where the results file went; open the
curves with ``tensorboard --logdir runs``.
"""

from __future__ import annotations

import argparse
import os
import sys

import torch as th

from sb3_continuing import ContinuingSAC, make_env


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ContinuingReacher-noreset", help="a -noreset task name")
    parser.add_argument("--steps", type=int, default=20_000, help="environment steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log-dir", default="runs", help="TensorBoard and progress.csv folder")
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error(f"--steps must be positive, got {args.steps}")
    th.set_num_threads(1)

    env = make_env(args.env)
    model = ContinuingSAC(
        "MlpPolicy",
        env,
        # The authors' code: learning starts after 5000 random steps (fewer for tiny budgets),
        # critic and temperature learning rates 1e-3.
        learning_starts=min(5000, args.steps // 4),
        critic_learning_rate=1e-3,
        ent_coef_learning_rate=1e-3,
        log_interval_steps=min(1000, args.steps),
        tensorboard_log=args.log_dir,
        seed=args.seed,
    )
    model.learn(args.steps, tb_log_name=f"train_noreset_{args.env}")

    run_dir = model.logger.get_dir() or args.log_dir
    model.save(os.path.join(run_dir, "model.zip"))
    window = model.last_window
    print(f"task {args.env}, {args.steps} steps, seed {args.seed}")
    print(f"online average reward: {model.online_average_reward:.4f}")
    print(f"last window average reward: {window.get('continuing/avg_reward', float('nan')):.4f}")
    print(f"R̄ = {model.r_bar:.4f}")
    print(f"results: {os.path.join(run_dir, 'progress.csv')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
