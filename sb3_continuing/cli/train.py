"""``python -m sb3_continuing.train``: train one run (:mod:`sb3_continuing.runs.driver` holds
the run logic); here are its flags and their rl-zoo names (:func:`build_parser`,
:func:`parse_args`, :func:`config_from_args`) and ``main``; ``-optimize`` hands the command line
over to ``python -m sb3_continuing.tune``.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Sequence
from typing import Any

import yaml

from sb3_continuing.experiments import tune
from sb3_continuing.runs.command_line import ArgumentParser, run_main, wants_verbose
from sb3_continuing.runs.config import (
    ALGOS,
    RunConfig,
    load_run_config,
    parse_hyperparams_overrides,
)
from sb3_continuing.runs.driver import (
    DEFAULT_CHECKPOINT_INTERVAL,
    LOG_FORMATS_CLI,
    load_run_dir_config,
    resume_command,
    run_experiment,
)

PROG = "python -m sb3_continuing.train"
TUNE_PROG = "python -m sb3_continuing.tune"
#: rl-zoo's flags that make ``train`` tune instead (handed over to ``tune``).
OPTIMIZE_FLAGS: tuple[str, ...] = ("-optimize", "--optimize-hyperparameters")
#: rl-zoo's train flags that ``tune`` spells otherwise.
_TUNE_SPELLING = {"-f": "--log-dir", "--log-folder": "--log-dir"}


def build_parser() -> ArgumentParser:
    """The training command's arguments (rl-zoo's flag names where they exist)."""
    p = ArgumentParser(prog=PROG, description="Train continuing SAC or SAC from a zoo config.")
    p.add_argument(
        "--env",
        default=None,
        help="task name, e.g. ContinuingReacher-noreset (required unless --resume)",
    )
    p.add_argument(
        "-conf",
        "--conf-file",
        dest="conf_file",
        default=None,
        help="hyper-parameter YAML (default zoo_configs/{algo}.yml)",
    )
    p.add_argument("--algo", default="continuing_sac", choices=ALGOS)
    p.add_argument("--seed", type=int, default=None, help="random seed (default: drawn)")
    p.add_argument(
        "-n",
        "--n-timesteps",
        dest="n_timesteps",
        type=int,
        default=None,
        help="override the config's n_timesteps",
    )
    p.add_argument(
        "--log-dir",
        "-f",
        "--log-folder",
        dest="log_dir",
        default="runs",
        help="runs go to LOG_DIR/{algo}/{env}_{N}",
    )
    p.add_argument("--preset", default=None, help="hyper-parameter preset (paper, authors_code...)")
    p.add_argument(
        "--video-every",
        dest="video_every",
        type=int,
        default=None,
        help="record a video every N steps",
    )
    p.add_argument(
        "--eval-freq",
        dest="eval_freq",
        type=int,
        default=0,
        help="deployed evaluation every N steps on a separate copy with resets",
    )
    p.add_argument("--eval-episodes", dest="eval_episodes", type=int, default=5)
    p.add_argument(
        "--eval-env",
        dest="eval_env",
        default=None,
        help="task of the deployed evaluation (default: the -reset version)",
    )
    p.add_argument(
        "-params",
        "--hyperparams",
        dest="hyperparams",
        nargs="+",
        default=None,
        metavar="KEY:VALUE",
        help="override hyper-parameters, e.g. learning_starts:50; a policy_kwargs value "
        "replaces the config's whole policy_kwargs, as in the rl-zoo",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="DIR",
        help="continue the run in DIR (run folder or its checkpoints) from its newest intact "
        "checkpoint; -n sets a new total",
    )
    p.add_argument(
        "--checkpoint-interval-steps",
        dest="checkpoint_interval_steps",
        type=int,
        default=None,
        metavar="N",
        help="checkpoint the whole learning state every N steps into RUN/checkpoints "
        "(default 10000, or the resumed run's; 0: only on SIGTERM/SIGINT and at the end)",
    )
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    # rl-baselines3-zoo's flags, with its meaning (or a one-line refusal saying what to use)
    p.add_argument(
        "-tb",
        "--tensorboard-log",
        dest="tensorboard_log",
        default=None,
        metavar="DIR",
        help="TensorBoard events into DIR/{env}/{algo}_{N} instead of the run folder",
    )
    p.add_argument("--device", default="auto", help="torch device: auto, cpu, cuda, cuda:1...")
    p.add_argument(
        "--vec-env",
        dest="vec_env",
        default="dummy",
        choices=("dummy", "subproc"),
        help="VecEnv type; only dummy (one environment in this process)",
    )
    p.add_argument(
        "--env-kwargs",
        dest="env_kwargs",
        nargs="+",
        default=None,
        metavar="KEY:VALUE",
        help="keywords of the task, e.g. reach_distance:0.1 (laid over the config's env_kwargs)",
    )
    p.add_argument(
        "--num-threads",
        dest="num_threads",
        type=int,
        default=-1,
        help="torch threads (default -1: torch's choice)",
    )
    p.add_argument(
        "-i",
        "--trained-agent",
        dest="trained_agent",
        default=None,
        metavar="MODEL_ZIP",
        help="continue training a saved model (with the replay_buffer.pkl and vecnormalize.pkl "
        "beside it, if any) in a new run folder; --resume continues a run instead",
    )
    p.add_argument(
        "--log-interval",
        dest="log_interval",
        type=int,
        default=-1,
        help="rl-zoo's episodes between logs; refused: use -params log_interval_steps:N",
    )
    p.add_argument(
        "--save-freq",
        dest="save_freq",
        type=int,
        default=None,
        metavar="N",
        help="rl-zoo's save frequency: the whole learning state is checkpointed every N steps "
        "(as --checkpoint-interval-steps; <= 0: only on a signal and at the end)",
    )
    p.add_argument(
        OPTIMIZE_FLAGS[0],
        *OPTIMIZE_FLAGS[1:],
        dest="optimize",
        action="store_true",
        help=f"tune instead: the rest of the command line goes to {TUNE_PROG} (see its --help)",
    )
    p.add_argument("--verbose", action="store_true", help="tracebacks for errors")
    return p


def parse_args(argv: Sequence[str] | None = None) -> Any:
    """Parse and check the command line (bad values raise ``ValueError``)."""
    args = build_parser().parse_args(argv)
    _check_zoo_flags(args)
    if args.checkpoint_interval_steps is not None and args.checkpoint_interval_steps < 0:
        raise ValueError(
            f"--checkpoint-interval-steps must be >= 0 (0: no periodic checkpoints), got "
            f"{args.checkpoint_interval_steps}"
        )
    if args.resume is None and args.env is None:
        raise ValueError("--env is required (or --resume DIR to continue a run)")
    if args.trained_agent is not None and args.hyperparams is not None:
        raise ValueError(
            "-params cannot be combined with -i/--trained-agent (the saved model keeps its "
            "hyper-parameters; train a new model to change them)"
        )
    if args.resume is not None:
        from sb3_continuing.runs.resume import run_dir_of

        run_dir = run_dir_of(args.resume)
        if not (run_dir / "config.yml").is_file():
            raise FileNotFoundError(f"--resume: {run_dir} has no config.yml (not a run folder)")
        for flag, value in (
            ("-conf", args.conf_file),
            ("--seed", args.seed),
            ("--preset", args.preset),
            ("-params", args.hyperparams),
            ("--env-kwargs", args.env_kwargs),
            ("-i", args.trained_agent),
            ("-tb", args.tensorboard_log),
        ):
            if value is not None:
                raise ValueError(
                    f"{flag} cannot be combined with --resume (the run keeps its config.yml)"
                )
    if args.n_timesteps is not None and args.n_timesteps <= 0:
        raise ValueError(f"-n/--n-timesteps must be positive, got {args.n_timesteps}")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    if args.video_every is not None and args.video_every <= 0:
        raise ValueError(
            f"--video-every must be a positive number of steps, got {args.video_every}"
        )
    if args.eval_freq < 0 or args.eval_episodes <= 0:
        raise ValueError("--eval-freq must be >= 0 and --eval-episodes > 0")
    return args


def _check_zoo_flags(args: Any) -> None:
    """rl-zoo flags whose meaning does not carry over: one line that says what to use."""
    if args.vec_env != "dummy":
        raise ValueError(
            f"--vec-env {args.vec_env}: a run steps one environment in this process (its "
            "checkpoints capture the simulator); use --vec-env dummy (the default), and "
            "python -m sb3_continuing.sweep --n-jobs K for several runs in parallel"
        )
    if args.log_interval != -1:
        raise ValueError(
            f"--log-interval {args.log_interval}: it counts episodes, which a run without "
            "resets never ends; use -params log_interval_steps:N (steps per logging window, "
            "default 1000)"
        )
    if args.num_threads == 0 or args.num_threads < -1:
        raise ValueError(f"--num-threads must be positive (or -1), got {args.num_threads}")
    if args.save_freq is not None:
        interval = max(args.save_freq, 0)
        if args.checkpoint_interval_steps not in (None, interval):
            raise ValueError(
                f"--save-freq {args.save_freq} and --checkpoint-interval-steps "
                f"{args.checkpoint_interval_steps} disagree; give one of them"
            )
        args.checkpoint_interval_steps = interval


def config_from_args(args: Any) -> RunConfig:
    """The resolved config of a parsed command line."""
    from wrappers import get_spec

    get_spec(args.env)  # unknown task: the registry's message suggests the closest names
    config = load_run_config(
        args.env,
        args.conf_file,
        args.algo,
        preset=args.preset,
        hyperparams=parse_hyperparams_overrides(args.hyperparams),
        n_timesteps=args.n_timesteps,
        seed=args.seed,
        replace_policy_kwargs=True,
    )
    if args.env_kwargs:
        config.env_kwargs.update(parse_hyperparams_overrides(args.env_kwargs, "--env-kwargs"))
    if args.eval_freq:
        eval_env = args.eval_env or re.sub(r"-noreset$", "-reset", args.env)
        get_spec(eval_env)
        config.callback.append(
            (
                "sb3_continuing.runs.evaluation.DeployedEvalCallback",
                {
                    "eval_env": eval_env,
                    "eval_every_steps": args.eval_freq,
                    "n_episodes": args.eval_episodes,
                },
            )
        )
    return config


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
