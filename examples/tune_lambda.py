"""Tune λ, the policy action penalty ``λ·‖a‖₂`` of the policy loss, with Optuna.

    python examples/tune_lambda.py --steps 50000 --trials 6
    python examples/tune_lambda.py --steps 200000 --storage sqlite:///lambda.db --trials 12
    optuna-dashboard sqlite:///lambda.db        # watch the study while it runs

The paper tunes λ over 1e-6 … 0.1 (section 5, "action penalties") for learning without resets.
Each trial trains continuing SAC on a ``-noreset`` task with one λ drawn log-uniformly by TPE and
is scored by its **online performance**: the mean reward over every step of the run, not an
episodic evaluation. That value is reported to the trial after every 1000-step window, so the
median pruner stops trials that fall behind. ``python -m sb3_continuing.tune --param
policy_penalty`` does the same (the paper's grid, several worker processes, dead-worker retry);
this script shows the pieces with Optuna's own API.
"""

from __future__ import annotations

import argparse
import sys

import optuna
import torch as th

from sb3_continuing.experiments.sweep import dashboard_command, label_objective
from sb3_continuing.runs.config import load_run_config
from sb3_continuing.runs.driver import run_experiment

LAMBDA_RANGE = (1e-6, 0.1)  # the paper's range of λ


def objective_for(env_name: str, steps: int, seed: int, log_dir: str):
    """The study's objective: train one run with the trial's λ, return its online average."""

    def objective(trial: optuna.Trial) -> float:
        lam = trial.suggest_float("policy_action_penalty", *LAMBDA_RANGE, log=True)
        config = load_run_config(
            env_name,
            n_timesteps=steps,
            seed=seed + trial.number,
            preset="authors_code",  # critic and temperature lr 1e-3
            hyperparams={
                "policy_action_penalty": lam,
                "learning_starts": min(5000, steps // 4),
                "log_interval_steps": min(1000, steps),
            },
        )

        def report(step: int, online_average: float) -> bool:
            trial.report(online_average, step)
            return not trial.should_prune()  # False stops the run

        result = run_experiment(
            config, run_dir=f"{log_dir}/trial_{trial.number}", on_window=report, save_model=False
        )
        if result.stopped:
            raise optuna.TrialPruned()
        return result.online_average_reward

    return objective


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ContinuingReacher-noreset")
    parser.add_argument("--steps", type=int, default=50_000, help="environment steps per trial")
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--storage", default=None, help="Optuna storage URL (default: in memory)")
    parser.add_argument("--study-name", default="tune-lambda")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log-dir", default="runs/tune_lambda", help="trial run folders")
    args = parser.parse_args(argv)
    if args.steps <= 0 or args.trials <= 0:
        parser.error("--steps and --trials must be positive")
    th.set_num_threads(1)
    optuna.logging.set_verbosity(optuna.logging.WARNING)

    study = optuna.create_study(
        study_name=args.study_name,
        storage=args.storage,
        direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=args.seed),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=2),
        load_if_exists=True,
    )
    label_objective(study)  # "avg_reward" in optuna-dashboard, not "Objective 0"
    if args.storage:
        print(f"watch it with: {dashboard_command(args.storage)}")
    study.optimize(
        objective_for(args.env, args.steps, args.seed, args.log_dir), n_trials=args.trials
    )
    for t in study.trials:
        value = "pruned" if t.value is None else f"{t.value:.4f}"
        print(
            f"trial {t.number}: λ = {t.params['policy_action_penalty']:.2e}  online average {value}"
        )
    best = study.best_trial
    print(f"best λ = {best.params['policy_action_penalty']:.2e} (online average {best.value:.4f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
