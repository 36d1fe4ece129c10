"""Code written for SB3's SAC runs with ContinuingSAC: small buffers, n-step returns, HER.

(Every ``net_arch`` that SB3 accepts: ``tests/sac/test_fast_update.py``.)
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from toy_envs import ScriptedResetsEnv

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.cli.train import main
from sb3_continuing.common.buffers import CompactReplayBuffer
from sb3_continuing.runs.config import load_run_config
from sb3_continuing.runs.driver import load_run_dir_config
from sb3_continuing.runs.keywords import replay_buffer_class
from sb3_continuing.runs.literal import ConfigError

SMALL = dict(policy_kwargs=dict(net_arch=[32]), seed=0)


# ---------------------------------------------------------------- a buffer smaller than a batch
@pytest.mark.parametrize("buffer_class", [None, ReplayBuffer])
def test_a_buffer_smaller_than_the_batch_trains_as_in_sac(buffer_class) -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        "Pendulum-v1",
        buffer_size=64,
        learning_starts=50,
        replay_buffer_class=buffer_class,
        **SMALL,
    )
    assert model.batch_size == 256
    model.learn(300)
    assert model.replay_buffer.full  # it wrapped around and went on sampling with replacement
    assert model._n_updates == 250


def test_a_config_may_set_a_buffer_smaller_than_the_batch() -> None:
    cfg = load_run_config("ContinuingReacher-noreset", hyperparams={"buffer_size": 100})
    assert (cfg.hyperparams["buffer_size"], cfg.hyperparams["batch_size"]) == (100, 256)


# ------------------------------------------------------------------------------ n-step returns
# 12 steps of ScriptedResetsEnv: transition i has reward i + 1; step 4 (i = 3) is a state-based
# reset, step 8 (i = 7) a time-based one; γ = 0.5, n = 3. By hand, for the samples i below:
# (Σ_{k<m} γ^k·r_{i+k}, γ^m, next state of transition i+m−1)
N_STEP_SAMPLES = {
    0: (1 + 0.5 * 2 + 0.25 * 3, 0.125, [3, 0]),
    2: (3 + 0.5 * 4 + 0.25 * 5, 0.125, [5, 1]),  # runs on through the state-based reset
    6: (7 + 0.5 * 8, 0.25, [8, 1]),  # stops at the time-based reset, at its s_T
    7: (8, 0.5, [8, 1]),
    10: (11 + 0.5 * 12, 0.25, [12, 2]),  # stops at the newest transition
    11: (12, 0.5, [12, 2]),
}


N_STEP_BUFFERS = {
    "compact": dict(n_steps=3),  # the default: CompactReplayBuffer(n_steps=3, gamma=0.5)
    "sb3_by_hand": dict(  # SB3's n-step buffer passed by hand (the model's n_steps stays 1)
        replay_buffer_class=NStepReplayBuffer, replay_buffer_kwargs=dict(n_steps=3, gamma=0.5)
    ),
}


def _n_step_model(buffer: str, **kwargs) -> ContinuingSAC:
    env = ScriptedResetsEnv(terminate_at=(4,), truncate_at=(8,))
    model = ContinuingSAC(
        "MlpPolicy",
        env,
        gamma=0.5,
        learning_starts=10**9,
        batch_size=8,
        **N_STEP_BUFFERS[buffer],
        **kwargs,
    )
    model.learn(12)
    return model


@pytest.mark.parametrize("buffer", list(N_STEP_BUFFERS))
def test_n_step_samples_match_the_hand_computed_sums(buffer: str) -> None:
    model = _n_step_model(buffer)
    expected = NStepReplayBuffer if buffer == "sb3_by_hand" else CompactReplayBuffer
    assert type(model.replay_buffer) is expected
    batch = model.replay_buffer._get_samples(np.array(list(N_STEP_SAMPLES)))
    rewards, discounts, next_obs = (
        np.array(v, dtype=np.float32) for v in zip(*N_STEP_SAMPLES.values(), strict=True)
    )
    np.testing.assert_allclose(batch.rewards.numpy().ravel(), rewards, rtol=1e-6)
    np.testing.assert_allclose(batch.discounts.numpy().ravel(), discounts, rtol=1e-6)
    np.testing.assert_array_equal(batch.next_observations.numpy(), next_obs)
    assert not batch.dones.any()


@pytest.mark.parametrize("buffer", list(N_STEP_BUFFERS))
def test_n_step_target_is_the_differential_n_step_return(
    buffer: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = _n_step_model(buffer, ent_coef=0.1, policy_kwargs=dict(net_arch=[8]))
    model.r_bar = 0.25
    batch = model.replay_buffer._get_samples(np.array([0, 6]))  # m = 3 and m = 2 rewards

    def next_actions(obs):
        np.testing.assert_array_equal(obs.numpy(), [[3, 0], [8, 1]])  # s_{t+m}
        return th.zeros(2, 1), th.tensor([-1.0, -3.0])  # log π(a′|s_{t+m})

    def target_critics(critic, obs, act):
        assert critic is model.critic_target
        return th.tensor([[2.0], [5.0]]), th.tensor([[3.0], [4.0]])

    monkeypatch.setattr(model, "_action_log_prob", next_actions)
    monkeypatch.setattr(model, "_q_values", target_critics)
    target = model._critic_target(batch, model.ent_coef_tensor)
    # y = Σ_{k<m} γ^k·(r_{t+k} − R̄) + γ^m·(min Q̄ − α·log π):
    #   2.75 − 0.25·(1 + 0.5 + 0.25) + 0.125·(2 + 0.1) = 2.575
    #   11   − 0.25·(1 + 0.5)        + 0.25·(4 + 0.3)  = 11.7
    np.testing.assert_allclose(target.numpy().ravel(), [2.575, 11.7], rtol=1e-6)
    # a one-step batch (no discounts) keeps the one-step target
    one_step = ReplayBufferSamples(*batch[:5])
    np.testing.assert_allclose(
        model._critic_target(one_step, model.ent_coef_tensor).numpy().ravel(),
        [2.75 - 0.25 + 0.5 * 2.1, 11 - 0.25 + 0.5 * 4.3],
        rtol=1e-6,
    )


def test_n_steps_trains_saves_and_loads_without_sb3s_ignored_warning(tmp_path: Path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = ContinuingSAC("MlpPolicy", "Pendulum-v1", n_steps=3, learning_starts=50, **SMALL)
        model.learn(300)
        model.save(tmp_path / "m.zip")
        loaded = ContinuingSAC.load(tmp_path / "m.zip")
    assert not [w for w in caught if "n_steps" in str(w.message)]
    for m in (model, loaded):
        assert (m.n_steps, m.replay_buffer.n_steps, m.replay_buffer.gamma) == (3, 3, 0.99)
        assert type(m.replay_buffer) is CompactReplayBuffer
    assert model._n_updates == 250
    assert model.hyperparameters()["n_steps"] == 3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(gamma=1.0), "n_steps=3 needs gamma in (0, 1), got gamma=1.0"),
        (dict(rnd_coef=1.0), "rnd_coef needs n_steps=1, got n_steps=3"),
    ],
)
def test_what_the_n_step_target_cannot_do_is_refused(kwargs, message) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        ContinuingSAC("MlpPolicy", "Pendulum-v1", n_steps=3, **kwargs)


# ------------------------------------------------------------------------------------- HER
def _her_model(task: str, **kwargs) -> ContinuingSAC:
    return ContinuingSAC(
        "MultiInputPolicy",
        make_env(task),
        replay_buffer_class=HerReplayBuffer,
        batch_size=64,
        **{**SMALL, **kwargs},
    )


def test_her_gets_the_resets_as_episode_ends_on_continuing_fetch_reach() -> None:
    model = _her_model("ContinuingFetchReach-reset")  # a time-based reset every 50 steps
    model.learn(300)
    buf = model.replay_buffer
    assert model._n_updates == 200
    # every 50th transition ends a stretch of 50 that HER relabels within
    np.testing.assert_array_equal(np.flatnonzero(buf.dones[:300, 0]), np.arange(49, 300, 50))
    np.testing.assert_array_equal(buf.ep_length[:300, 0], 50)
    assert buf.timeouts[:300, 0].sum() == 6  # time-based: SB3 masks them out of `dones`


def test_her_target_ignores_the_dones_of_a_batch() -> None:
    model = _her_model("ContinuingFetchReach-reset", learning_starts=10**9, ent_coef=0.1)
    model.learn(60)
    batch = model.replay_buffer.sample(8)
    th.manual_seed(0)
    with_ends = model._critic_target(batch._replace(dones=th.ones(8, 1)), model.ent_coef_tensor)
    th.manual_seed(0)
    without = model._critic_target(batch._replace(dones=th.zeros(8, 1)), model.ent_coef_tensor)
    assert th.equal(with_ends, without)


def test_her_waits_for_the_first_reset_of_a_task_with_a_time_limit() -> None:
    model = _her_model("ContinuingPointMaze-reset")  # period 300 > learning_starts 100
    model.learn(350)
    assert model._n_updates == 51  # steps 300 … 350, after the first reset (SB3: an error)


def test_her_on_a_task_without_resets_is_refused() -> None:
    model = _her_model("ContinuingFetchReach-noreset")
    message = (
        "HerReplayBuffer relabels goals between resets, and 'ContinuingFetchReach-noreset' has "
        "no time limit and made no reset in its first 101 steps: use a task with resets "
        "('ContinuingFetchReach-reset') or another replay buffer"
    )
    with pytest.raises(ValueError, match=re.escape(message)):
        model.learn(200)


def test_her_from_a_config(tmp_path: Path) -> None:
    conf = tmp_path / "her.yml"
    conf.write_text(
        "ContinuingFetchReach-reset:\n"
        "  n_timesteps: 150\n"
        "  policy: MultiInputPolicy\n"
        "  replay_buffer_class: HerReplayBuffer\n"
        "  replay_buffer_kwargs: \"dict(n_sampled_goal=2, goal_selection_strategy='future')\"\n"
        "  learning_starts: 60\n"
        "  batch_size: 32\n"
        "  log_interval_steps: 50\n"
        '  policy_kwargs: "dict(net_arch=[32])"\n'
    )
    argv = ["--env", "ContinuingFetchReach-reset", "-conf", str(conf), "-f", str(tmp_path)]
    assert main([*argv, "--seed", "0"]) == 0
    run = tmp_path / "continuing_sac" / "ContinuingFetchReach-reset_1"
    kwargs = load_run_dir_config(run).model_kwargs()
    assert kwargs["replay_buffer_class"] is HerReplayBuffer
    assert kwargs["replay_buffer_kwargs"] == dict(
        n_sampled_goal=2, goal_selection_strategy="future"
    )
    assert replay_buffer_class("stable_baselines3.her.her_replay_buffer.HerReplayBuffer") is (
        HerReplayBuffer
    )
    with pytest.raises(
        ConfigError, match=re.escape("unknown replay buffer 'HERBuffer'; accepted:")
    ):
        load_run_config(
            "ContinuingFetchReach-reset", conf, hyperparams={"replay_buffer_class": "HERBuffer"}
        )
