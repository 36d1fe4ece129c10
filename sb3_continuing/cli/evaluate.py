"""Evaluate a trained run over a number of steps: ``python -m sb3_continuing.evaluate``.

.. code-block:: bash

    python -m sb3_continuing.evaluate runs/continuing_sac/ContinuingReacher-noreset_1 --steps 5000
    python -m sb3_continuing.evaluate RUN_DIR --steps 2000 --env ContinuingReacher-reset --video

The rl-zoo's ``enjoy`` for tasks that never end: it counts steps, not episodes (SB3's
``evaluate_policy`` waits for episodes and never returns on a ``-noreset`` task). ``RUN_DIR`` is
a folder that ``python -m sb3_continuing.train`` wrote: the task and its wrappers are built from
its ``config.yml`` and the policy is its ``model.zip``, or, if the run has none yet (it was
stopped, or is still running), its newest intact checkpoint. The policy acts for ``--steps``
steps with its mean action (``--deterministic``, the default, as the rl-zoo does for SAC; or
``--stochastic``), the task resets only itself, and the values of
:func:`~sb3_continuing.runs.evaluation.evaluate_continuing` are printed: average reward, average
original reward, goal reaches, state-based and time-based resets.

``--env`` evaluates on another task of the same spaces, e.g. the ``-reset`` twin of a
``-noreset`` run (deployed performance). ``--video`` writes the whole evaluation as an mp4
(``RUN_DIR/videos/evaluate_step_<N>.mp4``, N the model's training steps; MuJoCo tasks need
``MUJOCO_GL=egl`` on a headless machine).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_continuing.runs.command_line import ArgumentParser, run_main, wants_verbose

PROG = "python -m sb3_continuing.evaluate"

#: Printed names of :func:`~sb3_continuing.runs.evaluation.evaluate_continuing`'s values, in order.
LABELS: dict[str, str] = {
    "avg_reward": "average reward (per step)",
    "avg_original_reward": "average original reward (per step)",
    "goal_reaches": "goal reaches",
    "state_resets": "state-based resets",
    "time_resets": "time-based resets",
    "return_original": "return between resets (original reward)",
}


def build_parser() -> ArgumentParser:
    p = ArgumentParser(
        prog=PROG,
        description="Evaluate a run folder's policy over N steps of its task (no episodes needed).",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by the train command")
    p.add_argument(
        "--steps",
        "-n",
        "--n-timesteps",
        dest="steps",
        type=int,
        default=1000,
        help="steps to evaluate (default 1000)",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--deterministic",
        dest="deterministic",
        action="store_true",
        default=True,
        help="act with the policy's mean action (the default)",
    )
    mode.add_argument(
        "--stochastic",
        dest="deterministic",
        action="store_false",
        help="sample actions from the policy instead",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the task's first reset (default 0)")
    p.add_argument(
        "--env",
        default=None,
        help="evaluate on this task instead of the run's (same spaces), e.g. its -reset twin",
    )
    p.add_argument(
        "--load-last-checkpoint",
        dest="load_last_checkpoint",
        action="store_true",
        help="use the newest checkpoint even if the run has a model.zip",
    )
    p.add_argument(
        "--video",
        action="store_true",
        help="write the evaluation as an mp4 into RUN_DIR/videos",
    )
    p.add_argument(
        "--video-length",
        dest="video_length",
        type=int,
        default=None,
        help="frames of the video (default: the whole evaluation)",
    )
    p.add_argument("--verbose", action="store_true", help="tracebacks for errors")
    return p


def model_path(run_dir: Path, load_last_checkpoint: bool = False) -> Path:
    """The policy of a run folder: ``model.zip``, else the newest intact checkpoint's.

    :param run_dir: the run folder.
    :param load_last_checkpoint: prefer the newest checkpoint to ``model.zip``.
    :raises FileNotFoundError: if the folder has neither.
    """
    from sb3_continuing.runs.checkpoint_format import MODEL_FILE, latest_checkpoint

    final = run_dir / "model.zip"
    if final.is_file() and not load_last_checkpoint:
        return final
    if (run_dir / "checkpoints").is_dir():
        try:
            return latest_checkpoint(run_dir / "checkpoints") / MODEL_FILE
        except FileNotFoundError:
            pass
    if final.is_file():
        return final  # --load-last-checkpoint, but there is none
    raise FileNotFoundError(
        f"{run_dir} has neither a model.zip nor a checkpoint (checkpoints/step_*): "
        "the run saved no policy yet"
    )


def _check_run_dir(run_dir: Path) -> None:
    if not run_dir.exists():
        raise FileNotFoundError(f"run folder {run_dir} does not exist")
    if not run_dir.is_dir():
        raise FileNotFoundError(f"{run_dir} is not a folder (give the run folder, not a file)")
    if not (run_dir / "config.yml").is_file():
        raise FileNotFoundError(
            f"{run_dir} has no config.yml: not a run folder of python -m sb3_continuing.train "
            "(it holds config.yml and model.zip)"
        )


def evaluate_run(
    run_dir: str | Path,
    n_steps: int,
    *,
    deterministic: bool = True,
    seed: int | None = 0,
    env: str | None = None,
    load_last_checkpoint: bool = False,
    video: bool = False,
    video_length: int | None = None,
) -> dict[str, Any]:
    """Evaluate a run folder's policy on its task (see the module docstring).

    :param run_dir: a folder written by ``python -m sb3_continuing.train``.
    :param n_steps: steps to evaluate.
    :param deterministic: act with the policy's mean action.
    :param seed: seed of the task's first reset.
    :param env: another task name to evaluate on (default: the run's ``config.yml``'s).
    :param load_last_checkpoint: use the newest checkpoint even if there is a ``model.zip``.
    :param video: write the evaluation to ``RUN_DIR/videos/evaluate_step_<N>.mp4``.
    :param video_length: at most this many frames in the video (``None``: all).
    :return: :func:`~sb3_continuing.runs.evaluation.evaluate_continuing`'s values, and ``model``
        (the file loaded), ``env`` (the task), ``num_timesteps`` (the model's training
        steps), ``video`` (the mp4, or ``None``).
    """
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.utils import check_for_correct_spaces

    from sb3_continuing.runs.driver import _make_env, load_run_dir_config
    from sb3_continuing.runs.evaluation import evaluate_continuing
    from sb3_continuing.runs.keywords import algo_class

    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps <= 0:
        raise ValueError(f"--steps must be a positive number of steps, got {n_steps!r}")
    if video_length is not None and video_length <= 0:
        raise ValueError(f"--video-length must be a positive number of frames, got {video_length}")
    folder = Path(run_dir)
    _check_run_dir(folder)
    config = load_run_dir_config(folder)
    path = model_path(folder, load_last_checkpoint)
    if env is not None:
        from wrappers import get_spec

        get_spec(env)  # an unknown name: one line that suggests the closest
        config.env = env
    if video:
        config.env_kwargs["render_mode"] = "rgb_array"
    cls: type[BaseAlgorithm] = algo_class(config.algo)
    task = _make_env(config)
    video_path = None
    try:
        try:
            # loaded with its task: a HerReplayBuffer model needs one to be built at all
            model = cls.load(str(path), env=task, device="cpu")
            check_for_correct_spaces(task, model.observation_space, model.action_space)
        except ValueError as exc:
            raise ValueError(f"{config.env} does not fit the model of {path}: {exc}") from None
        if video:
            from sb3_continuing.runs.video import RecordMp4

            video_path = folder / "videos" / f"evaluate_step_{model.num_timesteps:09d}.mp4"
            task = RecordMp4(task, str(video_path), max_frames=video_length)
        result: dict[str, Any] = dict(
            evaluate_continuing(model, task, n_steps, deterministic=deterministic, seed=seed)
        )
    finally:
        task.close()
    result.update(
        model=str(path),
        env=config.env,
        num_timesteps=int(model.num_timesteps),
        video=str(video_path) if video_path is not None else None,
    )
    return result


def format_result(result: dict[str, Any], deterministic: bool = True) -> str:
    """The lines that the command prints for :func:`evaluate_run`'s result."""
    lines = [
        f"{result['model']} (trained {result['num_timesteps']} steps) on {result['env']}, "
        f"{int(result['steps'])} steps, {'deterministic' if deterministic else 'stochastic'}:"
    ]
    width = max(len(label) for label in LABELS.values())
    for key, label in LABELS.items():
        value = result[key]
        shown = f"{value:.4f}" if key.startswith(("avg", "return")) else f"{int(value)}"
        lines.append(f"  {label:<{width}}  {shown}")
    if result.get("video"):
        lines.append(f"  video: {result['video']}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_continuing.evaluate``."""

    def body() -> int:
        args = build_parser().parse_args(argv)
        start = time.time()
        result = evaluate_run(
            args.run_dir,
            args.steps,
            deterministic=args.deterministic,
            seed=args.seed,
            env=args.env,
            load_last_checkpoint=args.load_last_checkpoint,
            video=args.video,
            video_length=args.video_length,
        )
        print(format_result(result, args.deterministic))
        print(f"  ({time.time() - start:.1f} s)")
        return 0

    return run_main(PROG, body, wants_verbose(argv))


if __name__ == "__main__":
    sys.exit(main())
