"""The authors' settings (issue 13): each switch against the rule of their code, worked by hand."""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
from toy_envs import CountingEnv

from sb3_continuing import ContinuingSAC
from sb3_continuing.interventions.adaptive_target_entropy import (
    AdaptiveTargetEntropy,
    adapt_coefficient,
)
from sb3_continuing.interventions.rnd import RND
from sb3_continuing.sac.policies import SquashedLogStd
from wrappers.action_penalty import ObservationRange

TINY: dict[str, Any] = dict(
    policy_kwargs=dict(net_arch=[16]), batch_size=8, buffer_size=500, learning_starts=20, seed=0
)
STEP = 0.01 * 1.65  # c moves by 0.01·(1 − (−0.65)) per period


class RewardSequenceEnv(gym.Env[np.ndarray, np.ndarray]):
    """Reward ``rewards[t]`` at step t (then 0 forever); 2-D actions, 3-D observations."""

    def __init__(self, rewards: list[float] | None = None) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.rewards = rewards or []
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action: np.ndarray):
        r = self.rewards[self.t] if self.t < len(self.rewards) else 0.0
        self.t += 1
        obs = np.array([self.t % 7, -(self.t % 3), 1.0], dtype=np.float32)
        return obs, r, False, False, {}


# ----------------------------------------------------------------------- adaptive target entropy
def _by_hand(period_means: list[float]) -> tuple[list[float], list[bool]]:
    """The authors' rule worked step by step: start −0.65, previous mean 0, strict '>'."""
    c, previous, coefs, ons = -0.65, 0.0, [], []
    for mean in period_means:
        up = mean > previous
        c = min(max(c + (STEP if up else -STEP), -0.65), 1.0)
        coefs.append(c)
        ons.append(not up)
        previous = mean
    return coefs, ons


def test_adaptive_coefficient_on_a_hand_made_reward_sequence() -> None:
    # periods of 2 steps after the first one-step period (the authors' step 0)
    rewards = [0.0]  # period 1: mean 0, a tie with the initial 0 → down, clipped at −0.65: on
    rewards += [1.0, 1.0]  # mean 1 > 0: up, off
    rewards += [1.0, 1.0]  # tie: down, on
    rewards += [2.0, 2.0]  # up
    rewards += [0.0, 0.0]  # falls: down
    adapter = AdaptiveTargetEntropy(period=2)
    ends, coefs, ons = [], [], []
    for r in rewards:
        ends.append(adapter.observe(np.array([r])))
        if ends[-1]:
            coefs.append(float(adapter.coef[0]))
            ons.append(bool(adapter.toggle_on[0]))
    assert ends == [True, False, True, False, True, False, True, False, True]
    assert adapter.periods_completed == 5
    # by hand: −0.65 (a tie, clipped at the bottom), −0.6335, −0.65, −0.6335, −0.65
    assert coefs == pytest.approx([-0.65, -0.65 + STEP, -0.65, -0.65 + STEP, -0.65])
    assert ons == [True, False, True, False, True]
    assert (coefs, ons) == (pytest.approx(_by_hand([0.0, 1.0, 1.0, 2.0, 0.0])[0]), ons)
    assert _by_hand([0.0, 1.0, 1.0, 2.0, 0.0])[1] == ons
    assert adapter.target_entropy(2)[0] == pytest.approx(1.3)


def test_adaptive_coefficient_climbs_to_one_and_clips_there() -> None:
    adapter = AdaptiveTargetEntropy(period=1)
    seen = []
    for t in range(110):  # every period beats the one before: 100 rises of 0.0165 reach 1
        adapter.observe(np.array([float(t + 1)]))
        seen.append(float(adapter.coef[0]))
    assert seen[0] == pytest.approx(-0.65 + STEP)
    assert seen[98] == pytest.approx(-0.65 + 99 * STEP)
    assert seen[99] == pytest.approx(1.0)  # −0.65 + 100·0.0165 = 1
    assert max(seen) == 1.0
    assert seen[-1] == 1.0
    assert adapter.target_entropy(6)[0] == pytest.approx(-6.0)  # H̄ = −|A|·1
    adapter.observe(np.array([0.0]))  # a fall from the top
    assert adapter.coef[0] == pytest.approx(1.0 - STEP)
    assert bool(adapter.toggle_on[0])


def test_adaptive_coefficient_is_elementwise_in_numpy_and_torch() -> None:
    coef = np.array([-0.65, 0.0, 1.0, 0.5])
    mean, previous = np.array([1.0, 1.0, 3.0, -1.0]), np.array([0.0, 1.0, 2.0, 0.0])
    new, on = adapt_coefficient(coef, mean, previous)
    np.testing.assert_allclose(new, [-0.65 + STEP, -STEP, 1.0, 0.5 - STEP])
    assert on.tolist() == [False, True, False, True]
    new_t, on_t = adapt_coefficient(th.tensor(coef), th.tensor(mean), th.tensor(previous))
    np.testing.assert_allclose(new_t.numpy(), new)
    assert on_t.tolist() == on.tolist()
    # K agents in one state, torch backend: each follows its own rewards
    adapter = AdaptiveTargetEntropy(2, period=1, like=th.zeros(1, dtype=th.float64))
    adapter.observe(th.tensor([1.0, -1.0]))
    assert adapter.coef.tolist() == pytest.approx([-0.65 + STEP, -0.65])
    assert adapter.toggle_on.tolist() == [False, True]


def test_target_entropy_is_plus_065_per_action_dim_without_reward() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        RewardSequenceEnv(),
        alpha_toggle=True,
        adaptive_target_entropy=True,
        log_interval_steps=100,
        **TINY,
    )
    assert model.target_entropy == pytest.approx(1.3)  # c starts at −0.65: H̄ = +0.65·2
    model.learn(300)
    assert isinstance(model.target_entropy, float)
    assert model.target_entropy == pytest.approx(0.65 * 2)
    assert model.last_window["train/target_entropy"] == pytest.approx(1.3)
    assert model.alpha_toggle_state is not None
    assert model.alpha_toggle_state.on
    assert model.last_window["continuing/toggle_on"] == 1.0


def test_adaptive_target_entropy_moves_with_the_reward_and_survives_save_load(tmp_path) -> None:
    rewards = [float(t + 1) for t in range(300)]  # every period beats the one before
    model = ContinuingSAC(
        "MlpPolicy",
        RewardSequenceEnv(rewards),
        alpha_toggle=True,
        adaptive_target_entropy=None,  # with the toggle
        **TINY,
    )
    model.learn(201)  # periods end at steps 1, 101, 201: three rises
    assert model.target_entropy == pytest.approx(-2 * (-0.65 + 3 * STEP))
    assert not model.alpha_toggle_state.on  # type: ignore[union-attr]
    model.save(tmp_path / "m")
    loaded = ContinuingSAC.load(tmp_path / "m", env=RewardSequenceEnv(rewards))
    assert loaded.target_entropy == model.target_entropy
    assert loaded.target_entropy_adapter.coef.tolist() == model.target_entropy_adapter.coef.tolist()  # type: ignore[union-attr]
    assert loaded.adaptive_target_entropy is None


def test_adaptive_target_entropy_is_off_by_default_and_none_follows_the_toggle() -> None:
    env = RewardSequenceEnv()
    assert ContinuingSAC("MlpPolicy", env, alpha_toggle=True, **TINY).target_entropy == -2.0
    follows = ContinuingSAC("MlpPolicy", env, adaptive_target_entropy=None, **TINY)
    assert follows.target_entropy_adapter is None
    assert follows.target_entropy == -2.0
    follows.enable_alpha_toggle()
    assert follows.target_entropy == pytest.approx(1.3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(ent_coef=0.1), "adaptive_target_entropy needs a learned temperature"),
        (
            dict(network_reset_interval=100, network_reset_variant="target_entropy"),
            "adaptive_target_entropy and network_reset_variant='target_entropy' both set",
        ),
        (dict(adaptive_target_entropy="yes"), "adaptive_target_entropy must be None"),
    ],
)
def test_adaptive_target_entropy_refusals_name_the_culprit(kwargs: dict, message: str) -> None:
    settings = dict(alpha_toggle=True, adaptive_target_entropy=True, **TINY)
    with pytest.raises((ValueError, TypeError), match=message):
        ContinuingSAC("MlpPolicy", RewardSequenceEnv(), **{**settings, **kwargs})


# -------------------------------------------------------------------------------- policy delay
def test_policy_delay_updates_the_actor_twice_on_every_second_gradient_step() -> None:
    model = ContinuingSAC("MlpPolicy", CountingEnv(), policy_delay=2, **TINY)
    model.learn(20)  # fills the buffer (learning_starts=20), no update yet
    assert model._n_updates == 0
    changed, steps = [], []
    for _ in range(6):
        before = [p.detach().clone() for p in model.actor.parameters()]
        alpha_before = float(model.log_ent_coef.detach())  # type: ignore[union-attr]
        model.train(gradient_steps=1, batch_size=8)
        after = list(model.actor.parameters())
        changed.append(any(not th.equal(b, a) for b, a in zip(before, after, strict=True)))
        assert (float(model.log_ent_coef.detach()) != alpha_before) == changed[-1]  # type: ignore[union-attr]
        first = next(iter(model.actor.parameters()))
        steps.append(int(model.actor.optimizer.state[first]["step"]) if changed[-1] else None)
    assert changed == [False, True, False, True, False, True]
    assert [s for s in steps if s is not None] == [2, 4, 6]  # two steps each time: N after N
    first = next(iter(model.actor.parameters()))
    assert int(model.actor.optimizer.state[first]["step"]) == model._n_updates == 6
    critic_first = next(iter(model.critic.parameters()))
    assert int(model.critic.optimizer.state[critic_first]["step"]) == 6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(policy_delay=0), "policy_delay must be an int >= 1, got 0"),
        (dict(temperature_loss="exp"), "temperature_loss must be one of log_alpha, alpha"),
        (dict(network_reset_scope="all"), "network_reset_scope must be one of networks, agent"),
        (dict(reward_state_penalty=-1.0), "reward_state_penalty must be a finite float >= 0"),
        (
            dict(rnd_coef=1.0, rnd_kwargs=dict(reward_normalization="mean")),
            "rnd_kwargs\\['reward_normalization'\\] must be one of mean_std, std",
        ),
        (
            dict(policy_kwargs=dict(net_arch=[16], squash_log_std=True), use_sde=True),
            "squash_log_std=True needs use_sde=False",
        ),
    ],
)
def test_bad_authors_settings_name_the_culprit(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ContinuingSAC("MlpPolicy", CountingEnv(), **{**TINY, **kwargs})


# ----------------------------------------------------------------------------- temperature loss
def test_authors_temperature_loss_has_a_gradient_alpha_times_larger() -> None:
    grads = {}
    for loss in ("log_alpha", "alpha"):
        model = ContinuingSAC("MlpPolicy", CountingEnv(), temperature_loss=loss, **TINY)
        with th.no_grad():
            model.log_ent_coef.fill_(np.log(0.25))  # type: ignore[union-attr]
        model.ent_coef_optimizer = th.optim.SGD([model.log_ent_coef], lr=1.0)  # type: ignore[list-item]
        log_prob = th.tensor([[0.5], [1.5]])  # E[log π + H̄] = 1 − 3 = −2
        model.target_entropy = -3.0
        model._entropy_coef_step(log_prob)
        grads[loss] = np.log(0.25) - float(model.log_ent_coef.detach())  # type: ignore[union-attr]
    # SGD with step 1 moves log α by −∂J/∂log α: J = 2·log α (SB3) or 2·α (the authors')
    assert grads["log_alpha"] == pytest.approx(2.0)
    assert grads["alpha"] == pytest.approx(0.25 * 2.0)


# ------------------------------------------------------------------------- log-std, layer norm
def test_squashed_log_std_stays_in_minus_5_to_2_for_extreme_pre_activations() -> None:
    model = ContinuingSAC(
        "MlpPolicy", CountingEnv(), policy_kwargs=dict(net_arch=[16], squash_log_std=True)
    )
    linear = model.actor.log_std[0]
    with th.no_grad():
        linear.weight.fill_(0.0)
        linear.bias.copy_(th.tensor([1e6]))
    obs = th.tensor([[3.0, 1.0]])
    model.actor.requires_grad_(False)
    _, log_std, _ = model.actor.get_action_dist_params(obs)
    assert float(log_std) == 2.0
    with th.no_grad():
        linear.bias.copy_(th.tensor([-1e6]))
    assert float(model.actor.get_action_dist_params(obs)[1]) == -5.0  # SB3 alone: −20
    with th.no_grad():
        linear.bias.copy_(th.tensor([0.0]))
    assert float(model.actor.get_action_dist_params(obs)[1]) == pytest.approx(-1.5)
    x = th.linspace(-1e3, 1e3, 1001)
    y = SquashedLogStd()(x)
    assert float(y.min()) >= -5.0
    assert float(y.max()) <= 2.0
    plain = ContinuingSAC("MlpPolicy", CountingEnv(), policy_kwargs=dict(net_arch=[16]))
    with th.no_grad():
        plain.actor.log_std.weight.fill_(0.0)
        plain.actor.log_std.bias.fill_(-1e6)
    plain.actor.requires_grad_(False)
    assert float(plain.actor.get_action_dist_params(obs)[1]) == -20.0  # SB3 clamps


def test_layer_norm_without_affine_has_no_parameters(tmp_path) -> None:
    kwargs = dict(net_arch=[16, 16], net_norm="layer", norm_actor=True, layer_norm_affine=False)
    model = ContinuingSAC("MlpPolicy", CountingEnv(), policy_kwargs=kwargs)
    norms = [m for m in model.policy.modules() if isinstance(m, th.nn.LayerNorm)]
    assert len(norms) == 5 * 2  # actor, 2 critics, 2 target critics: 2 hidden layers each
    assert all(not list(m.parameters()) for m in norms)
    with_affine = ContinuingSAC(
        "MlpPolicy", CountingEnv(), policy_kwargs={**kwargs, "layer_norm_affine": True}
    )
    n_params = sum(p.numel() for p in with_affine.policy.parameters())
    without = sum(p.numel() for p in model.policy.parameters())
    assert n_params - without == 10 * 2 * 16  # a scale and a shift per unit
    model.save(tmp_path / "m")
    loaded = ContinuingSAC.load(tmp_path / "m")
    assert loaded.policy.layer_norm_affine is False
    assert all(
        not list(m.parameters()) for m in loaded.policy.modules() if isinstance(m, th.nn.LayerNorm)
    )


# ------------------------------------------------------------------------------ network resets
def test_agent_scope_reset_sets_r_bar_to_zero_and_alpha_to_one() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(reward=5.0),
        network_reset_interval=60,
        network_reset_scope="agent",
        r_bar_step_size=0.5,
        **TINY,
    )
    model.learn(59)
    assert model.r_bar == pytest.approx(5.0)
    assert float(model.log_ent_coef.detach().exp()) != pytest.approx(1.0)  # type: ignore[union-attr]
    assert model.ent_coef_optimizer.state  # type: ignore[union-attr]
    model.learn(1, reset_num_timesteps=False)  # step 60: the reset
    # R̄ is 0 after the reset; step 60's training then ran with it (no reward since)
    assert model.r_bar == 0.0
    assert float(model.log_ent_coef.detach().exp()) == pytest.approx(
        1.0, abs=2e-3
    )  # α = 1, one step
    keep = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(reward=5.0),
        network_reset_interval=60,
        r_bar_step_size=0.5,
        **TINY,
    )
    keep.learn(60)
    assert keep.r_bar == pytest.approx(5.0)  # the paper's reset keeps R̄ and α
    assert float(keep.log_ent_coef.detach().exp()) != pytest.approx(1.0, abs=2e-3)  # type: ignore[union-attr]


def test_agent_scope_reset_right_after_the_reset_step_by_hand() -> None:
    from sb3_continuing.interventions.network_reset import reset_networks

    model = ContinuingSAC(
        "MlpPolicy", CountingEnv(), network_reset_interval=1000, network_reset_scope="agent", **TINY
    )
    model.learn(40)
    model.r_bar = 3.0
    reset_networks(model, model.network_reset_state, scope="agent")  # type: ignore[arg-type]
    assert model.r_bar == 0.0
    assert float(model.log_ent_coef.detach()) == 0.0  # type: ignore[union-attr]
    assert not model.ent_coef_optimizer.state  # type: ignore[union-attr]


def test_agent_scope_draws_the_variant_at_step_0_once(tmp_path) -> None:
    kwargs = dict(network_reset_interval=1000, network_reset_scope="agent", **TINY)
    model = ContinuingSAC("MlpPolicy", CountingEnv(), network_reset_variant="alpha", **kwargs)
    alpha = float(model.log_ent_coef.detach().exp())  # type: ignore[union-attr]
    assert 0.01 <= alpha <= 1.0
    assert alpha != pytest.approx(1.0)
    te = ContinuingSAC("MlpPolicy", CountingEnv(), network_reset_variant="target_entropy", **kwargs)
    assert -1.0 <= te.target_entropy <= 0.675
    assert te.target_entropy != -1.0
    te.save(tmp_path / "m")
    loaded = ContinuingSAC.load(tmp_path / "m", env=CountingEnv())
    assert loaded.target_entropy == te.target_entropy  # no second draw on load
    paper = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(),
        network_reset_variant="target_entropy",
        network_reset_interval=1000,
        **TINY,
    )
    assert paper.target_entropy == -1.0  # the paper's reset draws at the first reset only


# ------------------------------------------------------------------------- VecNormalize and R̄
def test_r_bar_follows_the_normalized_rewards_that_the_critic_sees() -> None:
    venv = VecNormalize(DummyVecEnv([lambda: CountingEnv(reward=10.0)]), norm_obs=False)
    model = ContinuingSAC("MlpPolicy", venv, r_bar_step_size=1.0, **TINY)
    model.learn(30)
    raw = venv.get_original_reward()
    assert raw[0] == 10.0
    normalized = venv.normalize_reward(raw)
    assert normalized[0] != pytest.approx(10.0)  # the scale differs
    assert model.r_bar == pytest.approx(float(normalized[0]), rel=1e-6)  # α_R̄ = 1: last reward
    batch = model.replay_buffer.sample(8, env=venv)  # type: ignore[union-attr]
    assert float(batch.rewards.mean()) == pytest.approx(model.r_bar, rel=1e-5)


# --------------------------------------------------------------------------------------- RND
def test_rnd_std_normalization_subtracts_no_mean() -> None:
    th.manual_seed(0)
    rnd = RND(2, hidden_dim=8, output_dim=8, reward_normalization="std")
    obs = th.randn(16, 2)
    r_int = rnd.intrinsic_reward(obs)
    raw = rnd.raw_intrinsic_reward(obs)
    expected = raw / th.sqrt(rnd.reward_stats.var + 1e-8).float()
    th.testing.assert_close(r_int, expected)
    assert float(r_int.min()) > 0.0  # a mean-subtracted reward would be negative somewhere


def test_rnd_warm_up_only_updates_the_state_statistics_then_adds_the_reward() -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(),
        rnd_coef=1.0,
        rnd_kwargs=dict(hidden_dim=8, output_dim=8, obs_warmup_steps=3),
        **TINY,
    )
    model.learn(20)
    assert model.rnd is not None
    predictor = [p.detach().clone() for p in model.rnd.predictor.parameters()]
    for k in range(3):
        count = float(model.rnd.obs_stats.count)
        model.train(1, batch_size=8)
        assert float(model.rnd.obs_stats.count) == pytest.approx(count + 8)
        assert model._batch_intrinsic_reward is None
        assert int(model.rnd.warmup_done) == k + 1
    assert all(
        th.equal(a, b) for a, b in zip(predictor, model.rnd.predictor.parameters(), strict=True)
    )
    assert float(model.rnd.reward_stats.count) == pytest.approx(1e-4)  # no reward seen yet
    model.train(1, batch_size=8)
    assert model._batch_intrinsic_reward is not None
    assert not all(
        th.equal(a, b) for a, b in zip(predictor, model.rnd.predictor.parameters(), strict=True)
    )


# ------------------------------------------------------------------------- reward state term
def test_reward_state_penalty_by_hand() -> None:
    obs_range = ObservationRange(2)
    np.testing.assert_allclose(obs_range.penalty(np.array([[1.0, 0.0]]), 0.1), [0.0])
    np.testing.assert_allclose(obs_range.penalty(np.array([[3.0, 4.0]]), 0.1), [-0.1 * (1 + 4)])
    np.testing.assert_allclose(obs_range.penalty(np.array([[2.0, 2.0]]), 0.1), [-0.0])

    # CountingEnv: s = [t, 0]; the range of t is [0, t] with s included: c = t/2, ‖s − c‖² = t²/4
    model = ContinuingSAC(
        "MlpPolicy",
        CountingEnv(reward=1.0),
        reward_action_penalty=0.0,
        reward_state_penalty=0.01,
        **TINY,
    )
    model.learn(5)
    rewards = model.replay_buffer.rewards[:5, 0]  # type: ignore[union-attr]
    np.testing.assert_allclose(rewards, [1 - 0.01 * t**2 / 4 for t in range(5)], rtol=1e-6)
    same = ContinuingSAC(
        "MlpPolicy", CountingEnv(), reward_action_penalty=0.02, reward_state_penalty=None, **TINY
    )
    assert same._reward_state_tau() == 0.02


# ----------------------------------------------------------------------------- the records
def test_every_authors_switch_is_written_to_hyperparameters_json(tmp_path) -> None:
    model = ContinuingSAC(
        "MlpPolicy",
        RewardSequenceEnv(),
        alpha_toggle=True,
        adaptive_target_entropy=True,
        policy_delay=2,
        temperature_loss="alpha",
        network_reset_interval=1000,
        network_reset_scope="agent",
        reward_state_penalty=None,
        policy_kwargs=dict(net_arch=[16], squash_log_std=True, layer_norm_affine=False),
        tensorboard_log=str(tmp_path),
        **{k: v for k, v in TINY.items() if k != "policy_kwargs"},
    )
    model.learn(30)
    (path,) = tmp_path.glob("*/hyperparameters.json")
    params = json.loads(path.read_text())
    assert params["adaptive_target_entropy"] is True
    assert params["policy_delay"] == 2
    assert params["temperature_loss"] == "alpha"
    assert params["network_reset_scope"] == "agent"
    assert params["reward_state_penalty"] is None
    assert params["policy_kwargs"]["squash_log_std"] is True
    assert params["policy_kwargs"]["layer_norm_affine"] is False


def test_reward_state_penalty_needs_a_box_observation_space() -> None:
    from stable_baselines3.common.envs import SimpleMultiObsEnv

    env = SimpleMultiObsEnv(discrete_actions=False)
    with pytest.raises(TypeError, match="reward_state_penalty needs a Box observation space"):
        ContinuingSAC("MultiInputPolicy", env, reward_state_penalty=0.1, buffer_size=100)


def _orthogonal(linear: th.nn.Linear) -> bool:
    w = linear.weight.detach()
    gram = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w
    return bool(th.allclose(gram, th.eye(gram.shape[0]), atol=1e-5))


def test_ortho_init_draws_orthogonal_weights_and_zero_biases_also_at_a_reset() -> None:
    from sb3_continuing.interventions.network_reset import reset_networks

    kwargs = dict(policy_kwargs=dict(net_arch=[16, 8], ortho_init=True), seed=0)
    model = ContinuingSAC("MlpPolicy", CountingEnv(), network_reset_interval=1000, **kwargs)
    linears = [
        m
        for net in (model.actor, model.critic)
        for m in net.modules()
        if isinstance(m, th.nn.Linear)
    ]
    assert len(linears) == 4 + 2 * 3  # actor: 2 hidden, mu, log_std; 2 critics x 3
    assert all(_orthogonal(m) for m in linears)
    assert all(float(m.bias.abs().max()) == 0.0 for m in linears)
    for p, q in zip(model.critic.parameters(), model.critic_target.parameters(), strict=True):
        assert th.equal(p, q)
    before = [m.weight.detach().clone() for m in linears]
    reset_networks(model, model.network_reset_state)  # type: ignore[arg-type]
    assert all(_orthogonal(m) for m in linears)  # the same initializer again
    assert all(float(m.bias.abs().max()) == 0.0 for m in linears)
    assert not any(th.equal(b, m.weight) for b, m in zip(before, linears, strict=True))
    plain = ContinuingSAC("MlpPolicy", CountingEnv(), policy_kwargs=dict(net_arch=[16, 8]))
    assert float(plain.actor.mu.bias.abs().max()) > 0.0  # PyTorch's default: biases drawn too
