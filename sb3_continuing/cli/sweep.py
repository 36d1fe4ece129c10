"""``python -m sb3_continuing.sweep``: run an experiment's grid as an Optuna study.

The command's arguments, its ``main`` and its closing summary; the sweep itself is
:mod:`sb3_continuing.experiments.sweep`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_continuing.common.step_metrics import ONLINE_OBJECTIVES
from sb3_continuing.experiments.storage import (
    DEFAULT_GRACE_S,
    DEFAULT_HEARTBEAT_S,
    DEFAULT_MAX_RETRIES,
    dashboard_command,
    mask_password,
)
from sb3_continuing.experiments.sweep import (
    DEFAULT_CHECKPOINT_INTERVAL,
    METRIC_NAME,
    GridStatus,
    SweepSpec,
    load_sweep_experiment,
    run_sweep,
    select_settings,
)
from sb3_continuing.runs.command_line import ArgumentParser, run_main, wants_verbose
from sb3_continuing.runs.experiment import BUDGETS, load_experiment

PROG = "python -m sb3_continuing.sweep"

__all__ = ["build_parser", "main", "spec_from_args", "summary"]


def build_parser() -> ArgumentParser:
    p = ArgumentParser(prog=PROG, description="Run an experiment's grid as an Optuna study.")
    p.add_argument(
        "-conf",
        "--conf-file",
        dest="conf_file",
        required=True,
        help="experiment file, e.g. zoo_configs/experiments/alpha_toggle.yml",
    )
    p.add_argument("--budget", default="paper", choices=BUDGETS)
    p.add_argument(
        "--preset",
        default=None,
        help="hyper-parameter preset of every run instead of the file's (paper, authors_code...)",
    )
    p.add_argument(
        "--storage",
        default=None,
        help="sqlite:///F.db, postgresql://U:P@HOST/DB, journal:F (default: "
        "sqlite in the log folder)",
    )
    p.add_argument(
        "--study-name",
        dest="study_name",
        default=None,
        help="default: {experiment}-{budget}[-{preset}]",
    )
    p.add_argument("--n-jobs", dest="n_jobs", type=int, default=1, help="worker processes")
    p.add_argument(
        "--settings",
        nargs="+",
        default=None,
        metavar="PATTERN",
        help="run only the settings whose names match these shell-style patterns",
    )
    p.add_argument(
        "--log-dir",
        "-f",
        "--log-folder",
        dest="log_dir",
        default=None,
        help="default: runs/sweeps/{study name}",
    )
    p.add_argument(
        "--heartbeat-interval", dest="heartbeat_interval", type=int, default=DEFAULT_HEARTBEAT_S
    )
    p.add_argument("--grace-period", dest="grace_period", type=int, default=DEFAULT_GRACE_S)
    p.add_argument(
        "--max-retries",
        "--max-retry",
        dest="max_retries",
        type=int,
        default=DEFAULT_MAX_RETRIES,
        help="retries of a point that failed (an error, a dead worker), each time the command "
        f"runs (default {DEFAULT_MAX_RETRIES})",
    )
    p.add_argument(
        "--checkpoint-interval-steps",
        dest="checkpoint_interval_steps",
        type=int,
        default=DEFAULT_CHECKPOINT_INTERVAL,
        metavar="N",
        help="checkpoint each run every N steps (0: only on Ctrl-C / SIGTERM); an interrupted "
        f"or dead worker's run resumes from its newest (default {DEFAULT_CHECKPOINT_INTERVAL})",
    )
    p.add_argument(
        "--agents-per-process",
        dest="agents_per_process",
        type=int,
        default=1,
        metavar="K",
        help="train up to K points that share task and network shape as one population "
        "(sb3_continuing.experiments.population_sweep; default 1: one run at a time)",
    )
    p.add_argument(
        "--objective",
        default=METRIC_NAME,
        choices=list(ONLINE_OBJECTIVES),
        help="a trial's value: the mean learning reward of the run (avg_reward, the default) "
        "or its task reward before the agent's reward penalties (avg_task_reward)",
    )
    p.add_argument("--verbose", action="store_true", help="tracebacks for errors")
    return p


def spec_from_args(args: Any) -> SweepSpec:
    patterns = tuple(args.settings or ())
    exp = select_settings(load_experiment(args.conf_file, args.budget, args.preset), patterns)
    only = f"-only-{'+'.join(patterns)}" if patterns else ""
    preset = f"-{args.preset}" if args.preset else ""
    study_name = args.study_name or f"{exp.name}-{args.budget}{preset}{only}"
    log_dir = args.log_dir or str(Path("runs") / "sweeps" / study_name)
    storage = args.storage or f"sqlite:///{Path(log_dir).resolve() / 'sweep.db'}"
    if args.heartbeat_interval <= 0 or args.grace_period <= args.heartbeat_interval:
        raise ValueError("need 0 < --heartbeat-interval < --grace-period")
    if args.max_retries < 0:
        raise ValueError(f"--max-retries must be >= 0, got {args.max_retries}")
    if args.agents_per_process < 1:
        raise ValueError(f"--agents-per-process must be >= 1, got {args.agents_per_process}")
    if args.checkpoint_interval_steps < 0:
        raise ValueError(
            f"--checkpoint-interval-steps must be >= 0, got {args.checkpoint_interval_steps}"
        )
    return SweepSpec(
        experiment=exp.path,
        budget=args.budget,
        storage=storage,
        study_name=study_name,
        log_dir=log_dir,
        heartbeat_interval=args.heartbeat_interval,
        grace_period=args.grace_period,
        max_retries=args.max_retries,
        checkpoint_interval_steps=args.checkpoint_interval_steps,
        agents_per_process=args.agents_per_process,
        poll_s=min(1.0, args.heartbeat_interval),
        settings=patterns,
        preset=args.preset,
        objective=args.objective,
    )


def summary(status: GridStatus) -> list[str]:
    """The closing lines of a sweep: what is complete and what is left."""
    lines = [
        f"{len(status.complete)}/{status.n_points} runs complete, {status.failed} failed "
        f"attempt(s), {status.running} still running elsewhere"
    ]
    if status.interrupted:
        lines.append(
            f"interrupted: {status.interrupted} run(s) checkpointed; the same command again "
            "resumes them"
        )
    for (setting, seed), why in sorted(status.left.items()):
        lines.append(f"left: setting={setting} seed={seed} failed: {why}")
    if status.left:
        lines.append("the same command again retries what is left (--max-retries each time)")
    if status.unstarted and status.stopped:
        lines.append(f"not started: {status.unstarted} run(s)")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_continuing.sweep``."""

    def body() -> int:
        args = build_parser().parse_args(argv)
        spec = spec_from_args(args)
        exp = load_sweep_experiment(spec)
        print(
            f"sweep {spec.study_name}: {len(exp.settings)} settings x {len(exp.seeds)} seeds = "
            f"{len(exp.grid())} runs of {exp.n_timesteps} steps, {args.n_jobs} worker process(es)"
            + (
                f" of up to {spec.agents_per_process} agents each"
                if spec.agents_per_process > 1
                else ""
            )
        )
        print(f"storage: {mask_password(spec.storage)}; runs under {spec.log_dir}")
        print(f"watch it with: {dashboard_command(spec.storage)}", flush=True)
        status = run_sweep(spec, args.n_jobs, progress=True)
        for line in summary(status):
            print(line)
        if status.stopped:
            return 130
        return 0 if status.done or status.running else 1

    return run_main(PROG, body, wants_verbose(argv))


def __getattr__(name: str) -> Any:
    """The other names of ``sb3_continuing.experiments.sweep`` as it was before the rooms."""
    import importlib

    return getattr(importlib.import_module("sb3_continuing.experiments.sweep"), name)


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
