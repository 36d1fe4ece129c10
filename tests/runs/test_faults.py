"""Faults: SIGTERM / SIGINT stop cleanly with a checkpoint, SIGKILL (between checkpoints and in
the middle of writing one) loses at most one interval, NaN or inf stops training with a message
naming the quantity and the step and leaves the last good checkpoint.

Run as a script, this file is the SIGKILL worker: ``python tests/runs/test_faults.py CKPT PROGRESS
SLOW_AT`` trains ContinuingReacher with a checkpoint every 50 steps and writes its step to
PROGRESS after every step (by rename, so a kill never leaves it empty); the checkpoint at step
SLOW_AT (if > 0) pauses in the middle of its write and announces it in PROGRESS.writing.
"""

from __future__ import annotations

import fcntl
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.common.nan_guard import NonFiniteTrainingError
from sb3_continuing.runs.checkpoint import (
    CheckpointCallback,
    latest_checkpoint,
    list_checkpoints,
    write_checkpoint,
)
from sb3_continuing.runs.resume import load_checkpoint, resume

INTERVAL = 50
TINY = dict(
    learning_starts=20,
    batch_size=8,
    buffer_size=500,
    policy_kwargs=dict(net_arch=[4]),
    seed=0,
    log_interval_steps=50,
    device="cpu",
)


class At(BaseCallback):
    """Run ``action(model)`` in ``_on_step`` when ``num_timesteps == step``."""

    def __init__(self, step: int, action: Any) -> None:
        super().__init__()
        self.step, self.action = step, action

    def _on_step(self) -> bool:
        if self.num_timesteps == self.step:
            self.action(self.model)
        return True


class NaNRewardEnv(CountingEnv):
    """CountingEnv whose reward is NaN on step ``bad_step`` (counted from the first reset)."""

    def __init__(self, bad_step: int) -> None:
        super().__init__()
        self.bad_step = bad_step
        self.steps = 0

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.steps += 1
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, math.nan if self.steps == self.bad_step else reward, terminated, truncated, info


# ----------------------------------------------------------------------------- signals
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_finishes_the_step_writes_and_stops(tmp_path: Path, signum: int) -> None:
    before = signal.getsignal(signum)
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    checkpointer = CheckpointCallback(tmp_path, interval_steps=1000)
    send = At(40, lambda m: os.kill(os.getpid(), signum))
    model.learn(10_000, callback=[send, checkpointer])  # returns: no KeyboardInterrupt
    assert checkpointer.interrupted == signal.Signals(signum).name
    assert [p.name for p in list_checkpoints(tmp_path)] == ["step_000000000040"]
    assert model.num_timesteps == 41  # the step that saw the stop was not trained on
    assert signal.getsignal(signum) is before  # handlers given back
    resumed = load_checkpoint(tmp_path, env=CountingEnv())
    assert resumed.num_timesteps == 40
    assert resumed.replay_buffer.pos == 40


def test_a_second_signal_acts_as_usual(tmp_path: Path) -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)

    def twice(_: Any) -> None:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)

    # "as usual" is Python's own handler; a test run started in the background (`make test &`,
    # nohup) inherits SIGINT ignored, and the second signal would then be ignored, as usual there
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            model.learn(1000, callback=[At(30, twice), CheckpointCallback(tmp_path, 1000)])
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, inherited)


# ----------------------------------------------------------------------------- NaN and inf
def test_nan_reward_stops_at_the_loss_and_keeps_the_good_checkpoint(tmp_path: Path) -> None:
    model = ContinuingSAC("MlpPolicy", NaNRewardEnv(bad_step=70), **TINY)
    with pytest.raises(NonFiniteTrainingError) as info:
        model.learn(1000, callback=CheckpointCallback(tmp_path, interval_steps=INTERVAL))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("train/critic_loss is nan at step 70: training stopped")
    assert info.value.step == 70
    good = latest_checkpoint(tmp_path)
    assert good.name == "step_000000000050"
    loaded = load_checkpoint(good, env=NaNRewardEnv(bad_step=70))
    assert math.isfinite(loaded.r_bar)
    assert all(bool(th.isfinite(p).all()) for p in loaded.policy.parameters())


def test_the_update_itself_stops_before_the_optimizer_step() -> None:
    """Without any callback: ContinuingSAC checks each loss before its optimizer step."""
    model = ContinuingSAC("MlpPolicy", NaNRewardEnv(bad_step=30), **TINY)
    before = [p.detach().clone() for p in model.critic.parameters()]
    model.learn(29)
    trained = [p.detach().clone() for p in model.critic.parameters()]
    assert any(not th.equal(a, b) for a, b in zip(before, trained, strict=True))
    with pytest.raises(NonFiniteTrainingError, match=r"^train/critic_loss is nan at step 30"):
        model.learn(10, reset_num_timesteps=False)
    # the critic step with the NaN loss was not taken
    for a, b in zip(trained, model.critic.parameters(), strict=True):
        assert th.equal(a, b.detach())


def test_nan_before_learning_starts_is_caught_at_the_checkpoint(tmp_path: Path) -> None:
    model = ContinuingSAC(
        "MlpPolicy", NaNRewardEnv(bad_step=70), **{**TINY, "learning_starts": 500}
    )
    with pytest.raises(NonFiniteTrainingError, match=r"^r_bar is nan at step 100: training stop"):
        model.learn(1000, callback=CheckpointCallback(tmp_path, interval_steps=INTERVAL))
    assert [p.name for p in list_checkpoints(tmp_path)] == ["step_000000000050"]


def test_poisoned_parameter_stops_training(tmp_path: Path) -> None:
    def poison(model: Any) -> None:
        with th.no_grad():
            next(model.critic.parameters()).view(-1)[0] = math.inf

    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    with pytest.raises(NonFiniteTrainingError, match=r" at step 6[0-9]: training stopped"):
        model.learn(
            1000, callback=[At(60, poison), CheckpointCallback(tmp_path, interval_steps=INTERVAL)]
        )
    assert latest_checkpoint(tmp_path).name == "step_000000000050"


def test_no_checkpoint_of_a_broken_model(tmp_path: Path) -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), **TINY)
    model.learn(30)
    with th.no_grad():
        model.actor.mu.weight[0, 0] = -math.inf
    with pytest.raises(NonFiniteTrainingError, match=r"^parameter actor\.mu\.weight is -inf at"):
        write_checkpoint(model, tmp_path)
    assert list_checkpoints(tmp_path) == []
    assert not list(tmp_path.glob(".tmp-*"))


# ----------------------------------------------------------------------------- a raise
def _raise_at(step: int) -> At:
    def fail(_: Any) -> None:
        raise RuntimeError("an environment broke")

    return At(step, fail)


def _lock_is_free(directory: Path) -> bool:
    """Whether a second open file can take the folder's lock now (flock locks belong to the
    open file, so this tells within one process as between two)."""
    fd = os.open(directory / ".lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    finally:
        os.close(fd)
    return True


SAC_TINY = {k: v for k, v in TINY.items() if k != "log_interval_steps"}
RAISES: dict[str, Any] = {
    # ContinuingSAC's own update refuses the NaN loss (SB3 then skips _on_training_end)
    "update": lambda: (
        ContinuingSAC("MlpPolicy", NaNRewardEnv(70), **TINY),
        [],
        NonFiniteTrainingError,
    ),
    # SB3's SAC: the checkpoint callback's own loss check raises
    "sac-callback": lambda: (
        SAC("MlpPolicy", NaNRewardEnv(70), **SAC_TINY),
        [],
        NonFiniteTrainingError,
    ),
    # another callback raises
    "other": lambda: (
        ContinuingSAC("MlpPolicy", CountingEnv(), **TINY),
        [_raise_at(60)],
        RuntimeError,
    ),
}


@pytest.mark.parametrize("case", RAISES)
def test_a_raise_in_learn_gives_back_the_handlers_and_the_lock(tmp_path: Path, case: str) -> None:
    model, others, error = RAISES[case]()
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(error):
        model.learn(1000, callback=[*others, CheckpointCallback(tmp_path, interval_steps=INTERVAL)])
    assert {s: signal.getsignal(s) for s in before} == before
    assert _lock_is_free(tmp_path)
    assert latest_checkpoint(tmp_path).name == "step_000000000050"


def test_a_refused_folder_gives_back_the_lock(tmp_path: Path) -> None:
    """The refusal comes from the callback's training start; with SB3's SAC nothing else
    would release the lock."""
    ContinuingSAC("MlpPolicy", CountingEnv(), **TINY).learn(
        10, callback=CheckpointCallback(tmp_path, interval_steps=5)
    )
    with pytest.raises(ValueError, match="holds checkpoints of another run"):
        SAC("MlpPolicy", CountingEnv(), **SAC_TINY).learn(
            10, callback=CheckpointCallback(tmp_path, interval_steps=5)
        )
    assert _lock_is_free(tmp_path)


def test_a_raise_in_a_resumed_sac_run_gives_back_the_handlers_and_the_lock(tmp_path: Path) -> None:
    """resume() makes its own checkpoint callback, which the caller cannot release."""
    SAC("MlpPolicy", CountingEnv(), **SAC_TINY).learn(
        60, callback=CheckpointCallback(tmp_path, interval_steps=INTERVAL)
    )
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(RuntimeError, match="an environment broke"):
        resume(tmp_path, env=CountingEnv(), total_timesteps=200, callback=_raise_at(80))
    assert {s: signal.getsignal(s) for s in before} == before
    assert _lock_is_free(tmp_path)


# ----------------------------------------------------------------------------- SIGKILL
def worker(ckpt: Path, progress: Path, slow_at: int) -> None:
    import sb3_continuing.runs.checkpoint as checkpoint_module

    th.set_num_threads(1)
    fsync = checkpoint_module._fsync_path

    def slow_fsync(path: Path) -> None:  # pause in the middle of the checkpoint at slow_at
        if path.name == "state.pkl" and path.parent.name.startswith(f".tmp-step_{slow_at:012d}"):
            Path(f"{progress}.writing").write_text(str(slow_at))
            time.sleep(3600)  # until the kill, however late it comes
        fsync(path)

    checkpoint_module._fsync_path = slow_fsync

    class Progress(BaseCallback):
        # written aside and renamed: a SIGKILL between write_text's truncate and its write
        # would otherwise leave an empty file, read back as step 0
        def _on_step(self) -> bool:
            aside = progress.with_name(f"{progress.name}.new")
            aside.write_text(f"{self.num_timesteps}\n")
            os.replace(aside, progress)
            return True

    model = ContinuingSAC("MlpPolicy", make_env("ContinuingReacher-noreset"), **TINY)
    model.learn(100_000, callback=[Progress(), CheckpointCallback(ckpt, INTERVAL, keep=3)])


def _spawn(ckpt: Path, progress: Path, slow_at: int) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    tests = Path(__file__).resolve().parents[1]  # toy_envs
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).parent), str(tests), env.get("PYTHONPATH", "")]
    )
    return subprocess.Popen(
        [sys.executable, __file__, str(ckpt), str(progress), str(slow_at)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(predicate: Any, proc: subprocess.Popen, timeout: float = 240) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"worker ended early: {proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("worker too slow")
        time.sleep(0.01)


def _step(progress: Path) -> int:
    try:
        return int(progress.read_text().strip() or 0)
    except (FileNotFoundError, ValueError):
        return 0


def test_sigkill_loses_at_most_one_interval(tmp_path: Path) -> None:
    between = (tmp_path / "between", tmp_path / "between.progress")
    writing = (tmp_path / "writing", tmp_path / "writing.progress")
    p_between = _spawn(*between, slow_at=0)
    p_writing = _spawn(*writing, slow_at=150)
    # one is killed between two checkpoints, the other in the middle of writing the third
    _wait_for(lambda: _step(between[1]) >= 130, p_between)
    p_between.send_signal(signal.SIGKILL)
    _wait_for(lambda: Path(f"{writing[1]}.writing").exists(), p_writing)
    p_writing.send_signal(signal.SIGKILL)
    p_between.wait()
    p_writing.wait()
    assert p_between.returncode == p_writing.returncode == -signal.SIGKILL

    for ckpt, progress in (between, writing):
        reached = _step(progress)
        resumed = load_checkpoint(ckpt, env=make_env("ContinuingReacher-noreset"))
        lost = reached - resumed.num_timesteps
        assert resumed.num_timesteps % INTERVAL == 0
        assert 0 <= lost <= INTERVAL, (ckpt.name, reached, resumed.num_timesteps)
        print(
            f"\nSIGKILL {ckpt.name}: reached step {reached}, resumed from {resumed.num_timesteps}"
        )
        # the run goes on from there; the next checkpoint replaces the partial folder
        resumed.learn(
            INTERVAL, reset_num_timesteps=False, callback=CheckpointCallback(ckpt, INTERVAL)
        )
        assert not list(ckpt.glob(".tmp-*"))
        assert latest_checkpoint(ckpt).name == f"step_{resumed.num_timesteps:012d}"
    # the mid-write kill: the checkpoint at 150 was never visible, 100 was used
    assert _step(writing[1]) == 150
    assert (writing[0] / "step_000000000100").is_dir()


if __name__ == "__main__":
    worker(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))
