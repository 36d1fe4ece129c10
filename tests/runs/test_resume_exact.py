"""A resumed run continues exactly: 2N straight steps == N steps, checkpoint, new process, N more.

Three processes per check, on CPU with one thread: ``straight`` learns 2N steps; ``first``
learns toward 2N and sends itself SIGTERM at step N (the checkpointer finishes the step, writes
and stops); ``second`` is a new process that resumes from the folder and learns to 2N. The
observations, actions, rewards, R̄, replay buffer and every parameter and optimizer moment must
be bitwise equal. Learning happens on both sides (``learning_starts`` < N), the learning rate
follows a schedule (so the resumed ``learn`` must continue the run's progress), and the
``-reset`` task crosses time-based resets (period 50) after the resume.

Run as a script, this file is the worker: ``python tests/runs/test_resume_exact.py MODE OUT CKPT``.
"""

from __future__ import annotations

import inspect
import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

N = 100  # steps before and after the checkpoint

#: (name, task, extra model kwargs). The interventions are added when ContinuingSAC has them.
CASES: list[tuple[str, str, dict[str, Any]]] = [
    ("noreset", "ContinuingReacher-noreset", {}),
    ("reset", "ContinuingReacher-reset", {"train_freq": 2}),
    ("hopper", "ContinuingHopper-reset", {}),
    # the authors' settings (issue 13): their state (c, the reward state term's range, RND's
    # warm-up count, the delayed actor's phase) must survive the checkpoint too
    (
        "authors",
        "ContinuingReacher-noreset",
        dict(
            alpha_toggle=True,
            alpha_toggle_period=20,
            adaptive_target_entropy=True,
            policy_delay=2,
            temperature_loss="alpha",
            network_reset_interval=70,
            network_reset_scope="agent",
            reward_action_penalty=1e-3,
            reward_state_penalty=None,
            rnd_coef=1.0,
            rnd_kwargs=dict(
                hidden_dim=16, output_dim=16, reward_normalization="std", obs_warmup_steps=5
            ),
        ),
    ),
]
INTERVENTIONS = {
    "alpha_toggle": True,
    "alpha_toggle_period": 20,
    "rnd_coef": 1.0,
    "network_reset_interval": 80,
}


def _model_kwargs(name: str, extra: dict[str, Any]) -> dict[str, Any]:
    from sb3_continuing import ContinuingSAC

    kwargs: dict[str, Any] = dict(
        learning_starts=40,
        batch_size=16,
        buffer_size=1000,
        policy_kwargs=dict(net_arch=[16]),
        seed=7,
        log_interval_steps=50,
        learning_rate=lambda progress: 1e-3 * progress,  # a schedule: progress must continue
        device="cpu",
        **extra,
    )
    if name == "reset":  # the α̃-toggle and the other interventions, where they exist
        accepted = inspect.signature(ContinuingSAC.__init__).parameters
        kwargs.update({k: v for k, v in INTERVENTIONS.items() if k in accepted})
    return kwargs


def _interventions_on() -> list[str]:
    from sb3_continuing import ContinuingSAC

    accepted = inspect.signature(ContinuingSAC.__init__).parameters
    return [k for k in INTERVENTIONS if k in accepted]


def _recorder() -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Recorder(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.steps: list[int] = []
            self.obs: list[np.ndarray] = []
            self.actions: list[np.ndarray] = []
            self.rewards: list[np.ndarray] = []
            self.dones: list[np.ndarray] = []
            self.initial_params: np.ndarray | None = None

        def _on_training_start(self) -> None:
            import torch as th

            vector = th.nn.utils.parameters_to_vector(self.model.policy.parameters())
            self.initial_params = vector.detach().numpy().copy()

        def _on_step(self) -> bool:
            self.steps.append(int(self.num_timesteps))
            self.obs.append(np.array(self.locals["new_obs"], copy=True))
            self.actions.append(np.array(self.locals["actions"], copy=True))
            self.rewards.append(np.array(self.locals["rewards"], copy=True))
            self.dones.append(np.array(self.locals["dones"], copy=True))
            return True

    return Recorder()


def _signal_at(step: int) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class SignalAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == step:
                os.kill(os.getpid(), signal.SIGTERM)
            return True

    return SignalAt()


def _summary(model: Any, recorder: Any, upto: int | None = None) -> dict[str, np.ndarray]:
    import torch as th

    keep = [i for i, s in enumerate(recorder.steps) if upto is None or s <= upto]
    out = {
        "steps": np.array([recorder.steps[i] for i in keep]),
        "obs": np.array([recorder.obs[i] for i in keep]),
        "actions": np.array([recorder.actions[i] for i in keep]),
        "rewards": np.array([recorder.rewards[i] for i in keep]),
        "dones": np.array([recorder.dones[i] for i in keep]),
        "initial_params": recorder.initial_params,
    }
    params = th.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()
    if upto is not None:  # stopped by the signal: no gradient step after the checkpoint
        out["params_at_checkpoint"] = params
    else:
        out["params"] = params
        moments = []
        for opt in (model.actor.optimizer, model.critic.optimizer):
            for state in opt.state.values():
                moments += [state["exp_avg"].flatten(), state["exp_avg_sq"].flatten()]
        out["moments"] = th.cat(moments).numpy()
        out["log_ent_coef"] = model.log_ent_coef.detach().numpy()
        out["r_bar"] = np.array([model.r_bar])
        out["num_timesteps"] = np.array([model.num_timesteps])
        buffer = model.replay_buffer
        out["buffer_actions"] = buffer.actions[: buffer.pos].copy()
        out["buffer_rewards"] = buffer.rewards[: buffer.pos].copy()
        rnd = getattr(model, "rnd", None)
        if rnd is not None:  # RND's networks and its normalizers
            out["rnd_params"] = th.nn.utils.parameters_to_vector(rnd.parameters()).detach().numpy()
            out["rnd_obs_mean"] = rnd.obs_stats.mean.detach().numpy().astype(np.float64)
            out["rnd_reward_var"] = rnd.reward_stats.var.detach().numpy().astype(np.float64)
        toggle = getattr(model, "alpha_toggle_state", None)
        if toggle is not None:
            out["toggle"] = np.array([toggle.on, toggle.switches, toggle.periods_completed])
        out["target_entropy"] = np.array([float(model.target_entropy)])
    return out


def worker(mode: str, out_dir: Path, ckpt_root: Path) -> None:
    import torch as th

    th.set_num_threads(1)
    from sb3_continuing import ContinuingSAC, make_env
    from sb3_continuing.runs.checkpoint import CheckpointCallback
    from sb3_continuing.runs.resume import resume

    for name, task, extra in CASES:
        recorder = _recorder()
        ckpt = ckpt_root / name
        if mode == "straight":
            model = ContinuingSAC("MlpPolicy", make_env(task), **_model_kwargs(name, extra))
            model.learn(2 * N, callback=recorder)
            summary = _summary(model, recorder)
        elif mode == "first":
            model = ContinuingSAC("MlpPolicy", make_env(task), **_model_kwargs(name, extra))
            checkpointer = CheckpointCallback(ckpt, interval_steps=None)
            model.learn(2 * N, callback=[recorder, _signal_at(N), checkpointer])
            assert checkpointer.interrupted == "SIGTERM", checkpointer.interrupted
            summary = _summary(model, recorder, upto=N)
        elif mode == "second":
            model = resume(ckpt, env=make_env(task), callback=recorder)
            summary = _summary(model, recorder)
        elif mode == "naive" and name == "noreset":
            # What a user gets from SB3's save/load alone: the env is reset on load. The
            # checkpoint at N by name: "second" may be writing the one at 2N meanwhile.
            from sb3_continuing.runs.checkpoint_format import _load
            from sb3_continuing.runs.checkpoint_state import restore_buffer

            folder = ckpt / f"step_{N:012d}"
            model = ContinuingSAC.load(folder / "model.zip", env=make_env(task), device="cpu")
            restore_buffer(model.replay_buffer, _load(folder / "replay_buffer.pkl"))
            model.learn(N, callback=recorder, reset_num_timesteps=False)
            summary = _summary(model, recorder)
        else:
            continue
        np.savez(out_dir / f"{mode}_{name}.npz", **summary)


def _run(mode: str, out: Path, ckpt: Path) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    env["CUDA_VISIBLE_DEVICES"] = ""
    return subprocess.Popen(
        [sys.executable, __file__, mode, str(out), str(ckpt)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait(proc: subprocess.Popen, timeout: float = 300) -> str:
    output, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, output[-3000:]
    return output


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("resume_exact")
    ckpt = out / "checkpoints"
    straight, first = _run("straight", out, ckpt), _run("first", out, ckpt)  # two cores
    _wait(straight)
    _wait(first)
    second, naive = _run("second", out, ckpt), _run("naive", out, ckpt)
    _wait(second)
    _wait(naive)
    return out


@pytest.mark.parametrize("name", [c[0] for c in CASES])
def test_resumed_run_is_bitwise_the_uninterrupted_one(runs: Path, name: str) -> None:
    straight = np.load(runs / f"straight_{name}.npz")
    first = np.load(runs / f"first_{name}.npz")
    second = np.load(runs / f"second_{name}.npz")
    # the checkpoint was taken at step N (the signal's step) and the resume starts right after
    assert first["steps"][-1] == N
    assert second["steps"][0] == N + 1
    assert straight["steps"].tolist() == list(range(1, 2 * N + 1))
    for key in ("steps", "obs", "actions", "rewards", "dones"):
        joined = np.concatenate([first[key], second[key]])
        np.testing.assert_array_equal(joined, straight[key], err_msg=key)
    for key in straight.files:
        if key not in ("steps", "obs", "actions", "rewards", "dones", "initial_params"):
            np.testing.assert_array_equal(second[key], straight[key], err_msg=key)
    assert int(second["num_timesteps"][0]) == 2 * N


def test_learning_and_resets_happen_on_both_sides(runs: Path) -> None:
    folders = sorted((runs / "checkpoints" / "reset").glob("step_*"))
    manifests = [json.loads((f / "manifest.json").read_text()) for f in folders]
    # the signal's checkpoint, and the one at the end of the resumed learn
    assert [m["step"] for m in manifests] == [N, 2 * N]
    assert [m["total_timesteps"] for m in manifests] == [2 * N, 2 * N]
    for name in ("noreset", "reset"):
        first = np.load(runs / f"first_{name}.npz")
        second = np.load(runs / f"second_{name}.npz")
        # learning_starts (40) < N: the networks moved before and after the checkpoint
        assert not np.array_equal(first["params_at_checkpoint"], first["initial_params"])
        assert not np.array_equal(second["params"], first["params_at_checkpoint"])
        np.testing.assert_array_equal(second["initial_params"], first["params_at_checkpoint"])
    # ContinuingReacher-reset: a time-based reset every 50 steps, two of them after the resume
    second = np.load(runs / "second_reset.npz")
    assert second["steps"][second["dones"][:, 0]].tolist() == [150, 200]
    assert not np.load(runs / "second_noreset.npz")["dones"].any()
    if "toggle" in second.files:  # the α̃-toggle's periods went on counting (period 20)
        assert int(second["toggle"][2]) == 2 * N // 20


def test_interventions_are_part_of_the_check() -> None:
    on = _interventions_on()
    if not on:
        pytest.skip("ContinuingSAC has no interventions yet")
    assert "alpha_toggle" in on


def test_sb3_save_and_load_alone_resets_the_embodiment(runs: Path) -> None:
    """Control: the check can fail. SB3's load resets the env; the trajectory departs."""
    straight = np.load(runs / "straight_noreset.npz")
    naive = np.load(runs / "naive_noreset.npz")
    assert naive["obs"].shape == straight["obs"][N:].shape
    assert not np.array_equal(naive["obs"], straight["obs"][N:])


if __name__ == "__main__":
    worker(sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]))
