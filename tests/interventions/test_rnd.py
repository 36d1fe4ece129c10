"""Online RND: normalizers, novelty falls where it was trained, 25% masks, critic target only."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC
from sb3_continuing.interventions.rnd import RND, RunningMeanStd
from sb3_continuing.sac.callbacks import RNDCallback

SMALL_RND = dict(hidden_dim=32, output_dim=16)
TINY = dict(policy_kwargs=dict(net_arch=[16]), batch_size=8, seed=0)


def test_running_mean_std_over_all_batches_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=(300, 2))
    stats = RunningMeanStd((2,), epsilon=1e-12)
    for chunk in np.split(data, [17, 100, 101, 250]):
        stats.update(th.as_tensor(chunk))
    np.testing.assert_allclose(stats.mean.numpy(), data.mean(axis=0), rtol=1e-9)
    np.testing.assert_allclose(stats.var.numpy(), data.var(axis=0), rtol=1e-9)
    x = th.as_tensor(data[:3])
    expected = (data[:3] - data.mean(0)) / np.sqrt(data.var(0) + 1e-8)
    np.testing.assert_allclose(stats.normalize(x).numpy(), expected, rtol=1e-6)


def test_networks_have_the_appendix_shapes() -> None:
    rnd = RND(obs_dim=5)
    linear = [m for m in rnd.target if isinstance(m, th.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [(5, 256), (256, 256), (256, 256)]
    linear = [m for m in rnd.predictor if isinstance(m, th.nn.Linear)]
    assert len(linear) == 5
    assert linear[-1].out_features == 256
    assert not any(p.requires_grad for p in rnd.target.parameters())


def test_intrinsic_reward_is_half_the_squared_error_normalized() -> None:
    th.manual_seed(0)
    rnd = RND(obs_dim=3, **SMALL_RND)
    obs = th.randn(10, 3)
    r_int = rnd.intrinsic_reward(obs)
    x = rnd.obs_stats.normalize(obs)
    raw = (0.5 * (rnd.predictor(x) - rnd.target(x)).square().sum(1)).double().detach()
    # running statistics from the pseudo-count c = 1e-4 at mean 0, variance 1, then the batch
    n, c = 10, 1e-4
    mean = raw.sum() / (n + c)
    var = (c + raw.var(unbiased=False) * n + raw.mean().square() * c * n / (n + c)) / (n + c)
    expected = (raw - mean) / (var + 1e-8).sqrt()
    np.testing.assert_allclose(r_int.reshape(-1).numpy(), expected.numpy(), rtol=1e-5)
    assert float(r_int.mean()) == pytest.approx(0.0, abs=1e-3)


def test_novelty_falls_on_trained_states_and_stays_high_on_new_ones() -> None:
    th.manual_seed(0)
    rnd = RND(obs_dim=4, learning_rate=1e-3, **SMALL_RND)
    gen = th.Generator().manual_seed(1)
    seen = th.randn(64, 4, generator=gen).abs() * 0.5
    new = th.randn(64, 4, generator=gen) + 4.0  # far from every trained state
    rnd.obs_stats.update(seen)
    before_seen = rnd.raw_intrinsic_reward(seen).mean()
    for _ in range(300):
        rnd.train_step(seen)
    after_seen = rnd.raw_intrinsic_reward(seen).mean()
    after_new = rnd.raw_intrinsic_reward(new).mean()
    assert after_seen < 0.1 * before_seen  # measured: 0.277 → 0.005
    assert after_new > before_seen  # measured: 2.1
    assert after_new > 20 * after_seen


def test_predictor_trains_on_about_a_quarter_of_each_batch() -> None:
    th.manual_seed(0)
    rnd = RND(obs_dim=3, **SMALL_RND)
    fractions = []
    for _ in range(40):
        rnd.train_step(th.randn(256, 3))
        fractions.append(rnd.last_update_fraction)
    assert 0.23 < np.mean(fractions) < 0.27  # 10240 Bernoulli(0.25) draws: sd 0.004
    assert min(fractions) > 0
    assert max(fractions) < 0.4


def test_predictor_loss_is_the_masked_mean_of_the_appendix() -> None:
    th.manual_seed(0)
    rnd = RND(obs_dim=3, **SMALL_RND)
    next_obs = th.randn(6, 3)
    mask = th.tensor([1.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    x = rnd.obs_stats.normalize(next_obs)
    per_sample = (rnd.predictor(x) - rnd.target(x)).square().sum(1) / 3  # ‖f_ψ − f̄‖²/|S|
    expected = (per_sample * mask).sum() / 3
    loss = float(rnd.predictor_loss(next_obs, mask).detach())
    assert loss == pytest.approx(float(expected.detach()), rel=1e-6)
    # masked-out samples do not move the predictor
    moved = next_obs.clone()
    moved[mask == 0] += 10.0
    grads = []
    for obs in (next_obs, moved):
        rnd.predictor.zero_grad()
        rnd.predictor_loss(obs, mask).backward()
        grads.append([p.grad.clone() for p in rnd.predictor.parameters()])
    for g0, g1 in zip(*grads, strict=True):
        assert th.allclose(g0, g1)
    assert float(rnd.predictor_loss(next_obs, th.zeros(6))) == 0.0  # max(Σm, 1)


def test_predictor_loss_runs_the_networks_on_the_masked_in_samples_only() -> None:
    th.manual_seed(0)
    rnd = RND(obs_dim=3, **SMALL_RND)
    next_obs = th.randn(8, 3)
    mask = th.tensor([0, 1, 0, 0, 1, 1, 0, 0], dtype=th.bool)
    rows: list[int] = []
    hooks = [
        net.register_forward_pre_hook(lambda _, args: rows.append(args[0].shape[0]))
        for net in (rnd.predictor, rnd.target)
    ]
    loss = rnd.predictor_loss(next_obs, mask)
    for hook in hooks:
        hook.remove()
    assert rows == [3, 3]  # the target's and the predictor's pass, 3 of the 8 samples each
    loss.backward()
    fast = [p.grad.clone() for p in rnd.predictor.parameters()]
    # the appendix's formula on the whole batch: the same loss and gradient
    rnd.predictor.zero_grad()
    x = rnd.obs_stats.normalize(next_obs)
    per_sample = (rnd.predictor(x) - rnd.target(x)).square().sum(1) / 3
    full = (per_sample * mask.float()).sum() / 3
    full.backward()
    assert float(loss) == pytest.approx(float(full), rel=1e-6)
    for g_fast, p in zip(fast, rnd.predictor.parameters(), strict=True):
        th.testing.assert_close(g_fast, p.grad, rtol=1e-5, atol=1e-7)
    # an empty mask: a zero loss whose gradient is zero (Adam still counts the step)
    rnd.predictor.zero_grad()
    empty = rnd.predictor_loss(next_obs, th.zeros(8, dtype=th.bool))
    empty.backward()
    assert float(empty) == 0.0
    assert all(float(p.grad.abs().sum()) == 0.0 for p in rnd.predictor.parameters())


def _batch(obs: th.Tensor) -> ReplayBufferSamples:
    n = obs.shape[0]
    return ReplayBufferSamples(obs, th.zeros(n, 1), obs + 1, th.zeros(n, 1), th.ones(n, 1))


def test_intrinsic_reward_enters_the_critic_target_only(monkeypatch: pytest.MonkeyPatch) -> None:
    model = ContinuingSAC(
        "MlpPolicy", CountingEnv(), rnd_coef=3.0, rnd_kwargs=SMALL_RND, gamma=0.5, **TINY
    )
    model.r_bar = 0.25
    monkeypatch.setattr(model, "_next_state_value", lambda data, ent: th.zeros(4, 1))
    batch = model._process_batch(_batch(th.randn(4, 2)))
    r_int = model._batch_intrinsic_reward
    assert r_int is not None
    assert r_int.shape == (4, 1)
    assert float(r_int.abs().sum()) > 0
    target = model._critic_target(batch, th.tensor(0.1))
    # y = r + c_int·r_int − R̄ + γ·0
    np.testing.assert_allclose(target.numpy(), (1.0 + 3.0 * r_int - 0.25).numpy(), rtol=1e-6)
    assert th.equal(batch.rewards, th.ones(4, 1))  # the batch (and so the buffer) is untouched


def test_rnd_in_training_logs_and_keeps_rewards_and_r_bar_extrinsic() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(reward=2.0),
        rnd_coef=1.0,
        rnd_kwargs=SMALL_RND,
        learning_starts=20,
        r_bar_step_size=0.01,
        **TINY,
    )
    model.learn(60)
    assert "train/intrinsic_reward" in model.logger.name_to_value
    assert np.all(model.replay_buffer.rewards[:60] == 2.0)
    assert model.r_bar == pytest.approx(2.0 * (1 - 0.99**60))
    assert model.rnd.obs_stats.count > 40 * 8  # statistics over every sampled batch


def test_rnd_state_survives_save_and_load(tmp_path) -> None:
    model = ContinuingSAC(
        "MlpPolicy", CountingEnv(), rnd_coef=0.3, rnd_kwargs=SMALL_RND, learning_starts=20, **TINY
    )
    model.learn(50)
    model.save(tmp_path / "m.zip")
    loaded = ContinuingSAC.load(tmp_path / "m.zip", env=CountingEnv())
    assert loaded.rnd_coef == 0.3
    for key, value in model.rnd.state_dict().items():
        assert th.equal(loaded.rnd.state_dict()[key], value), key
    assert loaded.rnd.optimizer.state_dict()["state"]  # Adam's moments came back
    obs = th.randn(5, 2)
    assert th.equal(model.rnd.raw_intrinsic_reward(obs), loaded.rnd.raw_intrinsic_reward(obs))


def test_rnd_callback_enables_the_same_module() -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), learning_starts=20, **TINY)
    model.learn(40, callback=RNDCallback(coef=1.0, rnd_kwargs=SMALL_RND))
    assert model.rnd is not None
    assert model.rnd_coef == 1.0
    assert "train/intrinsic_reward" in model.logger.name_to_value
    _, _ = model._get_torch_save_params()
    assert "rnd" in model._get_torch_save_params()[0]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(rnd_coef=-1.0), "rnd_coef (c_int) must be a positive float"),
        (dict(rnd_coef=1.0, rnd_kwargs=dict(layers=3)), "unknown rnd_kwargs key(s) layers"),
        (
            dict(rnd_coef=1.0, rnd_kwargs=dict(update_proportion=0)),
            "rnd_kwargs['update_proportion'] must be in (0, 1]",
        ),
    ],
)
def test_bad_rnd_arguments_name_the_culprit(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        ContinuingSAC("MlpPolicy", CountingEnv(), **{**TINY, **kwargs})


def test_a_refused_enable_rnd_leaves_the_model_as_it_was(tmp_path) -> None:
    """On a Dict observation space RND is refused; the model must not half-enable it, or
    its save would not load."""
    box = CountingEnv().observation_space
    env = gym.wrappers.TransformObservation(
        CountingEnv(), lambda o: {"x": o}, spaces.Dict({"x": box})
    )
    model = ContinuingSAC("MultiInputPolicy", env, **TINY)
    with pytest.raises(TypeError, match="RND needs a Box observation space, got Dict"):
        model.enable_rnd(1.0, rnd_kwargs=SMALL_RND)
    assert (model.rnd, model.rnd_coef, model.rnd_kwargs) == (None, None, None)
    model.save(tmp_path / "m.zip")
    assert ContinuingSAC.load(tmp_path / "m.zip", env=env).rnd_coef is None
