"""ContinuingSACPopulation: the same update as ContinuingSAC, independent agents, run folders."""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import configure
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from torch.overrides import TorchFunctionMode

from sb3_continuing import ContinuingSAC, ContinuingSACPopulation, make_env
from sb3_continuing.population.stacked_update import noise_draws, stacked_linear

ENV = "ContinuingReacher-noreset"
SMALL: dict[str, Any] = dict(
    policy_kwargs=dict(net_arch=[32, 32]), batch_size=16, buffer_size=1000, learning_starts=20
)


def _single(seed: int = 0, **kwargs: Any) -> ContinuingSAC:
    model = ContinuingSAC("MlpPolicy", make_env(ENV), seed=seed, **{**SMALL, **kwargs})
    model.set_logger(configure(None, []))
    return model


def _batch(seed: int, batch: int = 16) -> tuple[th.Tensor, ...]:
    g = th.Generator().manual_seed(seed)
    obs = th.randn(batch, 10, generator=g)
    actions = th.rand(batch, 2, generator=g) * 2 - 1
    rewards = th.randn(batch, 1, generator=g)
    next_obs = th.randn(batch, 10, generator=g)
    return obs, actions, rewards, next_obs


def _single_update(model: ContinuingSAC, batch: tuple[th.Tensor, ...], noise_seed: int) -> None:
    """One ``train`` step of ``model`` on ``batch`` with the noise of ``th.manual_seed``."""
    obs, actions, rewards, next_obs = batch
    samples = ReplayBufferSamples(obs, actions, next_obs, th.zeros_like(rewards), rewards)
    model.replay_buffer.sample = lambda *args, **kwargs: samples  # type: ignore[method-assign,union-attr]
    th.manual_seed(noise_seed)
    model.train(1, obs.shape[0])


def _noise(noise_seed: int, batch: int = 16, rnd: bool = False, draws: int = 2) -> th.Tensor:
    """The draws the single agent's fast path makes after ``th.manual_seed(noise_seed)`` (after
    RND's Bernoulli mask with ``rnd``): ``draws`` of them, one after another."""
    th.manual_seed(noise_seed)
    if rnd:
        th.rand(batch)
    return th.stack([th.empty(batch, 2).normal_() for _ in range(draws)])


def _params(model: ContinuingSAC) -> dict[str, th.Tensor]:
    out = {f"policy.{k}": v for k, v in model.policy.state_dict().items()}
    if model.log_ent_coef is not None:
        out["log_ent_coef"] = model.log_ent_coef.detach()
    for name in ("actor", "critic"):
        optimizer = getattr(model, name).optimizer
        for j, p in enumerate(optimizer.param_groups[0]["params"]):
            state = optimizer.state.get(p, {})
            for key in ("exp_avg", "exp_avg_sq"):
                if key in state:
                    out[f"{name}.adam{j}.{key}"] = state[key]
    return out


def _assert_same_update(
    keywords: dict[str, Any],
    setup: Any = None,
    updates: int = 3,
    per_agent: dict[str, list[Any]] | None = None,
    index: int = 0,
) -> None:
    """Agent ``index`` of a population and a single ContinuingSAC from the same parameters end
    with the same parameters and Adam moments after ``updates`` steps on the same batches."""
    per_agent = per_agent or {}
    seeds = [0, 1, 2][: max(len(v) for v in per_agent.values())] if per_agent else [0]
    single = _single(seeds[index], **keywords, **{k: v[index] for k, v in per_agent.items()})
    population = ContinuingSACPopulation(
        "MlpPolicy", ENV, seeds=seeds, per_agent=per_agent, **{**SMALL, **keywords}
    )
    before = _params(population.agent(index))
    for key, value in _params(single).items():
        assert th.equal(before[key], value), f"initial {key} differs"
    for t in range(updates):
        r_bar = 0.3 * (t + 1)
        single.r_bar = r_bar
        for agent in population.agents:
            agent.r_bar = r_bar
        if setup is not None:
            setup(single, t)
            for agent in population.agents:
                setup(agent, t)
        batch = _batch(seed=10 + t)
        single.logger.name_to_value.clear()  # this step's values only
        _single_update(single, batch, noise_seed=100 + t)
        k = population.n_agents
        stacked = [x.unsqueeze(0).expand(k, *x.shape).contiguous() for x in batch]
        rnd = single.rnd is not None
        draws = noise_draws(population._actor_updates())
        noise = _noise(100 + t, rnd=rnd, draws=draws).unsqueeze(1)
        noise = noise.expand(draws, k, 16, 2).contiguous()
        if rnd:  # the mask of the single agent's draw, from each agent's own random state
            th.manual_seed(100 + t)
            population._cpu_rng_states = [th.get_rng_state() for _ in range(k)]
        stats = population.update(*stacked, noise)
        for key in ("train/critic_loss", "train/actor_loss", "train/ent_coef_loss"):
            if key in single.logger.name_to_value:  # the losses of this step, as logged
                assert key in stats, key
                expected_loss = single.logger.name_to_value[key]
                assert float(stats[key][index]) == pytest.approx(expected_loss, rel=1e-4), key
    after = _params(population.agent(index))
    expected = _params(single)
    assert set(after) == set(expected)
    for key, value in expected.items():
        th.testing.assert_close(after[key], value, rtol=1e-4, atol=1e-5, msg=key)
    if single.q_scale is not None:
        assert population.agent(index).q_scale.eta_q == pytest.approx(single.q_scale.eta_q)


def test_a_population_of_one_makes_the_update_of_continuing_sac() -> None:
    _assert_same_update({})


@pytest.mark.parametrize(
    "keywords",
    [
        dict(policy_delay=2),
        dict(policy_delay=3, ent_coef=0.1),
        # the authors' code: delayed policy, their temperature loss, tanh-squashed log-std
        dict(
            policy_delay=2,
            temperature_loss="alpha",
            critic_learning_rate=1e-3,
            ent_coef_learning_rate=1e-3,
            policy_kwargs=dict(
                net_arch=[32, 32], squash_log_std=True, layer_norm_affine=False, ortho_init=True
            ),
        ),
    ],
)
def test_the_same_update_with_the_delayed_policy_update(keywords: dict[str, Any]) -> None:
    # steps 1..6: the actor and the temperature learn policy_delay times on every
    # policy_delay-th step and not at all on the others, with the single agent's noise draws
    _assert_same_update(keywords, updates=6)


def test_the_same_update_with_a_fixed_temperature_and_gamma_tau() -> None:
    _assert_same_update(dict(ent_coef=0.1, gamma=0.9, tau=0.02))


@pytest.mark.parametrize("objective", ["no_entropy", "entropy_only"])
def test_the_same_update_with_the_diagnostic_policy_objectives(objective: str) -> None:
    _assert_same_update(dict(policy_objective=objective))


def test_the_same_update_with_the_alpha_toggle_on_and_off_and_q_scaling() -> None:
    def toggle(model: ContinuingSAC, t: int) -> None:
        assert model.alpha_toggle_state is not None
        model.alpha_toggle_state.on = t == 1  # off, on (α̃ and paused temperature), off

    _assert_same_update(
        dict(alpha_toggle=True, alpha_tilde=0.05, ent_coef_learning_rate=1e-3), setup=toggle
    )


def test_the_same_update_with_the_adaptive_target_entropy_and_the_authors_temperature_loss() -> (
    None
):
    def move(model: ContinuingSAC, t: int) -> None:
        # what the agent's adaptive target entropy does at a period end (H̄ = −|A|·c)
        model.target_entropy = [1.3, -0.5, 0.2][t]
        assert model.alpha_toggle_state is not None
        model.alpha_toggle_state.on = t == 1

    _assert_same_update(
        dict(alpha_toggle=True, adaptive_target_entropy=True, temperature_loss="alpha"),
        setup=move,
    )


@pytest.mark.parametrize(
    "policy_kwargs",
    [
        dict(net_norm="layer"),
        dict(net_norm="layer", norm_actor=True),
        dict(net_norm="pnorm", norm_actor=True),
        dict(net_norm="layer", norm_actor=True, layer_norm_affine=False, squash_log_std=True),
    ],
    ids=["layer_norm", "layer_norm_both", "pnorm_both", "authors_ln_tanh_log_std"],
)
def test_the_same_update_with_normalized_networks(policy_kwargs: dict[str, Any]) -> None:
    _assert_same_update(
        dict(policy_kwargs=dict(net_arch=[32, 32], **policy_kwargs), alpha_toggle=True),
        setup=lambda model, t: setattr(model.alpha_toggle_state, "on", t == 2),
    )


def test_the_same_update_with_hidden_layers_narrower_than_the_batch() -> None:
    # 8 columns against 16 rows: the hidden layers' products are computed transposed too (in a
    # population of more than one), and the ReLU after them goes in place on the result
    _assert_same_update(
        dict(policy_kwargs=dict(net_arch=[8, 8], net_norm="layer")),
        per_agent=dict(policy_action_penalty=[0.0, 0.0]),
        index=1,
    )


@pytest.mark.parametrize(
    ("n_in", "n_out"),
    [(11, 256), (256, 256), (256, 1), (256, 2), (12, 8), (1, 5)],
    ids=["first_layer", "hidden", "q_head", "mu_head", "narrow_hidden", "inner_one"],
)
@pytest.mark.parametrize("k", [3, 1])
def test_stacked_linear_is_x_times_weight_plus_bias_forward_and_backward(
    n_in: int, n_out: int, k: int
) -> None:
    g = th.Generator().manual_seed(0)
    x, w, b = (
        th.randn(shape, generator=g, dtype=th.float64).requires_grad_(True)
        for shape in ((k, 20, n_in), (k, n_in, n_out), (k, 1, n_out))
    )
    grad = th.randn(k, 20, n_out, generator=g, dtype=th.float64)
    y = stacked_linear(x, w, b)
    expected = th.stack([x[i] @ w[i] + b[i] for i in range(k)])  # agent by agent
    th.testing.assert_close(y, expected)
    got = th.autograd.grad(y, (x, w, b), grad)
    want = th.autograd.grad(expected, (x, w, b), grad)
    for name, a, e in zip(("x", "weight", "bias"), got, want, strict=True):
        assert a.shape == e.shape, name
        th.testing.assert_close(a, e, msg=name)
    # the detached weight of the actor loss's critic: no gradient asked for, none computed
    (only_x,) = th.autograd.grad(stacked_linear(x, w.detach(), b.detach()), (x,), grad)
    th.testing.assert_close(only_x, want[0])


def test_the_same_update_with_rnd() -> None:
    _assert_same_update(dict(rnd_coef=1.0, rnd_kwargs=dict(hidden_dim=16, output_dim=8)))


def test_the_same_update_for_an_agent_with_its_own_rnd_coefficient() -> None:
    _assert_same_update(
        dict(rnd_kwargs=dict(hidden_dim=16, output_dim=8)),
        per_agent=dict(rnd_coef=[0.3, 3.0]),
        index=1,
    )


def test_the_same_update_with_the_policy_action_penalty_and_target_entropy() -> None:
    _assert_same_update(dict(policy_action_penalty=0.1, target_entropy=-0.5))


def test_the_same_update_for_an_agent_with_its_own_learning_rates() -> None:
    per_agent = dict(
        learning_rate=[3e-4, 1e-3],
        critic_learning_rate=[1e-4, 3e-3],
        ent_coef_learning_rate=[1e-4, 1e-2],
        policy_action_penalty=[0.0, 0.05],
        alpha_tilde=[0.02, 0.1],
    )
    _assert_same_update({}, per_agent=per_agent, index=1)


def _run(
    seeds: list[int], per_agent: dict[str, list[Any]], steps: int = 60, **keywords: Any
) -> Any:
    if "rnd_coef" in per_agent:
        keywords["rnd_kwargs"] = dict(hidden_dim=16, output_dim=8)
    population = ContinuingSACPopulation(
        "MlpPolicy", ENV, seeds=seeds, per_agent=per_agent, **SMALL, **keywords
    )
    population.learn(steps)
    return population


def _agent_zero(population: Any) -> dict[str, th.Tensor]:
    obs, actions, rewards, _ = population.replay_buffer.chronological(0)
    stacked = population.stacked
    params = [t[0] for t in stacked.actor_params + stacked.critic_params + stacked.target_params]
    flat = th.cat([p.flatten() for p in params])
    return dict(obs=obs, actions=actions, rewards=rewards, params=flat)


@pytest.mark.parametrize(
    "change",
    [
        dict(seeds=[0, 1, 7]),
        dict(per_agent=dict(learning_rate=[3e-4, 3e-4, 1e-2])),
        dict(per_agent=dict(reward_action_penalty=[0.0, 0.0, 0.5])),
        dict(per_agent=dict(rnd_coef=[1.0, 1.0, 3.0])),
        dict(seeds=[0, 1, 7], per_agent=dict(rnd_coef=[1.0, 1.0, 1.0])),
        dict(seeds=[0, 1, 7], keywords=dict(network_reset_interval=40)),
        dict(
            per_agent=dict(learning_rate=[3e-4, 3e-4, 1e-2]),
            keywords=dict(network_reset_interval=40, network_reset_variant="alpha"),
        ),
    ],
    ids=[
        "seed",
        "learning_rate",
        "reward_action_penalty",
        "rnd_coef",
        "seed_with_rnd",
        "seed_with_network_resets",
        "learning_rate_with_reset_alpha",
    ],
)
def test_agents_are_independent(change: dict[str, Any]) -> None:
    per_agent = change.get("per_agent", {})
    keywords = change.get("keywords", {})
    baseline = {k: [v[0], v[1], v[0]] for k, v in per_agent.items()}
    a = _agent_zero(_run([0, 1, 2], baseline, **keywords))
    b = _agent_zero(_run(change.get("seeds", [0, 1, 2]), per_agent, **keywords))
    for key in a:
        assert th.equal(a[key], b[key]), key  # bit-identical
    # and the change is real: agent 2 is not the same (the test can fail)


def test_a_changed_agent_does_change() -> None:
    a = _run([0, 1, 2], {})
    b = _run([0, 1, 7], {})
    obs_a = a.replay_buffer.chronological(2)[0]
    obs_b = b.replay_buffer.chronological(2)[0]
    assert not th.equal(obs_a, obs_b)


def test_warm_up_steps_follow_a_single_run_with_the_same_seed() -> None:
    population = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[3, 4], **SMALL)
    population.learn(SMALL["learning_starts"])
    single = _single(4)
    single.learn(SMALL["learning_starts"])
    obs, actions, _, _ = population.replay_buffer.chronological(1)
    n = SMALL["learning_starts"]
    np.testing.assert_array_equal(obs.numpy(), single.replay_buffer.observations[:n, 0])  # type: ignore[union-attr]
    np.testing.assert_array_equal(actions.numpy(), single.replay_buffer.actions[:n, 0])  # type: ignore[union-attr]
    assert population.agents[1].r_bar == single.r_bar


def test_each_agent_writes_the_run_folder_of_a_single_run(tmp_path: Path) -> None:
    common = dict(SMALL, log_interval_steps=20, tensorboard_log=str(tmp_path / "pop"))
    population = ContinuingSACPopulation(
        "MlpPolicy", ENV, seeds=[0, 1], per_agent=dict(r_bar_step_size=[1e-3, 1e-2]), **common
    )
    population.learn(60)
    single = ContinuingSAC(
        "MlpPolicy", make_env(ENV), seed=0, **{**common, "tensorboard_log": str(tmp_path / "one")}
    )
    single.learn(60)
    dirs = [Path(d) for d in population.agent_run_dirs]
    assert [d.name for d in dirs] == ["ContinuingSAC_1", "ContinuingSAC_2"]
    one = Path(single.logger.get_dir())
    expected_files = {p.name.split(".")[0] for p in one.iterdir()}
    for k, folder in enumerate(dirs):
        assert {p.name.split(".")[0] for p in folder.iterdir()} == expected_files
        with open(folder / "progress.csv") as f, open(one / "progress.csv") as g:
            rows, single_rows = list(csv.DictReader(f)), list(csv.DictReader(g))
        assert set(rows[0]) == set(single_rows[0])
        assert [r["time/total_timesteps"] for r in rows] == ["20", "40", "60"]
        params = json.loads((folder / "hyperparameters.json").read_text())
        single_params = json.loads((one / "hyperparameters.json").read_text())
        assert set(params) == set(single_params)
        assert params["seed"] == k
        assert params["r_bar_step_size"] == [1e-3, 1e-2][k]
        assert float(rows[-1]["continuing/r_bar"]) == pytest.approx(population.agents[k].r_bar)


def test_agent_saves_loads_and_predicts(tmp_path: Path) -> None:
    population = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 1], **SMALL)
    population.learn(40)
    agent = population.agent(1)
    assert agent.replay_buffer.size() == 40  # type: ignore[union-attr]
    obs = np.zeros((1, 10), dtype=np.float32)
    action, _ = agent.predict(obs, deterministic=True)
    agent.save(tmp_path / "agent1")
    loaded = ContinuingSAC.load(tmp_path / "agent1")
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], action)
    # the agent goes on alone from where the population left it
    agent.learn(10, reset_num_timesteps=False)
    assert agent.num_timesteps == 50


@pytest.mark.parametrize(
    ("keywords", "message"),
    [
        (dict(n_steps=3), "ContinuingSACPopulation does not support n_steps=3"),
        (dict(critic_mode="fixed"), "does not support critic_mode='fixed'"),
        (dict(seed=3), "one seed per agent in `seeds`"),
        (dict(per_agent=dict(gamma=[0.9])), "per_agent['gamma']: not a per-agent setting"),
        (dict(per_agent=dict(tau=[0.1])), "per_agent['tau']: not a per-agent setting"),
        (dict(per_agent=dict(learning_rate=[1e-3, 1e-4])), "has 2 values for 1 agents"),
        (dict(policy_kwargs=dict(net_arch=[8], activation_fn=th.nn.Tanh)), "Linear, ReLU,"),
        (dict(learning_rate=lambda p: 1e-3 * p), "needs a constant learning_rate"),
    ],
)
def test_unsupported_settings_are_refused_with_one_line(
    keywords: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError, match=re.escape(message)) as error:
        ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0], **keywords)
    assert "\n" not in str(error.value)


def test_rnd_on_some_agents_only_is_refused() -> None:
    with pytest.raises(ValueError, match=r"per_agent\['rnd_coef'\] must be set for every agent"):
        ContinuingSACPopulation(
            "MlpPolicy", ENV, seeds=[0, 1], per_agent=dict(rnd_coef=[None, 1.0])
        )


@pytest.mark.parametrize("variant", ["keep_alpha", "alpha", "target_entropy"])
def test_a_network_reset_reaches_the_stacked_networks_and_clears_the_agents_adam(
    variant: str,
) -> None:
    population = ContinuingSACPopulation(
        "MlpPolicy",
        ENV,
        seeds=[0, 1],
        network_reset_interval=30,
        network_reset_variant=variant,
        **{**SMALL, "learning_starts": 10},
    )
    train = population._train_step
    # no update after the collection of step 30 (the reset's step): the slices must hold the
    # agents' freshly drawn networks
    population._train_step = lambda: None if population.num_timesteps == 30 else train()  # type: ignore[method-assign]
    population.learn(30)
    stacked = population.stacked
    for k, agent in enumerate(population.agents):
        assert agent.network_reset_state is not None
        assert agent.network_reset_state.resets_done == 1
        critic = [p.detach() for p in agent.critic.parameters()]
        actor = [p.detach() for p in agent.actor.parameters()]
        for mine, theirs in zip(stacked.critic_params, critic, strict=True):
            assert th.equal(
                mine[k].reshape(-1), theirs.T.reshape(-1) if theirs.dim() == 2 else theirs
            )
        for mine, theirs in zip(stacked.actor_params, actor, strict=True):
            assert th.equal(
                mine[k].reshape(-1), theirs.T.reshape(-1) if theirs.dim() == 2 else theirs
            )
        for target, critic_param in zip(stacked.target_params, stacked.critic_params, strict=True):
            assert th.equal(target[k], critic_param[k])  # the targets copy the new critics
        for optimizer in (stacked.actor_optimizer, stacked.critic_optimizer):
            assert float(optimizer.steps[k]) == 0  # type: ignore[union-attr]
            assert all(float(m[k].abs().sum()) == 0 for m in optimizer.exp_avg)  # type: ignore[union-attr]
        assert agent.log_ent_coef is not None
        assert float(stacked.log_ent_coef[k].detach()) == pytest.approx(float(agent.log_ent_coef))
    if variant == "target_entropy":
        population._train_step = train  # type: ignore[method-assign]
        population.learn(1, reset_num_timesteps=False)
        drawn = [float(a.target_entropy) for a in population.agents]
        assert population.settings.target_entropy.view(-1).tolist() == pytest.approx(drawn)


def _assert_same_agents(a: ContinuingSACPopulation, b: ContinuingSACPopulation) -> None:
    """Every agent of ``a`` and ``b`` has bitwise the same parameters, Adam moments and R̄."""
    assert a.n_agents == b.n_agents
    for k in range(a.n_agents):
        expected, got = _params(a.agent(k)), _params(b.agent(k))
        assert set(expected) == set(got)
        for key, value in expected.items():
            assert th.equal(got[key], value), (k, key)
        assert a.agents[k].r_bar == b.agents[k].r_bar


@pytest.mark.parametrize(
    "per_agent",
    [None, dict(learning_rate=[1e-3, 3e-4])],  # one fused Adam; per-agent Adam step sizes
    ids=["shared", "per-agent-rates"],
)
def test_a_population_rebuilt_from_its_agents_checkpoints_goes_on_bit_for_bit(
    per_agent: dict[str, list[Any]] | None, tmp_path: Path
) -> None:
    from sb3_continuing.runs.checkpoint import write_checkpoint
    from sb3_continuing.runs.resume import PENDING, load_checkpoint

    keywords = {**SMALL, "buffer_size": 60, "policy_delay": 2}  # the buffer wraps by step 100
    a = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 1], per_agent=per_agent, **keywords)
    a.learn(101)  # an odd number of updates: the next one is a delayed actor step
    for k in range(2):
        extra = {"population": a.checkpoint_state(k)}
        write_checkpoint(a.agent(k), tmp_path / str(k), extra=extra)
    a.learn(40, reset_num_timesteps=False)

    agents = [load_checkpoint(tmp_path / str(k)) for k in range(2)]
    states = [PENDING[agent]["manifest"]["extra"]["population"] for agent in agents]
    b = ContinuingSACPopulation.from_agents(agents, states)  # type: ignore[arg-type]
    assert b.num_timesteps == 101
    b.learn(40, reset_num_timesteps=False)
    _assert_same_agents(a, b)
    for x, y in zip(
        a.replay_buffer.gather(th.arange(60).expand(2, 60)),
        b.replay_buffer.gather(th.arange(60).expand(2, 60)),
        strict=True,
    ):
        assert th.equal(x, y)


def test_part_of_a_population_rebuilt_from_checkpoints_goes_on_as_if_the_rest_were_dropped(
    tmp_path: Path,
) -> None:
    """Agents 0 and 2 of a population of 3, rebuilt as a population of 2 from their checkpoints
    (a sweep worker that holds only them), go on bit for bit as the population of 3 does once
    agent 1 is dropped: the same agents, the same smaller stack."""
    from sb3_continuing.population.population import renumber_states
    from sb3_continuing.runs.checkpoint import write_checkpoint
    from sb3_continuing.runs.resume import PENDING, load_checkpoint

    keywords = {**SMALL, "buffer_size": 60}
    rates = dict(learning_rate=[1e-3, 5e-4, 3e-4])
    a = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 1, 2], per_agent=rates, **keywords)
    a.learn(81)
    for k in range(3):
        write_checkpoint(a.agent(k), tmp_path / str(k), extra={"population": a.checkpoint_state(k)})
    a.drop_agents([1])
    a.learn(30, reset_num_timesteps=False)

    agents = [load_checkpoint(tmp_path / str(k)) for k in (0, 2)]
    states = [PENDING[agent]["manifest"]["extra"]["population"] for agent in agents]
    with pytest.raises(ValueError, match="agent 1's checkpoint is not agent 1"):
        ContinuingSACPopulation.from_agents(agents, states)  # type: ignore[arg-type]
    b = ContinuingSACPopulation.from_agents(agents, renumber_states(states))  # type: ignore[arg-type]
    assert b.seeds == [0, 2]
    assert b.per_agent["learning_rate"] == [1e-3, 3e-4]
    assert b.num_timesteps == 81
    b.learn(30, reset_num_timesteps=False)
    _assert_same_agents(a, b)


def test_renumber_states_refuses_agents_of_two_populations_or_one_agent_twice() -> None:
    from sb3_continuing.population.population import renumber_states

    a = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 1], **SMALL)
    b = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 2], **SMALL)
    assert [s["index"] for s in renumber_states([a.checkpoint_state(1)])] == [0]
    assert renumber_states([a.checkpoint_state(1)])[0]["seeds"] == [1]
    with pytest.raises(ValueError, match="agent 1's checkpoint is of another population"):
        renumber_states([a.checkpoint_state(0), b.checkpoint_state(1)])
    with pytest.raises(ValueError, match=r"agents \[1, 1\] are not distinct agents"):
        renumber_states([a.checkpoint_state(1), a.checkpoint_state(1)])


def test_from_agents_refuses_agents_of_another_population() -> None:
    a = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 1], **SMALL)
    states = [a.checkpoint_state(1), a.checkpoint_state(0)]
    with pytest.raises(ValueError, match="agent 0's checkpoint is not agent 0 of this population"):
        ContinuingSACPopulation.from_agents(a.agents, states)


def test_a_dropped_agent_stops_and_the_others_go_on_without_it() -> None:
    population = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 1, 2], **SMALL)
    population.learn(40)
    (dropped,) = population.drop_agents([1])
    frozen = _params(dropped)
    assert population.n_agents == 2
    assert population.seeds == [0, 2]
    assert [a.seed for a in population.agents] == [0, 2]
    before = _params(population.agent(1))  # agent 2, now in the second slot
    population.learn(20, reset_num_timesteps=False)
    assert population.num_timesteps == 60
    assert all(a.num_timesteps == 60 for a in population.agents)
    assert dropped.num_timesteps == 40
    for key, value in _params(dropped).items():
        assert th.equal(value, frozen[key]), key  # a dropped agent learns no more
    after = _params(population.agent(1))
    assert any(not th.equal(after[key], value) for key, value in before.items())
    with pytest.raises(ValueError, match="would drop every agent"):
        population.drop_agents([0, 1])


@contextmanager
def _no_device_sync() -> Iterator[None]:
    """Every way a tensor's value reaches Python (``.item()``, ``bool(t)``, ``float(t)``,
    ``.tolist()``...) raises: each would wait for a GPU in the middle of the step."""

    def refuse(name: str) -> Any:
        def method(self: th.Tensor, *args: Any, **kwargs: Any) -> Any:
            raise AssertionError(f"Tensor.{name} inside the step (a GPU synchronisation)")

        return method

    names = ("item", "tolist", "__bool__", "__float__", "__int__", "__index__")
    saved = {name: getattr(th.Tensor, name) for name in names}
    try:
        for name in names:
            setattr(th.Tensor, name, refuse(name))
        yield
    finally:
        for name, method in saved.items():
            setattr(th.Tensor, name, method)


@pytest.mark.parametrize(
    "keywords",
    [
        {},
        dict(alpha_toggle=True, adaptive_target_entropy=None, q_scaled_objective=True),
        dict(policy_delay=2, temperature_loss="alpha"),
        dict(per_agent=dict(learning_rate=[1e-3, 3e-4])),
    ],
    ids=["plain", "toggle-adaptive-qscaled", "authors-delay", "per-agent-rates"],
)
def test_a_population_step_reads_no_tensor_value_back_between_windows(
    keywords: dict[str, Any],
) -> None:
    # on a GPU the step's only copy back is the actions' (``.cpu().numpy()``, not a read of
    # a value in Python); the logged values are read at the window's end only
    keywords = dict(keywords)
    per_agent = keywords.pop("per_agent", None)
    population = ContinuingSACPopulation(
        "MlpPolicy", ENV, seeds=[0, 1], per_agent=per_agent, **SMALL, **keywords
    )
    population.learn(50)
    with _no_device_sync():
        for _ in range(4):
            population._collect_step(10**6)
            population._train_step()


class _Copies(TorchFunctionMode):
    """Counts the ways host data enters torch (``torch.tensor``, ``torch.as_tensor``, a
    ``.to``/``.cuda`` that names a device) and leaves it (``.cpu``): each is a copy between
    host and GPU on a GPU, whatever it costs on the CPU."""

    def __init__(self) -> None:
        super().__init__()
        self.to_device: list[str] = []
        self.to_host = 0

    def __torch_function__(self, func, types, args=(), kwargs=None):  # type: ignore[no-untyped-def]
        kwargs = kwargs or {}
        name = getattr(func, "__name__", "")
        names_device = any(isinstance(a, (str, th.device)) for a in args[1:]) or "device" in kwargs
        if name in ("tensor", "as_tensor", "cuda") or (name == "to" and names_device):
            self.to_device.append(name)
        elif name == "cpu":
            self.to_host += 1
        return func(*args, **kwargs)


@pytest.mark.parametrize(
    "keywords",
    [
        {},
        dict(alpha_toggle=True, adaptive_target_entropy=None, q_scaled_objective=True),
        dict(network_reset_interval=10**6, network_reset_variant="alpha"),
    ],
    ids=["plain", "toggle-adaptive-qscaled", "network-reset"],
)
def test_a_population_step_copies_to_the_device_once_and_back_once(
    keywords: dict[str, Any],
) -> None:
    # the observations to act on, the transitions and the update's per-agent values (R̄, H̄,
    # toggle, paused) travel in one copy; the actions come back in one
    population = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0, 1], **SMALL, **keywords)
    population.learn(50)
    population._collect_step(10**6)  # the first step after learn() copies its observations
    population._train_step()
    for step in range(4):
        with _Copies() as copies:
            population._collect_step(10**6)
            population._train_step()
        assert (copies.to_device, copies.to_host) == (["to"], 1), f"step {step}"


def test_the_update_values_ride_with_the_step_and_match_the_agents() -> None:
    population = ContinuingSACPopulation(
        "MlpPolicy",
        ENV,
        seeds=[0, 1],
        alpha_toggle=True,
        network_reset_interval=10**6,
        per_agent=dict(target_entropy=[-2.0, -1.5]),
        **SMALL,
    )
    population.learn(30)
    population.agents[1].alpha_toggle_state.on = True  # type: ignore[union-attr]
    population.agents[1].r_bar = 0.25  # R̄ ← R̄ + 3e-4·(r − R̄) of this step moves it a little
    population._collect_step(10**6)
    staged = population._staged_values
    assert staged is not None
    expected = [
        [
            a.r_bar,
            float(a.target_entropy),
            float(a.alpha_toggle_state.on),  # type: ignore[union-attr]
            float(not a._temperature_updates_enabled()),  # the toggle's pause
        ]
        for a in population.agents
    ]
    np.testing.assert_array_equal(staged.numpy(), np.array(expected, dtype=np.float32))
    assert expected[0][1:] == [-2.0, 0.0, 0.0]
    assert 0.24 < expected[1][0] < 0.25
    assert expected[1][1:] == [-1.5, 1.0, 1.0]
    population._train_step()
    assert population._staged_values is None  # used once: a later update() reads the agents
