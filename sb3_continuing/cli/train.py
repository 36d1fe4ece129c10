"""``python -m sb3_continuing.train``: train one run (:mod:`sb3_continuing.runs.driver` holds
the run logic, its flags and their rl-zoo names); ``-optimize`` hands the command line over to
``python -m sb3_continuing.tune``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from typing import Any

import yaml

from sb3_continuing.experiments import tune
from sb3_continuing.runs.command_line import run_main, wants_verbose
from sb3_continuing.runs.driver import (
    _TUNE_SPELLING,
    DEFAULT_CHECKPOINT_INTERVAL,
    LOG_FORMATS_CLI,
    OPTIMIZE_FLAGS,
    PROG,
    TUNE_PROG,
    config_from_args,
    load_run_dir_config,
    parse_args,
    resume_command,
    run_experiment,
)


def hand_over_to_tune(argv: Sequence[str]) -> int:
    """rl-zoo's ``train -optimize``: the same command line, less the flag, to ``tune``'s main.

    ``-f``/``--log-folder`` become ``--log-dir``; every other flag is ``tune``'s to accept or
    refuse (``--env``, ``-conf``, ``--algo``, ``-n``, ``--seed``, ``-params``, ``--n-trials``,
    ``--n-jobs``, ``--sampler``, ``--pruner``, ``--storage``, ``--study-name`` keep their names;
    ``--param`` names what to tune).
    """
    rest = [_TUNE_SPELLING.get(a, a) for a in argv if a not in OPTIMIZE_FLAGS]
    print(f"-optimize: {TUNE_PROG} {' '.join(rest)}", flush=True)
    return tune.main(rest)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_continuing.train``."""

    args_list = sys.argv[1:] if argv is None else list(argv)
    if any(a in OPTIMIZE_FLAGS for a in args_list):
        return hand_over_to_tune(args_list)

    def body() -> int:
        args = parse_args(argv)
        if args.num_threads > 0:
            import torch

            torch.set_num_threads(args.num_threads)
        if args.resume is not None:
            from sb3_continuing.runs.resume import run_dir_of

            config = load_run_dir_config(run_dir_of(args.resume))
            if args.env is not None and args.env != config.env:
                raise ValueError(f"--env {args.env} differs from the resumed run's {config.env}")
            if args.n_timesteps is not None:
                config.n_timesteps = args.n_timesteps
        else:
            config = config_from_args(args)
        result = run_experiment(
            config,
            log_dir=args.log_dir,
            progress_bar=args.progress,
            video_every=args.video_every,
            log_formats=LOG_FORMATS_CLI,
            verbose=1,
            checkpoint_interval_steps=(
                DEFAULT_CHECKPOINT_INTERVAL
                if args.checkpoint_interval_steps is None and args.resume is None
                else args.checkpoint_interval_steps
            ),
            resume=args.resume,
            tensorboard_log=args.tensorboard_log,
            device=args.device,
            trained_agent=args.trained_agent,
        )
        name = "args.yml" if args.resume is None else f"args-resume-{result.num_timesteps}.yml"
        with (result.run_dir / name).open("w") as f:
            yaml.safe_dump(vars(args), f)
        print(f"Log path: {result.run_dir}")
        if result.interrupted:
            print(
                f"{result.interrupted}: stopped after the checkpoint at step "
                f"{result.num_timesteps}; continue with {resume_command(result.run_dir)}"
            )
        return 0

    return run_main(PROG, body, wants_verbose(argv))


def __getattr__(name: str) -> Any:
    """The other names of ``sb3_continuing.runs.driver`` as it was before the rooms."""
    import importlib

    return getattr(importlib.import_module("sb3_continuing.runs.driver"), name)


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
