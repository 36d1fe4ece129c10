"""A long run that survives being stopped: checkpoints, then resume without an embodiment reset.

    python examples/resume_long_run.py --steps 200000 --dir runs/long   # start (or resume)
    kill -TERM <pid>                                                     # stop it any time
    python examples/resume_long_run.py --steps 200000 --dir runs/long   # continues where it was

A continuing run never ends, so it must survive a crash, and resuming must not put the robot
back (a reset in disguise). :class:`~sb3_continuing.runs.checkpoint.CheckpointCallback` writes the
whole learning state (model, optimizers, replay buffer, R̄, interventions, random generators and
the simulator itself) every ``--every`` steps and on SIGTERM / SIGINT;
:func:`~sb3_continuing.runs.resume.resume` loads the newest intact checkpoint and continues to the
run's total with the same trajectory as if it had never stopped.

Run the same command again after a stop and it resumes. ``--interrupt-at K`` sends the script a
SIGTERM at step K, to try the whole cycle:

    python examples/resume_long_run.py --steps 4000 --interrupt-at 2000 --dir runs/long
    python examples/resume_long_run.py --steps 4000 --dir runs/long
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.runs.checkpoint import (
    CheckpointCallback,
    checkpoint_step,
    latest_checkpoint,
    list_checkpoints,
)
from sb3_continuing.runs.resume import resume


class SigtermAt(BaseCallback):
    """Send this process a SIGTERM once ``num_timesteps`` reaches ``step`` (a simulated kill)."""

    def __init__(self, step: int) -> None:
        super().__init__()
        self.step = step

    def _on_step(self) -> bool:
        if self.num_timesteps == self.step:
            os.kill(os.getpid(), signal.SIGTERM)
        return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ContinuingReacher-noreset")
    parser.add_argument("--steps", type=int, default=200_000, help="the run's total steps")
    parser.add_argument("--every", type=int, default=None, help="steps between checkpoints")
    parser.add_argument("--dir", default="runs/long_run", help="the run's checkpoint folder")
    parser.add_argument("--interrupt-at", type=int, default=None, help="SIGTERM at this step")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error(f"--steps must be positive, got {args.steps}")
    th.set_num_threads(1)
    every = args.every or max(1, args.steps // 10)
    extra = [SigtermAt(args.interrupt_at)] if args.interrupt_at else []

    found = list_checkpoints(args.dir) if Path(args.dir).is_dir() else []
    if found:
        newest = latest_checkpoint(args.dir)  # the newest intact one; damaged ones are skipped
        print(f"resuming from {newest} (step {checkpoint_step(newest)})")
        model = resume(args.dir, env=make_env(args.env), callback=extra)
    else:
        print(f"starting a new run of {args.steps} steps in {args.dir}")
        model = ContinuingSAC(
            "MlpPolicy",
            make_env(args.env),
            learning_starts=min(5000, args.steps // 4),
            critic_learning_rate=1e-3,
            ent_coef_learning_rate=1e-3,
            log_interval_steps=min(1000, args.steps),
            seed=args.seed,
        )
        checkpointer = CheckpointCallback(args.dir, interval_steps=every)
        model.learn(args.steps, callback=[checkpointer, *extra])
    steps = model.num_timesteps
    state = "stopped" if steps < args.steps else "finished"
    print(f"{state} at step {steps} of {args.steps}; R̄ = {model.r_bar:.4f}")
    print("checkpoints: " + ", ".join(p.name for p in list_checkpoints(args.dir)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
