"""Every setting of the paper runs 500 steps on ContinuingReacher-noreset and survives save/load;
the callbacks combine with SB3's own."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.interventions.hooks import PAPER_SETTINGS, paper_setting
from sb3_continuing.sac.callbacks import AlphaToggleCallback, NetworkResetCallback, RNDCallback

TINY = dict(batch_size=8, learning_starts=400, log_interval_steps=250, seed=0)
TINY_POLICY = dict(net_arch=[8])
TINY_RND = dict(hidden_dim=8, output_dim=8)


def _setting(name: str) -> dict:
    kwargs = paper_setting(name, policy_kwargs=TINY_POLICY)
    if "rnd_coef" in kwargs:
        kwargs["rnd_kwargs"] = TINY_RND
    if "network_reset_interval" in kwargs:
        kwargs["network_reset_interval"] = 200
    return kwargs


STATE = ("alpha_toggle_state", "q_scale", "network_reset_state")


@pytest.mark.parametrize("name", list(PAPER_SETTINGS))
def test_paper_setting_runs_500_steps_and_survives_save_load(name: str, tmp_path) -> None:
    model = ContinuingSAC(
        "MlpPolicy", make_env("ContinuingReacher-noreset"), **TINY, **_setting(name)
    )
    model.learn(500)
    assert model.num_timesteps == 500
    logged = model.logger.name_to_value
    assert np.isfinite(logged["train/actor_loss"])
    assert np.isfinite(logged["train/q_std"])
    if model.alpha_toggle_state is not None:
        assert 0.0 <= model.last_window["continuing/toggle_on"] <= 1.0
        assert "train/eta_q" in logged
    if model.rnd is not None:
        assert "train/intrinsic_reward" in logged
    if model.network_reset_state is not None:
        assert model.network_reset_state.resets_done == 2

    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip", env=make_env("ContinuingReacher-noreset"))
    for key in ("policy_objective", "critic_mode", "mu_tilde", "sigma_tilde", "alpha_tilde"):
        assert getattr(loaded, key) == getattr(model, key), key
    assert loaded.reward_action_penalty == model.reward_action_penalty
    assert loaded.policy_action_penalty == model.policy_action_penalty
    assert loaded.r_bar_estimator == model.r_bar_estimator
    assert loaded.policy.net_norm == model.policy.net_norm
    for attr in STATE:
        before, after = getattr(model, attr), getattr(loaded, attr)
        assert (before is None) == (after is None), attr
        if before is not None:
            assert pickle.dumps(vars(before)) == pickle.dumps(vars(after)), attr
    if model.rnd is not None:
        for key, value in model.rnd.state_dict().items():
            assert th.equal(value, loaded.rnd.state_dict()[key]), key
    assert th.equal(loaded.log_ent_coef.detach(), model.log_ent_coef.detach())
    assert loaded.target_entropy == model.target_entropy
    loaded.learn(20, reset_num_timesteps=False)  # and goes on
    assert loaded.num_timesteps == 520


def test_intervention_callbacks_combine_with_checkpoint_and_eval_callbacks(tmp_path) -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        make_env("ContinuingReacher-noreset"),
        policy_kwargs=dict(net_arch=[8], net_norm="layer", norm_actor=True),
        **{**TINY, "learning_starts": 150},
    )
    callbacks = CallbackList(
        [
            AlphaToggleCallback(alpha_tilde=0.02),
            RNDCallback(coef=0.3, rnd_kwargs=TINY_RND),
            NetworkResetCallback(100, variant="target_entropy"),
            CheckpointCallback(save_freq=100, save_path=str(tmp_path), name_prefix="ckpt"),
            EvalCallback(
                make_env("ContinuingReacher-reset"), eval_freq=150, n_eval_episodes=1, verbose=0
            ),
        ]
    )
    model.learn(200, callback=callbacks)
    assert model.network_reset_state.resets_done == 2
    checkpoint = ContinuingSAC.load(
        tmp_path / "ckpt_200_steps.zip", env=make_env("ContinuingReacher-noreset")
    )
    # SB3 calls the callbacks of step N before it stores transition N: the checkpoint of
    # "200 steps" holds 199 transitions, and the reset of step 200 is still to come
    toggle = checkpoint.alpha_toggle_state
    assert (toggle.periods_completed, toggle.period_steps) == (1, 99)
    assert checkpoint.rnd_coef == 0.3
    rnd_count = float(checkpoint.rnd.obs_stats.count)
    assert rnd_count > 40 * 8
    assert checkpoint.network_reset_state.next_reset_step == 200
    assert checkpoint.network_reset_state.resets_done == 1
    # the same callbacks on the loaded model keep its state (a resumed run is not a new one)
    checkpoint.learn(
        50,
        reset_num_timesteps=False,
        callback=[
            AlphaToggleCallback(),
            RNDCallback(0.3),
            NetworkResetCallback(100, "target_entropy"),
        ],
    )
    toggle = checkpoint.alpha_toggle_state
    assert (toggle.periods_completed, toggle.period_steps) == (2, 49)
    assert checkpoint.network_reset_state.resets_done == 2
    assert checkpoint.network_reset_state.next_reset_step == 300
    assert float(checkpoint.rnd.obs_stats.count) > rnd_count + 40 * 8  # kept its statistics


def test_paper_setting_lookup_errors_and_merges() -> None:
    with pytest.raises(ValueError, match="unknown paper setting 'alpha'; known: layer_norm"):
        paper_setting("alpha")
    merged = paper_setting("layer_norm", policy_kwargs=dict(net_arch=[4]))
    assert merged == {"policy_kwargs": {"net_norm": "layer", "net_arch": [4]}}
    assert "policy_kwargs" not in PAPER_SETTINGS["alpha_toggle"]


def test_hyperparameters_record_shows_switches_turned_on_by_callbacks(tmp_path) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData

    model = ContinuingSAC(
        "MlpPolicy",
        make_env("ContinuingReacher-noreset"),
        tensorboard_log=str(tmp_path),
        policy_kwargs=TINY_POLICY,
        **{**TINY, "learning_starts": 20, "log_interval_steps": 20},
    )
    callbacks = [
        AlphaToggleCallback(alpha_tilde=0.05, period=10),
        RNDCallback(coef=0.3, rnd_kwargs=TINY_RND),
        NetworkResetCallback(300, variant="alpha"),
    ]
    model.learn(40, callback=callbacks)
    (run_dir,) = tmp_path.iterdir()
    params = json.loads((run_dir / "hyperparameters.json").read_text())
    assert params["alpha_toggle"] is True
    assert params["alpha_tilde"] == 0.05
    assert params["alpha_toggle_period"] == 10
    assert params["rnd_coef"] == 0.3
    assert params["network_reset_interval"] == 300
    assert params["network_reset_variant"] == "alpha"
    # TensorBoard's HPARAMS carry the same values (one session, written at the first dump)
    events = EventAccumulator(str(run_dir))
    events.Reload()
    contents = events.PluginTagToContent("hparams").values()
    sessions = [HParamsPluginData.FromString(c).session_start_info for c in contents]
    (session,) = [s for s in sessions if s.hparams]
    assert session.hparams["alpha_toggle"].number_value == 1  # bools are written as numbers
    assert session.hparams["rnd_coef"].number_value == pytest.approx(0.3)
    # after `learn`, enabling a switch rewrites nothing (the model is not in a run any more)
    model.enable_alpha_toggle(alpha_tilde=0.07)
    again = json.loads((run_dir / "hyperparameters.json").read_text())
    assert again["alpha_tilde"] == 0.05
