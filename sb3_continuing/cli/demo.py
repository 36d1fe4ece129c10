"""``make demo``: a short CPU run of ContinuingSAC on ContinuingReacher-noreset.

Trains for a few thousand steps with a progress bar, writes TensorBoard logs and a results file
(``progress.csv``) under ``runs/``, saves the model with the run's ``config.yml`` (what
``python -m sb3_continuing.evaluate`` reads), and prints where everything is, with TensorBoard and
evaluation commands that work without an activated environment (``.venv/bin/tensorboard`` after
``make demo``).

    python -m sb3_continuing.demo [--steps N] [--log-dir runs]
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import torch as th

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.runs.command_line import script_command
from sb3_continuing.runs.config import RunConfig
from sb3_continuing.runs.driver import write_run_files

TASK = "ContinuingReacher-noreset"
#: The demo's keywords of ContinuingSAC (the authors' step sizes, a short warm-up).
HYPERPARAMS: dict[str, Any] = {
    "learning_starts": 500,
    "critic_learning_rate": 1e-3,
    "ent_coef_learning_rate": 1e-3,
    "log_interval_steps": 500,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="training steps (default 3000)")
    parser.add_argument("--log-dir", default="runs", help="folder of the run (default runs/)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error(f"--steps must be positive, got {args.steps}")
    th.set_num_threads(1)
    start = time.time()
    model = ContinuingSAC(
        "MlpPolicy",
        make_env(TASK),
        **HYPERPARAMS,
        tensorboard_log=args.log_dir,
        seed=args.seed,
        verbose=1,
    )
    model.learn(args.steps, progress_bar=True, tb_log_name="demo_ContinuingReacher-noreset")
    run_dir = model.logger.get_dir() or args.log_dir
    model.save(os.path.join(run_dir, "model.zip"))
    config = RunConfig(
        algo="continuing_sac",
        env=TASK,
        n_timesteps=args.steps,
        seed=args.seed,
        hyperparams=dict(HYPERPARAMS),
        source="sb3_continuing.demo",
    )
    write_run_files(config, Path(run_dir), model)  # config.yml: the evaluate command reads it
    model.logger.close()  # progress.csv and the TensorBoard file complete on disk
    print(
        f"\nTrained ContinuingSAC on {TASK} for {args.steps} steps in {time.time() - start:.0f} s."
    )
    print(f"  average reward of the run: {model.online_average_reward:.3f}   R̄ = {model.r_bar:.4f}")
    print(f"  results file:  {os.path.join(run_dir, 'progress.csv')}")
    print(f"  model:         {os.path.join(run_dir, 'model.zip')}")
    tensorboard = script_command("tensorboard", "tensorboard.main")
    print(
        f"  TensorBoard:   {tensorboard} --logdir {shlex.quote(args.log_dir)}   "
        "(then open http://localhost:6006)"
    )
    python = script_command("python")
    print(
        f"  evaluate it:   {python} -m sb3_continuing.evaluate {shlex.quote(run_dir)} --steps 1000"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
