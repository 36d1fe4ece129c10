"""Train one run from an rl-zoo style config: ``python -m sb3_continuing.train``.

.. code-block:: bash

    python -m sb3_continuing.train --env ContinuingReacher-noreset \\
        -conf zoo_configs/continuing_sac.yml --seed 0 -n 100000 --log-dir runs
    python -m sb3_continuing.train --env ContinuingHopper-reset --algo sac --preset paper \\
        -params learning_starts:5000 "policy_kwargs:dict(net_arch=[64, 64])"

Flags keep rl-baselines3-zoo's names and meaning where they exist (``--env``,
``-conf/--conf-file``, ``--algo``, ``--seed``, ``-n/--n-timesteps``, ``-f/--log-folder`` (alias
of ``--log-dir``), ``-params/--hyperparams`` (a ``policy_kwargs`` value replaces the config's),
``--progress``, ``--eval-freq``, ``--eval-episodes``, ``-tb/--tensorboard-log``, ``--device``,
``--env-kwargs``, ``--num-threads``, ``-i/--trained-agent``, ``--save-freq``, ``-optimize``,
which hands the command line over to :mod:`sb3_continuing.experiments.tune`);
``--vec-env subproc`` and ``--log-interval`` (episodes) are refused with a line that says what to
use instead. The config keys ``normalize`` and ``frame_stack`` wrap the task in SB3's
``VecNormalize`` (saved as ``vecnormalize.pkl``) and ``VecFrameStack``.

Why not rl_zoo3's ``ExperimentManager``: it runs ``policy_kwargs``, ``normalize`` and
``monitor_kwargs`` strings through ``eval`` and executes ``.py`` configs
(``rl_zoo3/exp_manager.py``), its algorithm table ``ALGOS`` is closed, and its tuning
objective is an episodic evaluation return. This module is the smallest runner that keeps its
conventions instead: the run folder ``{log_dir}/{algo}/{env}_{N}`` with N one more than the
latest, the resolved hyper-parameters in ``config.yml`` and the command line in ``args.yml``,
and the model saved at the end. Each run folder holds

- ``config.yml``: the resolved config (:meth:`~sb3_continuing.runs.config.RunConfig.to_dict`),
  which :func:`load_run_dir_config` reads back;
- ``progress.csv`` and TensorBoard event files (``continuing/*``, ``train/*``, ``time/*``);
- ``hyperparameters.json`` (every constructor setting of the model);
- ``model.zip`` (and ``vecnormalize.pkl`` with ``normalize``).

The run logic is :func:`run_experiment` (importable; the tuner and the sweep call it) and the
model set-up :func:`build_model`; the command's argument parsing
(:func:`~sb3_continuing.cli.train.parse_args`) and ``main`` are :mod:`sb3_continuing.cli.train`.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure

from sb3_continuing.common.step_metrics import DEFAULT_OBJECTIVE, StepMetrics, online_objective
from sb3_continuing.runs.checkpoint_format import checkpoint_step
from sb3_continuing.runs.config import (
    RunConfig,
    load_yaml,
)
from sb3_continuing.runs.keywords import algo_class, import_by_name, policy_for_space
from sb3_continuing.runs.literal import ConfigError

LOG_FORMATS_CLI: tuple[str, ...] = ("stdout", "csv", "tensorboard")
LOG_FORMATS_QUIET: tuple[str, ...] = ("csv", "tensorboard")
#: Steps between checkpoints of the training command (``--checkpoint-interval-steps``).
DEFAULT_CHECKPOINT_INTERVAL = 10_000

#: ``on_window(step, online objective so far) -> keep_going`` hook called after each window.
WindowHook = Callable[[int, float], bool]


@dataclass
class RunResult:
    """What a finished (or stopped) run leaves behind.

    :param run_dir: the run folder.
    :param online_average_reward: mean learning reward over every step of the run.
    :param online_average_task_reward: mean task reward over every step of the run, before the
        agent's own reward penalties.
    :param last_window: the last logged window's values (with ``"step"``).
    :param num_timesteps: steps taken.
    :param stopped: True if ``on_window`` stopped the run early.
    :param model: the trained model.
    :param interrupted: ``"SIGTERM"``/``"SIGINT"`` if a signal stopped the run after a
        checkpoint (resume it with ``--resume``), else None.
    """

    run_dir: Path
    online_average_reward: float
    last_window: dict[str, float]
    num_timesteps: int
    stopped: bool = False
    model: BaseAlgorithm | None = field(default=None, repr=False)
    interrupted: str | None = None
    online_average_task_reward: float = float("nan")

    def objective(self, name: str = DEFAULT_OBJECTIVE) -> float:
        """The run's online objective ``name``
        (:data:`~sb3_continuing.common.step_metrics.ONLINE_OBJECTIVES`)."""
        return online_objective(self, name)


def next_run_dir(parent: str | Path, name: str) -> Path:
    """rl-zoo's ``{parent}/{name}_{N}`` with N one more than the latest existing."""
    parent = Path(parent)
    latest = 0
    if parent.is_dir():
        pattern = re.compile(rf"^{re.escape(name)}_(\d+)$")
        for child in parent.iterdir():
            match = pattern.match(child.name)
            if match and child.is_dir():
                latest = max(latest, int(match.group(1)))
    return parent / f"{name}_{latest + 1}"


#: ``VecNormalize`` statistics beside ``model.zip`` (rl-zoo's file name).
VEC_NORMALIZE_FILE = "vecnormalize.pkl"


def _make_env(config: RunConfig, vec_normalize: str | Path | None = None) -> Any:
    """The task with the config's wrappers; a ``VecEnv`` with ``normalize`` or ``frame_stack``.

    :param vec_normalize: a saved ``vecnormalize.pkl`` to load the statistics from.
    """
    from wrappers import make_env

    env = make_env(config.env, **config.env_kwargs)
    for name, kwargs in config.env_wrapper:
        env = import_by_name(name, f"{config.source}: env_wrapper")(env, **kwargs)
    if config.normalize is None and config.frame_stack is None:
        return env
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    cls: Any = algo_class(config.algo)
    venv = cls._wrap_env(env)  # the algorithm's Monitor, in a DummyVecEnv
    if config.normalize is not None:
        if vec_normalize is not None:
            venv = VecNormalize.load(str(vec_normalize), venv)
        else:
            venv = VecNormalize(venv, **config.normalize)
    if config.frame_stack is not None:
        venv = VecFrameStack(venv, config.frame_stack)
    return venv


def _load_vec_normalize_settings(path: Path) -> dict[str, Any]:
    """The constructor settings of a saved ``VecNormalize`` (what a resume rebuilds it with)."""
    import pickle

    with path.open("rb") as f:
        saved = pickle.load(f)  # the user's own file, as SB3's VecNormalize.load reads it
    keys = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
    return {k: getattr(saved, k) for k in keys if hasattr(saved, k)}


def build_model(
    config: RunConfig,
    verbose: int = 0,
    *,
    device: str = "auto",
    trained_agent: str | Path | None = None,
) -> BaseAlgorithm:
    """The model of a config, on a fresh copy of its task (no logger attached yet).

    The policy comes from the task's observation space where the config's does not fit it
    (:func:`~sb3_continuing.runs.keywords.policy_for_space`: ``MultiInputPolicy`` for a ``Dict``
    space); ``config.policy`` is updated, so ``config.yml`` records the policy that ran.

    :param config: a resolved config; its ``seed`` must be set.
    :param verbose: SB3 verbosity.
    :param device: torch device (SB3's ``device``).
    :param trained_agent: continue from this saved model (rl-zoo's ``-i``): its weights,
        hyper-parameters and R̄, with the replay buffer and ``VecNormalize`` statistics saved
        beside it (``replay_buffer.pkl``, ``vecnormalize.pkl``) where they exist, on a fresh
        copy of the task.
    """
    cls: Any = algo_class(config.algo)
    if trained_agent is not None:
        path = Path(trained_agent)
        if not path.is_file():
            raise FileNotFoundError(f"-i/--trained-agent: {path} is not a saved model (.zip)")
        beside = path.parent / VEC_NORMALIZE_FILE
        if beside.is_file():  # the statistics the model was trained with, and its settings
            saved = _load_vec_normalize_settings(beside)
            config.normalize = {**saved, **(config.normalize or {})}
        env = _make_env(config, beside if beside.is_file() else None)
        model = cls.load(path, env=env, device=device, seed=config.seed, verbose=verbose)
        config.policy = policy_for_space(config.policy, env.observation_space)
        buffer = path.parent / "replay_buffer.pkl"
        if buffer.is_file():
            model.load_replay_buffer(buffer)
        return model
    env = _make_env(config)
    config.policy = policy_for_space(config.policy, env.observation_space)
    return cls(
        config.policy,
        env,
        seed=config.seed,
        verbose=verbose,
        device=device,
        **config.model_kwargs(),
    )


class _WindowWatcher(BaseCallback):
    """Calls ``on_window`` with the online ``objective`` whenever a new logging window has been
    recorded."""

    def __init__(
        self, source: Callable[[], Any], on_window: WindowHook, objective: str = DEFAULT_OBJECTIVE
    ) -> None:
        super().__init__()
        self._source = source
        self._on_window = on_window
        self._objective = objective
        self._last_step = -1.0
        self.stopped = False

    def report_last(self) -> None:
        """Report a window recorded after the last callback call (at the run's final step)."""
        metrics = self._source()
        step = metrics.last_window.get("step", -1.0)
        if step > self._last_step:
            self._last_step = step
            self._on_window(int(step), online_objective(metrics, self._objective))

    def _on_step(self) -> bool:
        metrics = self._source()
        step = metrics.last_window.get("step", -1.0)
        if step > self._last_step:
            self._last_step = step
            if not self._on_window(int(step), online_objective(metrics, self._objective)):
                self.stopped = True
                return False
        return True


def _config_callbacks(config: RunConfig, run_dir: Path) -> list[BaseCallback]:
    callbacks = []
    for name, kwargs in config.callback:
        cls = import_by_name(name, f"{config.source}: callback")
        callbacks.append(cls(**kwargs))
    return callbacks


def video_callback(every_steps: int, run_dir: Path) -> BaseCallback:
    """``sb3_continuing.runs.video.VideoRecorderCallback`` writing into ``run_dir/videos``."""
    try:
        from sb3_continuing.runs.video import VideoRecorderCallback
    except ImportError as exc:
        raise ConfigError(
            f"--video-every needs sb3_continuing.runs.video.VideoRecorderCallback ({exc})"
        ) from None
    cb: BaseCallback = VideoRecorderCallback(every_steps, video_dir=str(run_dir / "videos"))
    return cb


def write_run_files(config: RunConfig, run_dir: Path, model: BaseAlgorithm | None = None) -> None:
    """``config.yml`` (resolved config) and, for a model with ``hyperparameters()``, its JSON."""
    run_dir.mkdir(parents=True, exist_ok=True)
    with (run_dir / "config.yml").open("w") as f:
        yaml.safe_dump(config.to_dict(), f, sort_keys=False)
    hyper = getattr(model, "hyperparameters", None)
    if callable(hyper):
        with (run_dir / "hyperparameters.json").open("w") as f:
            json.dump(hyper(), f, indent=2, sort_keys=True, default=str)


def load_run_dir_config(run_dir: str | Path) -> RunConfig:
    """The :class:`~sb3_continuing.runs.config.RunConfig` stored in a run folder's
    ``config.yml``."""
    path = Path(run_dir) / "config.yml"
    return RunConfig.from_dict(load_yaml(path), str(path))


def run_experiment(
    config: RunConfig,
    log_dir: str | Path = "runs",
    run_dir: str | Path | None = None,
    *,
    progress_bar: bool = False,
    video_every: int | None = None,
    callbacks: Sequence[BaseCallback] = (),
    on_window: WindowHook | None = None,
    objective: str = DEFAULT_OBJECTIVE,
    log_formats: Sequence[str] = LOG_FORMATS_QUIET,
    save_model: bool = True,
    verbose: int = 0,
    checkpoint_interval_steps: int | None = None,
    resume: str | Path | None = None,
    tensorboard_log: str | Path | None = None,
    device: str = "auto",
    trained_agent: str | Path | None = None,
) -> RunResult:
    """Train one run and write its folder.

    >>> from sb3_continuing.runs.config import load_run_config
    >>> cfg = load_run_config("ContinuingReacher-noreset", n_timesteps=200, seed=0, hyperparams={
    ...     "learning_starts": 50, "batch_size": 32, "log_interval_steps": 100,
    ...     "policy_kwargs": {"net_arch": [32, 32]}})
    >>> result = run_experiment(cfg, log_dir="/tmp/sb3c_doctest")  # doctest: +SKIP
    >>> sorted(p.name for p in result.run_dir.iterdir())  # doctest: +SKIP
    ['config.yml', 'events.out...', 'hyperparameters.json', 'model.zip', 'progress.csv']

    :param config: the resolved config (its seed is drawn if None, and recorded).
    :param log_dir: parent of ``{algo}/{env}_{N}`` when ``run_dir`` is None.
    :param run_dir: the run folder itself (the sweep names it by setting and seed).
    :param progress_bar: show SB3's progress bar.
    :param video_every: record a video every this many steps (``sb3_continuing.runs.video``).
    :param callbacks: further callbacks (e.g. a checkpointer).
    :param on_window: called after every logging window with ``(step, online average so
        far)``; returning False stops the run (the tuner's pruning hook).
    :param objective: what ``on_window`` is given: ``"avg_reward"`` (the learning reward) or
        ``"avg_task_reward"`` (the task's, before the agent's reward penalties).
    :param log_formats: SB3 logger formats.
    :param save_model: write ``model.zip`` at the end.
    :param verbose: SB3 verbosity.
    :param checkpoint_interval_steps: write the whole learning state to
        ``{run_dir}/checkpoints`` every this many steps, at the end and on SIGTERM/SIGINT
        (:mod:`sb3_continuing.runs.checkpoint`); 0: only at the end and on a signal; ``None``: no
        checkpoints (with ``resume``: the resumed run's interval).
    :param resume: continue the run of this folder (run folder, its ``checkpoints`` or one
        checkpoint) from its newest intact checkpoint, up to ``config.n_timesteps``
        (:func:`sb3_continuing.runs.resume.resume_run`).
    :param tensorboard_log: write the TensorBoard events into
        ``{tensorboard_log}/{env}/{algo}_{N}`` instead of the run folder (rl-zoo's ``-tb``;
        recorded in ``config.yml``, so a resume writes there too).
    :param device: torch device (SB3's ``device``).
    :param trained_agent: continue from this saved model (rl-zoo's ``-i``, see
        :func:`build_model`) in a new run folder.
    :raises ValueError: for bad input (unknown task, bad values...). Whatever ends the run,
        a raise from ``learn`` included, its log files and environment are closed and its
        checkpoint callback gives back the signal handlers and the folder lock.
    """
    if config.n_timesteps <= 0:
        raise ValueError(f"n_timesteps must be positive, got {config.n_timesteps}")
    online_objective(StepMetrics(), objective)  # an unknown name fails here, not after a window
    if config.seed is None:
        config.seed = int(np.random.SeedSequence().generate_state(1)[0] % (2**31 - 1))
    folder = (
        Path(run_dir)
        if run_dir is not None
        else next_run_dir(Path(log_dir) / config.algo, config.env)
    )
    if video_every is not None:
        if video_every <= 0:
            raise ValueError(f"--video-every must be a positive number of steps, got {video_every}")
        config.env_kwargs.setdefault("render_mode", "rgb_array")  # the recorder renders
    if tensorboard_log is not None and resume is None:
        number = folder.name.rpartition("_")[2]
        config.extra["tensorboard_log"] = str(
            Path(tensorboard_log) / config.env / f"{config.algo}_{number}"
        )
    if trained_agent is not None:
        config.extra["trained_agent"] = str(trained_agent)
    tb_dir = config.extra.get("tensorboard_log")
    formats = [f for f in log_formats if not (tb_dir and f == "tensorboard")]
    if resume is not None:  # the model, simulator and logs of the checkpoint (no env reset)
        from sb3_continuing.runs.checkpoint import PENDING
        from sb3_continuing.runs.resume import resume_run

        model, folder, previous = resume_run(resume, _make_env(config), formats, device=device)
        if checkpoint_interval_steps is None:  # keep the run's own schedule
            checkpoint_interval_steps = previous or 0
        if verbose:
            print(f"resumed from step {model.num_timesteps} ({PENDING[model]['checkpoint']})")
    else:
        model = build_model(config, verbose=verbose, device=device, trained_agent=trained_agent)
        folder.mkdir(parents=True, exist_ok=True)
        model.set_logger(configure(str(folder), formats))
    if tb_dir and "tensorboard" in log_formats:
        from sb3_continuing.runs.resume import open_logger

        step = int(model.num_timesteps) if resume is not None else None
        tensorboard = open_logger(tb_dir, ["tensorboard"], resume_step=step).output_formats
        model.logger.output_formats.extend(tensorboard)
    checkpointer = None
    start = time.time()
    try:  # from here on the model's logger and env are open: closed in finally
        write_run_files(config, folder, model)
        parts = _RunCallbacks(config, folder, model, callbacks, video_every, on_window, objective)
        metrics, watcher = parts.metrics, parts.watcher
        if checkpoint_interval_steps is not None or resume is not None:
            from sb3_continuing.runs.checkpoint import CheckpointCallback

            checkpointer = CheckpointCallback(
                folder / "checkpoints", checkpoint_interval_steps or None
            )
            parts.callbacks.append(checkpointer)  # last: it restores the others' schedules
        model.learn(
            config.n_timesteps - (model.num_timesteps if resume is not None else 0),
            callback=CallbackList(parts.callbacks),
            progress_bar=progress_bar,
            reset_num_timesteps=resume is None,
            **parts.learn_kwargs,
        )
        if watcher is not None and not watcher.stopped:
            watcher.report_last()  # the window logged on the last step comes after the callbacks
        if save_model:
            model.save(str(folder / "model.zip"))
            vec_normalize = model.get_vec_normalize_env()
            if vec_normalize is not None:  # beside the model, as the rl-zoo does
                vec_normalize.save(str(folder / VEC_NORMALIZE_FILE))
    except FloatingPointError as exc:  # NonFiniteTrainingError: name the last good checkpoint
        if checkpointer is not None and hasattr(exc, "with_checkpoint"):
            last = checkpointer.last_checkpoint
            raise exc.with_checkpoint(str(last) if last else None) from None
        raise
    finally:  # also after a raise, for a process that goes on (a sweep worker's next trial)
        if checkpointer is not None:
            checkpointer.release()  # SB3's SAC skips _on_training_end on a raise
        model.logger.close()
        env = model.get_env()
        if env is not None:
            env.close()
    steps = int(model.num_timesteps)
    if checkpointer is not None and checkpointer.interrupted and checkpointer.last_checkpoint:
        # SB3 counts the step on which the signal stopped learn, but drops its transition:
        # the run stands where its checkpoint does (what --resume continues from)
        steps = checkpoint_step(checkpointer.last_checkpoint) or steps
    result = RunResult(
        run_dir=folder,
        online_average_reward=float(metrics.online_average_reward),
        online_average_task_reward=float(metrics.online_average_task_reward),
        last_window=dict(metrics.last_window),
        num_timesteps=steps,
        stopped=bool(watcher is not None and watcher.stopped),
        model=model,
        interrupted=checkpointer.interrupted if checkpointer is not None else None,
    )
    if verbose:
        print(
            f"run {folder}: {result.num_timesteps} steps in {time.time() - start:.1f} s, "
            f"online average reward {result.online_average_reward:.4f}"
        )
    return result


class _RunCallbacks:
    """The callbacks of one run but its checkpoint callback: the episodic baseline's metrics,
    the config's callbacks, the video recorder, the caller's, the pruning hook's watcher."""

    def __init__(
        self,
        config: RunConfig,
        folder: Path,
        model: Any,
        callbacks: Sequence[BaseCallback],
        video_every: int | None,
        on_window: WindowHook | None,
        objective: str = DEFAULT_OBJECTIVE,
    ) -> None:
        self.callbacks: list[BaseCallback] = []
        self.metrics: Any = model
        self.learn_kwargs: dict[str, Any] = {}
        if config.algo == "sac":
            from sb3_continuing.common.step_metrics import ContinuingMetricsCallback

            interval = int(config.hyperparams.get("log_interval_steps", 1000))
            self.metrics = ContinuingMetricsCallback(log_interval_steps=interval)
            self.callbacks.append(self.metrics)
            # no episode-end dumps between the step schedule
            self.learn_kwargs["log_interval"] = None
        self.callbacks += _config_callbacks(config, folder)
        if video_every is not None:
            self.callbacks.append(video_callback(video_every, folder))
        self.callbacks += list(callbacks)
        self.watcher: _WindowWatcher | None = None
        if on_window is not None:
            self.watcher = _WindowWatcher(lambda: self.metrics, on_window, objective)
            self.callbacks.append(self.watcher)


def resume_command(run_dir: str | Path) -> str:
    """The command that continues an interrupted run, runnable as printed: this environment's
    Python by its path (``make demo`` installs into ``.venv`` without activating it, so a bare
    ``python`` may lack the packages), e.g. ``.venv/bin/python -m sb3_continuing.train --resume
    runs/continuing_sac/ContinuingReacher-noreset_1``.

    :param run_dir: the run folder.
    """
    import shlex

    from sb3_continuing.runs.command_line import script_command

    return (
        f"{script_command('python')} -m sb3_continuing.train --resume {shlex.quote(str(run_dir))}"
    )
